// Fused quantile Huber loops (loss_kernels.h). Compiled with -ffp-contract=off: every
// product and sum below is rounded on its own, as the ATen operation it stands for.
#include "loss_kernels.h"

#include <cmath>

// The two loops over every (prediction, target) pair are also compiled for AVX2 (8 floats
// a vector instead of SSE2's 4; the same bits, vector_clones.h).
#include "../common/vector_clones.h"

namespace splinerl::losses::kernels {

namespace {

// sgn(d), as abs's backward multiplies by it (0 at 0).
template <typename T>
T sign_of(T d) {
  return d > 0 ? T(1) : (d < 0 ? T(-1) : T(0));
}

// The gradient that L_kappa(d) = where(|d| <= kappa, (0.5 d) d, kappa (|d| - kappa/2))
// passes to d from its incoming gradient g, as autograd computes it: inside, d receives
// g (0.5 d) and (g d) 0.5, two equal halves of g d; outside, (g kappa) sgn(d).
template <typename T>
T huber_gradient(T g, T d, T kappa) {
  return std::abs(d) <= kappa ? g * d : (g * kappa) * sign_of(d);
}

}  // namespace

// The loops below are written without branches (both sides of each `where` computed, one
// selected) so that the compiler vectorizes them; selecting a computed value gives the
// same bits as branching to it. Random signs of delta made the branches mispredict about
// every other element (issue 19: the loss was 115 us of an NDQFN1 update).
template <typename T>
SPLINERL_VECTOR_CLONES void quantile_huber_forward(const T* pred, const T* taus, const T* target, int64_t B, int64_t N, int64_t M,
                            int64_t tau_rows, double kappa, T* delta, T* weighted) {
  // The scalars as ATen's kernels receive them (double Scalars cast to the tensor type).
  const T k = static_cast<T>(kappa), half = static_cast<T>(0.5), half_k = static_cast<T>(0.5 * kappa);
  for (int64_t b = 0; b < B; ++b) {
    const T* tau = taus + (tau_rows == 1 ? 0 : b * N);
    const T* __restrict z = target + b * M;
    for (int64_t i = 0; i < N; ++i) {
      const T p = pred[b * N + i], t = tau[i], t_below = t - T(1);
      T* __restrict d_out = delta + (b * N + i) * M;
      T* __restrict w_out = weighted + (b * N + i) * M;
      for (int64_t j = 0; j < M; ++j) {
        const T d = z[j] - p;                                  // target.unsqueeze(1) - pred.unsqueeze(2)
        const T a = std::abs(d);                               // delta.abs()
        const T inside = (half * d) * d, outside = k * (a - half_k);
        const T huber = a <= k ? inside : outside;             // where(|d| <= kappa, 0.5 d d, kappa (|d| - kappa/2))
        const T w = std::abs(d < 0 ? t_below : t);             // (tau - 1{d < 0}).abs(): tau - 1 or tau - 0
        d_out[j] = d;
        w_out[j] = w * huber;                                  // weight * huber
      }
    }
  }
}

template <typename T>
SPLINERL_VECTOR_CLONES void quantile_huber_backward(const T* delta, const T* taus, const T* grad, int64_t B, int64_t N, int64_t M,
                             int64_t tau_rows, double kappa, T* minus_grad_delta) {
  const T k = static_cast<T>(kappa), m = static_cast<T>(M);
  for (int64_t b = 0; b < B; ++b) {
    const T* tau = taus + (tau_rows == 1 ? 0 : b * N);
    const T g = grad[b] / m;  // sum(1) backward expands; mean(2) backward divides by M
    for (int64_t i = 0; i < N; ++i) {
      const T t = tau[i], t_below = t - T(1);
      const T* __restrict d_in = delta + (b * N + i) * M;
      T* __restrict out = minus_grad_delta + (b * N + i) * M;
      for (int64_t j = 0; j < M; ++j) {
        const T d = d_in[j];
        const T w = std::abs(d < 0 ? t_below : t);
        const T gh = g * w;                  // MulBackward0: grad * weight
        out[j] = -huber_gradient(gh, d, k);  // SubBackward0: the gradient of -pred
      }
    }
  }
}

template <typename T>
void huber_forward(const T* pred, const T* target, int64_t n, double kappa, T* delta, T* huber) {
  const T k = static_cast<T>(kappa), half = static_cast<T>(0.5), half_k = static_cast<T>(0.5 * kappa);
  for (int64_t i = 0; i < n; ++i) {
    const T d = target[i] - pred[i];  // target - pred
    const T a = std::abs(d);
    delta[i] = d;
    huber[i] = a <= k ? (half * d) * d : k * (a - half_k);
  }
}

template <typename T>
void huber_backward(const T* delta, const T* grad, int64_t rows, int64_t cols, double kappa, T* minus_grad_delta) {
  const T k = static_cast<T>(kappa);
  for (int64_t r = 0; r < rows; ++r) {
    const T g = grad[r];  // sum(1) backward expands
    for (int64_t c = 0; c < cols; ++c) {
      minus_grad_delta[r * cols + c] = -huber_gradient(g, delta[r * cols + c], k);
    }
  }
}

template <typename T>
void pairwise_distance(const T* a, const T* b, int64_t B, int64_t n, int64_t m, T* out) {
  for (int64_t r = 0; r < B; ++r) {
    for (int64_t i = 0; i < n; ++i) {
      for (int64_t j = 0; j < m; ++j) out[(r * n + i) * m + j] = std::abs(a[r * n + i] - b[r * m + j]);
    }
  }
}

template <typename T>
void scaled_signs(const T* a, const T* b, const T* scale, int64_t B, int64_t n, int64_t m, T* out) {
  const T count = static_cast<T>(n * m);
  for (int64_t r = 0; r < B; ++r) {
    const T g = scale[r] / count;  // mean over (i, j): its backward divides by n m
    for (int64_t i = 0; i < n; ++i) {
      for (int64_t j = 0; j < m; ++j) {
        out[(r * n + i) * m + j] = g * sign_of(a[r * n + i] - b[r * m + j]);  // abs's backward: grad * sgn(d)
      }
    }
  }
}

bool aten_order_known(int64_t n) { return n >= 0 && (n <= 4 || (n % 8 == 0 && n <= 32)); }

float aten_order_sum(const float* x, int64_t n) {
  float sum = 0.0f;
  if (n <= 4) {
    for (int64_t i = 0; i < n; ++i) sum = sum + x[i];
    return sum;
  }
  float lane[8] = {0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f};
  for (int64_t d = 0; d < n; d += 8) {
    for (int l = 0; l < 8; ++l) lane[l] = lane[l] + x[d + l];
  }
  sum = lane[0];
  for (int l = 1; l < 8; ++l) sum = sum + lane[l];
  return sum;
}

template void pairwise_distance<float>(const float*, const float*, int64_t, int64_t, int64_t, float*);
template void pairwise_distance<double>(const double*, const double*, int64_t, int64_t, int64_t, double*);
template void scaled_signs<float>(const float*, const float*, const float*, int64_t, int64_t, int64_t, float*);
template void scaled_signs<double>(const double*, const double*, const double*, int64_t, int64_t, int64_t, double*);

template void huber_forward<float>(const float*, const float*, int64_t, double, float*, float*);
template void huber_forward<double>(const double*, const double*, int64_t, double, double*, double*);
template void huber_backward<float>(const float*, const float*, int64_t, int64_t, double, float*);
template void huber_backward<double>(const double*, const double*, int64_t, int64_t, double, double*);

template void quantile_huber_forward<float>(const float*, const float*, const float*, int64_t, int64_t, int64_t,
                                            int64_t, double, float*, float*);
template void quantile_huber_forward<double>(const double*, const double*, const double*, int64_t, int64_t, int64_t,
                                             int64_t, double, double*, double*);
template void quantile_huber_backward<float>(const float*, const float*, const float*, int64_t, int64_t, int64_t,
                                             int64_t, double, float*);
template void quantile_huber_backward<double>(const double*, const double*, const double*, int64_t, int64_t,
                                              int64_t, int64_t, double, double*);

}  // namespace splinerl::losses::kernels
