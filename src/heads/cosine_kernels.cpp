// The fused cosine embedding's loops (cosine_kernels.h). Compiled with -ffp-contract=off:
// every product and sum below is rounded on its own, as the ATen operation it stands for.
#include "cosine_kernels.h"

// The loops over [B, T, F] are also compiled for AVX2 (the same bits, vector_clones.h).
#include "../common/vector_clones.h"

namespace splinerl::heads::kernels {

template <typename T>
SPLINERL_VECTOR_CLONES void cosine_arguments(const T* taus, const T* freq, int64_t rows, int64_t E, T* arg) {
  for (int64_t r = 0; r < rows; ++r) {
    const T tau = taus[r];
    T* __restrict out = arg + r * E;
    for (int64_t i = 0; i < E; ++i) out[i] = tau * freq[i];
  }
}

template <typename T>
SPLINERL_VECTOR_CLONES void embed_mix_forward(const T* e, const T* bias, const T* x, int64_t B, int64_t R, int64_t Tn, int64_t F, T* phi,
                       T* mixed) {
  for (int64_t r = 0; r < R * Tn; ++r) {
    const T* __restrict in = e + r * F;
    T* __restrict out = phi + r * F;
    for (int64_t f = 0; f < F; ++f) {
      const T v = in[f] + bias[f];      // add_(bias)
      out[f] = v < T(0) ? T(0) : v;     // relu (clamp_min 0: NaN and -0 stay)
    }
  }
  for (int64_t b = 0; b < B; ++b) {
    const T* __restrict xb = x + b * F;
    for (int64_t t = 0; t < Tn; ++t) {
      const T* __restrict p = phi + ((R == 1 ? 0 : b) * Tn + t) * F;
      T* __restrict out = mixed + (b * Tn + t) * F;
      for (int64_t f = 0; f < F; ++f) out[f] = xb[f] * p[f];
    }
  }
}

template <typename T>
SPLINERL_VECTOR_CLONES void embed_mix_backward(const T* g, const T* phi, const T* x, int64_t B, int64_t R, int64_t Tn, int64_t F, T* to_x,
                        T* to_phi) {
  for (int64_t b = 0; b < B; ++b) {
    const T* __restrict xb = x + b * F;
    for (int64_t t = 0; t < Tn; ++t) {
      const T* __restrict p = phi + ((R == 1 ? 0 : b) * Tn + t) * F;
      const T* __restrict gr = g + (b * Tn + t) * F;
      T* __restrict ox = to_x + (b * Tn + t) * F;
      T* __restrict op = to_phi + (b * Tn + t) * F;
      for (int64_t f = 0; f < F; ++f) {
        ox[f] = gr[f] * p[f];   // grad * other (phi)
        op[f] = gr[f] * xb[f];  // grad * self (the features)
      }
    }
  }
}

template <typename T>
SPLINERL_VECTOR_CLONES void relu_backward_in_place(T* grad, const T* phi, int64_t n) {
  for (int64_t i = 0; i < n; ++i) {
    const T g = grad[i];
    grad[i] = phi[i] <= T(0) ? T(0) : g;
  }
}

#define SPLINERL_COSINE_KERNELS(T)                                                                               \
  template void cosine_arguments<T>(const T*, const T*, int64_t, int64_t, T*);                                   \
  template void embed_mix_forward<T>(const T*, const T*, const T*, int64_t, int64_t, int64_t, int64_t, T*, T*);  \
  template void embed_mix_backward<T>(const T*, const T*, const T*, int64_t, int64_t, int64_t, int64_t, T*, T*); \
  template void relu_backward_in_place<T>(T*, const T*, int64_t);
SPLINERL_COSINE_KERNELS(float)
SPLINERL_COSINE_KERNELS(double)
#undef SPLINERL_COSINE_KERNELS

}  // namespace splinerl::heads::kernels
