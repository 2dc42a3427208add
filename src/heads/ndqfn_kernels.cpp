#include "ndqfn_kernels.h"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace splinerl::heads::kernels {

template <typename T>
void knots_forward(const T* o, const T* inc, int64_t rows, int64_t K, T* y) {
  for (int64_t r = 0; r < rows; ++r) {
    const T base = o[r * (K + 1)];
    T* out = y + r * (K + 1);
    out[0] = base;
    double acc = 0.0;  // ATen's cumsum accumulates float in double (acc_type on CPU)
    for (int64_t k = 0; k < K; ++k) {
      acc += static_cast<double>(inc[r * K + k]);
      out[k + 1] = base + static_cast<T>(acc);
    }
  }
}

template <typename T>
void knots_backward_cumsum(const T* grad_y, int64_t rows, int64_t K, T* grad_inc) {
  for (int64_t r = 0; r < rows; ++r) {
    double acc = 0.0;
    for (int64_t k = K; k-- > 0;) {
      acc += static_cast<double>(grad_y[r * (K + 1) + k + 1]);
      grad_inc[r * K + k] = static_cast<T>(acc);
    }
  }
}

template <typename T>
void interpolate_forward(const T* y, const T* taus, int64_t B, int64_t A, int64_t K, int64_t N, int64_t tau_rows,
                         T* out, int64_t* lo_out, T* frac_out) {
  const T k_scale = static_cast<T>(K), hi = static_cast<T>(K - 1);
  for (int64_t b = 0; b < B; ++b) {
    const int64_t tr = tau_rows == 1 ? 0 : b;
    const T* tau = taus + tr * N;
    for (int64_t n = 0; n < N; ++n) {
      const T pos = tau[n] * k_scale;                             // t * K
      const T lo = std::min(std::max(std::floor(pos), T(0)), hi);  // pos.floor().clamp(0, K - 1)
      const T frac = pos - lo;                                    // pos - lo
      const int64_t i = static_cast<int64_t>(lo);                  // lo.to(kLong)
      if (lo_out && b == tr) {
        lo_out[tr * N + n] = i;
        frac_out[tr * N + n] = frac;
      }
      for (int64_t a = 0; a < A; ++a) {
        const T* row = y + (b * A + a) * (K + 1);
        const T y0 = row[i], y1 = row[i + 1];                     // gather(idx), gather(idx + 1)
        const T d = y1 - y0;                                      // y1 - y0
        const T m = frac * d;                                     // frac * (...)
        out[(b * A + a) * N + n] = y0 + m;                        // y0 + (...)
      }
    }
  }
}

template <typename T>
void interpolate_backward(const T* grad, const int64_t* lo, const T* frac, int64_t B, int64_t A, int64_t K,
                          int64_t N, int64_t tau_rows, T* grad_y, T* scratch) {
  // scratch: the second gather's gradient, added to the first's at the end.
  const int64_t n_y = B * A * (K + 1);
  std::memset(grad_y, 0, sizeof(T) * n_y);
  std::memset(scratch, 0, sizeof(T) * n_y);
  for (int64_t b = 0; b < B; ++b) {
    const int64_t tr = tau_rows == 1 ? 0 : b;
    for (int64_t a = 0; a < A; ++a) {
      const T* g = grad + (b * A + a) * N;
      T* g0 = grad_y + (b * A + a) * (K + 1);
      T* g1 = scratch + (b * A + a) * (K + 1);
      for (int64_t n = 0; n < N; ++n) {
        const int64_t i = lo[tr * N + n];
        const T grad_d = g[n] * frac[tr * N + n];  // MulBackward: grad * frac
        g0[i] += g[n] + (-grad_d);                 // AddBackward's grad plus SubBackward's -grad_d
        g1[i + 1] += grad_d;                       // SubBackward: y1 gets grad_d
      }
    }
  }
  for (int64_t j = 0; j < n_y; ++j) grad_y[j] = grad_y[j] + scratch[j];
}

template void knots_forward<float>(const float*, const float*, int64_t, int64_t, float*);
template void knots_forward<double>(const double*, const double*, int64_t, int64_t, double*);
template void knots_backward_cumsum<float>(const float*, int64_t, int64_t, float*);
template void knots_backward_cumsum<double>(const double*, int64_t, int64_t, double*);
template void interpolate_forward<float>(const float*, const float*, int64_t, int64_t, int64_t, int64_t, int64_t,
                                         float*, int64_t*, float*);
template void interpolate_forward<double>(const double*, const double*, int64_t, int64_t, int64_t, int64_t, int64_t,
                                          double*, int64_t*, double*);
template void interpolate_backward<float>(const float*, const int64_t*, const float*, int64_t, int64_t, int64_t,
                                          int64_t, int64_t, float*, float*);
template void interpolate_backward<double>(const double*, const int64_t*, const double*, int64_t, int64_t, int64_t,
                                           int64_t, int64_t, double*, double*);

}  // namespace splinerl::heads::kernels
