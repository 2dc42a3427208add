// The registered heads, one line each. A head's own file defines its HeadKind: its name and
// traits, its [head] keys and their rules, and its factory; the agents, the config layer
// and the population ask the kind, never the name.
#include <stdexcept>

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

namespace {
std::vector<const HeadKind*>& kinds() {
  static std::vector<const HeadKind*> k = {
      &expected_head_kind(), &qr_head_kind(),   &iqn_head_kind(),   &fqf_head_kind(),
      &ncqr_head_kind(),     &mm_head_kind(),   &ndqfn_head_kind(), &spl_head_kind(),
  };
  return k;
}
}  // namespace

const std::vector<const HeadKind*>& head_registry() { return kinds(); }

void register_head(const HeadKind& kind) {
  if (kind.name.empty() || !kind.make) throw std::invalid_argument("register_head: a head needs a name and a factory");
  for (const HeadKind* k : kinds()) {
    if (k->name == kind.name) throw std::invalid_argument("register_head: a head named \"" + kind.name + "\" exists");
  }
  kinds().push_back(&kind);
}

}  // namespace splinerl::heads
