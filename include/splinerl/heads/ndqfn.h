// NDQFN's head (Zhou et al. 2021): its own options beyond HeadConfig's.
#pragma once

#include <memory>

#include "splinerl/heads/head.h"

namespace splinerl::heads {

struct NdqfnOptions : HeadOptions {
  // When > 0, the K increments' biases start at softplus^-1(initial_spread / K), so that for
  // zero features the untrained quantile function rises by initial_spread over [0, 1]. 0
  // keeps the default initialization, under which each increment starts near softplus(0) =
  // 0.69 and the whole function spans about 0.69 K (21 at K = 30).
  double initial_spread = 0.0;
  std::shared_ptr<HeadOptions> clone() const override { return std::make_shared<NdqfnOptions>(*this); }
};

}  // namespace splinerl::heads
