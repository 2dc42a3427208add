// The registered heads, one line each. A head's own file defines its HeadKind: its name and
// traits, its [head] keys and their rules, and its factory; the agents, the config layer
// and the population ask the kind, never the name.
#include "splinerl/heads/head.h"

namespace splinerl::heads {

const HeadKind& expected_head_kind();
const HeadKind& qr_head_kind();
const HeadKind& iqn_head_kind();
const HeadKind& fqf_head_kind();
const HeadKind& ncqr_head_kind();
const HeadKind& mm_head_kind();
const HeadKind& ndqfn_head_kind();
const HeadKind& spl_head_kind();

const std::vector<const HeadKind*>& head_registry() {
  static const std::vector<const HeadKind*> kinds = {
      &expected_head_kind(), &qr_head_kind(),   &iqn_head_kind(),   &fqf_head_kind(),
      &ncqr_head_kind(),     &mm_head_kind(),   &ndqfn_head_kind(), &spl_head_kind(),
  };
  return kinds;
}

}  // namespace splinerl::heads
