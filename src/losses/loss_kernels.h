// The elementwise loops of the fused quantile Huber loss (losses.cpp), free of torch so
// that their translation unit has its own floating-point flags (src/CMakeLists.txt: no
// multiply-add fused by the compiler). Each step is one ATen operation of
// losses::quantile_huber_reference, rounded as ATen rounds it.
#pragma once

#include <cstdint>

namespace splinerl::losses::kernels {

// pred [B, N], taus [tau_rows, N] (tau_rows 1 or B), target [B, M], all contiguous.
// Writes delta [B, N, M] = target_j - pred_i and weighted [B, N, M] =
// |tau_i - 1{delta < 0}| L_kappa(delta), the tensor whose mean over j and sum over i is
// the loss.
template <typename T>
void quantile_huber_forward(const T* pred, const T* taus, const T* target, int64_t B, int64_t N, int64_t M,
                            int64_t tau_rows, double kappa, T* delta, T* weighted);

// From the saved delta and taus and the loss's incoming gradient grad [B], the gradient
// of the loss with respect to delta, negated (what SubBackward passes to pred before the
// sum over j): minus_grad_delta [B, N, M].
template <typename T>
void quantile_huber_backward(const T* delta, const T* taus, const T* grad, int64_t B, int64_t N, int64_t M,
                             int64_t tau_rows, double kappa, T* minus_grad_delta);

// The Huber loss of plain DQN on n = rows x cols values: delta = target - pred and
// huber = L_kappa(delta) [rows, cols] (summed over cols by ATen), and its backward from
// the incoming gradient per row: minus_grad_delta [rows, cols].
template <typename T>
void huber_forward(const T* pred, const T* target, int64_t n, double kappa, T* delta, T* huber);
template <typename T>
void huber_backward(const T* delta, const T* grad, int64_t rows, int64_t cols, double kappa, T* minus_grad_delta);

// MMD with the kernel -|x - y| (mmd_unrectified): the pairwise distances
// |a_i - b_j| [B, n, m] of rows a [B, n] and b [B, m], rounded as ATen rounds
// (a.unsqueeze(2) - b.unsqueeze(1)).abs().
template <typename T>
void pairwise_distance(const T* a, const T* b, int64_t B, int64_t n, int64_t m, T* out);
// Their gradient pieces: out[b, i, j] = (scale_b / (n m)) sgn(a_i - b_j), rounded as the
// mean's backward (a division by n m) and abs's (a product with the sign) round it.
template <typename T>
void scaled_signs(const T* a, const T* b, const T* scale, int64_t B, int64_t n, int64_t m, T* out);

// Sums of float32 in the order of ATen 1.13's float sum over a contiguous last dimension,
// where that order is known (aten_order_known): n <= 4 left to right; n = 8, 16, 24, 32 in
// eight lanes (lane l adds elements l, l + 8, ... in turn), then the lanes left to right.
// Other lengths add a tail or a cascade not modelled here. Found by comparing with at::sum
// bit for bit; losses.cpp probes it before relying on it (LibTorch may run another kernel).
bool aten_order_known(int64_t n);
float aten_order_sum(const float* x, int64_t n);

}  // namespace splinerl::losses::kernels
