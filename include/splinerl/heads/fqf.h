// FQF's head (Yang et al. 2019): its own options beyond HeadConfig's.
#pragma once

#include <memory>

#include "splinerl/heads/head.h"

namespace splinerl::heads {

struct FqfOptions : HeadOptions {
  double fraction_lr = 2.5e-9;  // RMSProp learning rate of the fraction network (A.2)
  // The smallest width tau_{i+1} - tau_i a proposed fraction can have; the widths are
  // m + (1 - N m) softmax(.). 0 (the default) is FQF as published; a positive floor keeps a
  // fraction from collapsing to width 0, where its quantile value is trained at tau ~ 0 or
  // ~ 1 and can run away (docs/results/cartpole-spl-divergence/).
  double min_fraction_width = 0.0;
  std::shared_ptr<HeadOptions> clone() const override { return std::make_shared<FqfOptions>(*this); }
};

}  // namespace splinerl::heads
