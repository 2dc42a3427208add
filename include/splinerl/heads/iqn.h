// IQN's head (Dabney et al. 2018a): its own options beyond HeadConfig's.
#pragma once

#include <memory>

#include "splinerl/heads/head.h"

namespace splinerl::heads {

struct IqnOptions : HeadOptions {
  int mean_fractions = 32;  // midpoint fractions the mean is estimated at (a deterministic quadrature)
  std::shared_ptr<HeadOptions> clone() const override { return std::make_shared<IqnOptions>(*this); }
};

}  // namespace splinerl::heads
