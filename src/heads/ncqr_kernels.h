// The loops of NC-QR's fused head (ncqr.cpp), free of torch so that their translation unit
// has its own floating-point flags (src/CMakeLists.txt: no multiply-add fused by the
// compiler). Each step is one ATen operation of the head's reference
// (NcqrHead::values_reference), rounded as ATen rounds it. Rows are (batch, action)
// pairs; each has N softmax weights p and the two raw outputs (alpha, beta) of Eq. 8.
#pragma once

#include <cstdint>

namespace splinerl::heads::kernels {

// iota[r, n] = p[r, 0] + ... + p[r, n], the running sum in double rounded to T once per n
// (ATen's cumsum); v[r, n] = relu(ab[r, 0]) iota[r, n] + ab[r, 1], the product and the sum
// each rounded (`alpha * iota + beta`). p, iota, v [rows, N]; ab [rows, 2].
template <typename T>
void ncqr_forward(const T* p, const T* ab, int64_t rows, int64_t N, T* iota, T* v);

// The gradient reaching the cumsum's input from the values' gradient g [rows, N]:
// g relu(ab[r, 0]) (MulBackward's grad * alpha), then cumsum's backward (ATen 1.13:
// grad.flip(-1).cumsum(-1).flip(-1)): out[r, n] = the sum of those over n' >= n, in double
// from the last term down, rounded once per n. out [rows, N].
template <typename T>
void ncqr_backward_cumsum(const T* g, const T* ab, int64_t rows, int64_t N, T* out);

// The gradient of the raw outputs ab [rows, 2] from those of alpha and beta, ga and gb
// [rows]: relu's backward (threshold_backward(ga, relu(ab0), 0)) into column 0 and gb into
// column 1, each added to the zero that the other select's backward leaves there (as
// autograd sums the two). grad_ab [rows, 2].
template <typename T>
void ncqr_backward_scale(const T* ga, const T* gb, const T* ab, int64_t rows, T* grad_ab);

}  // namespace splinerl::heads::kernels
