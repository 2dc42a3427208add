// NC-QR's fused loops (ncqr_kernels.h). Compiled with -ffp-contract=off: every product and
// sum below is rounded on its own, as the ATen operation it stands for.
#include "ncqr_kernels.h"

namespace splinerl::heads::kernels {

namespace {
// relu (ATen's clamp_min(x, 0)): NaN stays NaN, -0 stays -0.
template <typename T>
T relu(T x) {
  return x < T(0) ? T(0) : x;
}
}  // namespace

template <typename T>
void ncqr_forward(const T* p, const T* ab, int64_t rows, int64_t N, T* iota, T* v) {
  for (int64_t r = 0; r < rows; ++r) {
    const T alpha = relu(ab[2 * r]), beta = ab[2 * r + 1];
    double sum = 0.0;
    for (int64_t n = 0; n < N; ++n) {
      sum += static_cast<double>(p[r * N + n]);      // cumsum's accumulator (acc_type: double)
      const T i = static_cast<T>(sum);
      iota[r * N + n] = i;
      const T scaled = alpha * i;                     // alpha * iota
      v[r * N + n] = scaled + beta;                   // ... + beta
    }
  }
}

template <typename T>
void ncqr_backward_cumsum(const T* g, const T* ab, int64_t rows, int64_t N, T* out) {
  for (int64_t r = 0; r < rows; ++r) {
    const T alpha = relu(ab[2 * r]);
    double sum = 0.0;
    for (int64_t n = N; n-- > 0;) {
      const T gi = g[r * N + n] * alpha;  // MulBackward0: grad * alpha
      sum += static_cast<double>(gi);     // the reversed cumsum, accumulated in double
      out[r * N + n] = static_cast<T>(sum);
    }
  }
}

template <typename T>
void ncqr_backward_scale(const T* ga, const T* gb, const T* ab, int64_t rows, T* grad_ab) {
  for (int64_t r = 0; r < rows; ++r) {
    const T alpha = relu(ab[2 * r]);
    const T g_alpha = alpha <= T(0) ? T(0) : ga[r];  // threshold_backward(grad, result, 0)
    grad_ab[2 * r] = g_alpha + T(0);
    grad_ab[2 * r + 1] = T(0) + gb[r];
  }
}

template void ncqr_forward<float>(const float*, const float*, int64_t, int64_t, float*, float*);
template void ncqr_forward<double>(const double*, const double*, int64_t, int64_t, double*, double*);
template void ncqr_backward_cumsum<float>(const float*, const float*, int64_t, int64_t, float*);
template void ncqr_backward_cumsum<double>(const double*, const double*, int64_t, int64_t, double*);
template void ncqr_backward_scale<float>(const float*, const float*, const float*, int64_t, float*);
template void ncqr_backward_scale<double>(const double*, const double*, const double*, int64_t, double*);

}  // namespace splinerl::heads::kernels
