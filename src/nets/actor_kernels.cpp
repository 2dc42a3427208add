// GaussianActor's fused sample: the loops (actor_kernels.h), compiled with
// -ffp-contract=off. Each line is one ATen operation of sample_reference, in its order.
#include "actor_kernels.h"

#include <algorithm>

namespace splinerl::nets::kernels {

namespace {
constexpr float kLogStdMin = -20.0f, kLogStdMax = 2.0f;
// sample_reference's double constants as its float tensors receive them.
constexpr float kHalfLog2Pi = static_cast<float>(0.9189385332046727);
constexpr float kLog2 = static_cast<float>(0.6931471805599453);
}  // namespace

void log_std_clamp(const float* raw, int64_t n, float* ls) {
  for (int64_t i = 0; i < n; ++i) ls[i] = std::min(std::max(raw[i], kLogStdMin), kLogStdMax);
}

void squashed_gaussian_terms(const float* mu, const float* sigma, const float* eps, const float* ls, int64_t n,
                             float* u, float* w, float* normal_terms) {
  for (int64_t i = 0; i < n; ++i) {
    const float t = sigma[i] * eps[i];  // std * eps
    u[i] = mu[i] + t;                   // mu + (...)
    w[i] = u[i] * -2.0f;                // -2.0 * u
    const float v1 = (eps[i] * eps[i]) * -0.5f;  // -0.5 * eps.pow(2)
    normal_terms[i] = (v1 - ls[i]) - kHalfLog2Pi;  // - log_std - half_log_2pi
  }
}

void squashed_gaussian_correction(const float* u, const float* soft, int64_t n, float* terms) {
  for (int64_t i = 0; i < n; ++i) terms[i] = ((kLog2 - u[i]) - soft[i]) * 2.0f;  // 2.0 * (0.693 - u - softplus)
}

void squashed_gaussian_log_prob_grads(const float* glp, int64_t B, int64_t A, float* gsp, float* gu) {
  // log_prob = log_normal - correction: correction gets -glp; its sum's expand; 2.0 * d
  // gives d 2 (-glp); d = r - softplus gives the softplus -that and r = 0.693 - u gives u
  // -that. Negations and doublings are exact.
  for (int64_t b = 0; b < B; ++b) {
    const float gd = -glp[b] * 2.0f;
    for (int64_t j = 0; j < A; ++j) {
      gsp[b * A + j] = -gd;
      gu[b * A + j] = -gd;
    }
  }
}

void add_times_minus_two(float* gu, const float* gw, int64_t n) {
  for (int64_t i = 0; i < n; ++i) gu[i] = gu[i] + gw[i] * -2.0f;
}

void add_in_place(float* gu, const float* gt, int64_t n) {
  for (int64_t i = 0; i < n; ++i) gu[i] = gu[i] + gt[i];
}

void squashed_gaussian_raw_grad(const float* gu, const float* eps, const float* sigma, const float* glp,
                                const float* raw, int64_t B, int64_t A, float* graw) {
  for (int64_t b = 0; b < B; ++b) {
    for (int64_t j = 0; j < A; ++j) {
      const int64_t i = b * A + j;
      const float g_sigma = gu[i] * eps[i];     // MulBackward0 of std * eps
      const float from_exp = g_sigma * sigma[i];  // ExpBackward0: grad * result
      const float gls = glp ? -glp[b] + from_exp : from_exp;  // with log N's -ls
      graw[i] = (raw[i] >= kLogStdMin && raw[i] <= kLogStdMax) ? gls : 0.0f;  // ClampBackward1
    }
  }
}

}  // namespace splinerl::nets::kernels
