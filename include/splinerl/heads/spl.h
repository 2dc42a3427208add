// SPL-DQN's head (Section 3.2): its own options beyond HeadConfig's (num_quantiles,
// num_bins: K, fractions, mean, huber_kappa).
#pragma once

#include <memory>
#include <string>

#include "splinerl/distributions/spline.h"
#include "splinerl/heads/head.h"

namespace splinerl::heads {

struct SplOptions : HeadOptions {
  distributions::SplineOptions spline;  // minimum width/height/derivative, end slopes, the range map
  // The spline's outputs (quantiles, mean) and so the loss in float64 instead of the
  // network's float32 (the kernel computes in double either way; this keeps the results'
  // precision through the loss and its gradient).
  bool float64 = false;
  // alpha's learning rate relative to the rest of the network's, in (0, 1]. The head
  // computes alpha = g a from a raw output a whose initial weights are those of alpha
  // divided by g, so the initial network is the same; since Adam's step does not scale with
  // the gradient, a step moves a's weights by about lr, so alpha's by about g lr: Adam with
  // the learning rate g lr (and epsilon eps / g) on the Bin Scale Network's alpha outputs.
  // 1 (the default) is the paper's.
  double alpha_lr_scale = 1.0;
  // What the Bin Scale Network's beta is. "start" (the default, Eq. 13 as published):
  // q(tau) = exp(alpha) f(tau) + beta, so beta = q(0), the bottom of the distribution.
  // "mean": q(tau) = exp(alpha) (f(tau) - integral of f) + beta, so beta is the mean. The
  // same functions, parameterized so that dq/dalpha = q - beta is centred: a uniform shift
  // of the targets is met by beta instead of by the range. It keeps the toy task of
  // tests/core/test_value_growth.cpp bounded, but not CartPole's values
  // (docs/results/cartpole-spl-divergence/); no preset uses it.
  std::string shift = "start";
  std::shared_ptr<HeadOptions> clone() const override { return std::make_shared<SplOptions>(*this); }
};

}  // namespace splinerl::heads
