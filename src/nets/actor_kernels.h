// The loops of GaussianActor's fused sample (actor.cpp), free of torch so that their
// translation unit is compiled with -ffp-contract=off (src/CMakeLists.txt): each operation
// of sample_reference rounds once, as ATen's kernels round it, and no multiply and add are
// fused that the reference keeps apart. Arrays are [B, A] row-major unless said otherwise.
#pragma once

#include <cstdint>

namespace splinerl::nets::kernels {

// ls = clamp(raw, -20, 2) (no NaN: the caller takes the reference for those).
void log_std_clamp(const float* raw, int64_t n, float* ls);

// u = mu + sigma eps, w = -2 u, and log N's terms -0.5 eps^2 - ls - log(2 pi) / 2.
void squashed_gaussian_terms(const float* mu, const float* sigma, const float* eps, const float* ls, int64_t n,
                             float* u, float* w, float* normal_terms);

// The tanh correction's terms 2 (log 2 - u - softplus(-2 u)).
void squashed_gaussian_correction(const float* u, const float* soft, int64_t n, float* terms);

// From the log-probability's gradient glp [B]: the softplus's incoming gradient gsp and
// u's gradient through log 2 - u, gu (both -2 (-glp) ... see actor.cpp).
void squashed_gaussian_log_prob_grads(const float* glp, int64_t B, int64_t A, float* gsp, float* gu);

// gu += gw * -2 (through w = -2 u), gu += gt (tanh's), elementwise.
void add_times_minus_two(float* gu, const float* gw, int64_t n);
void add_in_place(float* gu, const float* gt, int64_t n);

// The gradient of raw log sigma: through u = mu + sigma eps, sigma = exp(ls), the -ls of
// log N (glp [B], nullptr without one) and the clamp's window.
void squashed_gaussian_raw_grad(const float* gu, const float* eps, const float* sigma, const float* glp,
                                const float* raw, int64_t B, int64_t A, float* graw);

}  // namespace splinerl::nets::kernels
