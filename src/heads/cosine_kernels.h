// The loops of the fused cosine embedding of IQN and FQF (cosine_embedding.h), free of torch
// so that their translation unit has its own floating-point flags (src/CMakeLists.txt: no
// multiply-add fused by the compiler). Each step is one ATen operation of
// FractionValueNetImpl::forward_reference, rounded as ATen rounds it. Fractions come in rows
// r = 0..R-1 (R = 1: shared by every state; R = B: one row per state) of T each; F is the
// feature size.
#pragma once

#include <cstdint>

namespace splinerl::heads::kernels {

// arg[r, t, i] = taus[r, t] freq[i] (`taus.unsqueeze(-1) * (arange(E) * pi)`), [R T, E].
template <typename T>
void cosine_arguments(const T* taus, const T* freq, int64_t rows, int64_t E, T* arg);

// phi[r, t, f] = relu(e[r, t, f] + bias[f]) (the embedding layer's bias add_ and relu) and
// mixed[b, t, f] = x[b, f] phi[r(b), t, f] (`features.unsqueeze(1) * phi`), with r(b) = b
// when R = B and 0 when R = 1. e, phi [R, T, F]; x [B, F]; mixed [B, T, F].
template <typename T>
void embed_mix_forward(const T* e, const T* bias, const T* x, int64_t B, int64_t R, int64_t Tn, int64_t F, T* phi,
                       T* mixed);

// From the gradient g [B, T, F] of `mixed`: to_x[b, t, f] = g phi (MulBackward0 into the
// features, before its sum over t) and to_phi[b, t, f] = g x (into phi, before its sum over
// b when R = 1). Both [B, T, F].
template <typename T>
void embed_mix_backward(const T* g, const T* phi, const T* x, int64_t B, int64_t R, int64_t Tn, int64_t F, T* to_x,
                        T* to_phi);

// relu's backward: grad[i] = phi[i] <= 0 ? 0 : grad[i] (threshold_backward(grad, phi, 0)),
// in place over n values.
template <typename T>
void relu_backward_in_place(T* grad, const T* phi, int64_t n);

}  // namespace splinerl::heads::kernels
