// The spline quantile function in LibTorch operations (the reference; spline_reference.cpp),
// called by the public entry points of spline.h after their checks.
#pragma once

#include <torch/torch.h>

#include <functional>

#include "splinerl/distributions/spline.h"

namespace splinerl::distributions::detail {

// params: [..., 3K+1] (M = the batch shape `batch`'s rows); tau: [N] (shared by every
// row) or [M, N], in [0, 1]. Calls `report_nonfinite` (which raises, naming the bad entry)
// when a parameter is not finite.
SplineQuantiles spline_reference(const torch::Tensor& params, c10::IntArrayRef batch, int64_t K,
                                 const torch::Tensor& tau, bool shared, const SplineOptions& options,
                                 const SplineQuery& query, const std::function<void()>& report_nonfinite);

}  // namespace splinerl::distributions::detail
