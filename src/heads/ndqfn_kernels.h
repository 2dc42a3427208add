// The loops of NDQFN's fused head (ndqfn.cpp), free of torch so that their translation
// unit has its own floating-point flags (src/CMakeLists.txt: no multiply-add fused by the
// compiler). Each step is one ATen operation of the head's reference (NdqfnHead::knots and
// ::interpolate), rounded as ATen rounds it. Rows are (batch, action) pairs; each has
// K + 1 knot values y_0 <= ... <= y_K on the fractions 0, 1/K, ..., 1.
#pragma once

#include <cstdint>

namespace splinerl::heads::kernels {

// y[r, 0] = o[r, 0] (the baseline); y[r, k] = o[r, 0] + (inc[r, 0] + ... + inc[r, k - 1])
// for k = 1..K, the running sum in double and rounded to T once per k as ATen's cumsum
// does, then added to the baseline (`cat({base, base + inc.cumsum(-1)}, -1)`).
// o [rows, K + 1], inc [rows, K] (softplus of o[:, 1:], computed by ATen), y [rows, K + 1].
template <typename T>
void knots_forward(const T* o, const T* inc, int64_t rows, int64_t K, T* y);

// cumsum's backward (ATen 1.13: grad.flip(-1).cumsum(-1).flip(-1)): grad_inc[r, k] = the
// sum of grad_y[r, k + 1 .. K], in double from the last term down, rounded once per k.
// grad_y [rows, K + 1], grad_inc [rows, K].
template <typename T>
void knots_backward_cumsum(const T* grad_y, int64_t rows, int64_t K, T* grad_inc);

// Linear interpolation of the knots at fractions taus [tau_rows, N] (tau_rows 1 or B):
// pos = tau K, lo = clamp(floor(pos), 0, K - 1), frac = pos - lo,
// out = y[lo] + frac (y[lo + 1] - y[lo]). y [B, A, K + 1], out [B, A, N]; `lo` and `frac`
// [tau_rows, N] receive the indices and weights (for the backward pass) when not null.
template <typename T>
void interpolate_forward(const T* y, const T* taus, int64_t B, int64_t A, int64_t K, int64_t N, int64_t tau_rows,
                         T* out, int64_t* lo, T* frac);

// Its backward from grad [B, A, N]: grad_y [B, A, K + 1] (overwritten) as the reference's
// graph computes it: grad_d = grad frac, y[lo] gets grad - grad_d and y[lo + 1] gets grad_d,
// each gather's gradient a scatter-add over n in order, the two then added.
template <typename T>
void interpolate_backward(const T* grad, const int64_t* lo, const T* frac, int64_t B, int64_t A, int64_t K,
                          int64_t N, int64_t tau_rows, T* grad_y, T* scratch);

}  // namespace splinerl::heads::kernels
