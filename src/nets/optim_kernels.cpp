// Flat-buffer optimizer loops (optim_kernels.h). Compiled with -ffp-contract=off, so
// the compiler fuses no multiply and add by itself: where ATen's kernels round once, the
// loops say so with __builtin_fmaf; and with -fno-math-errno, so that sqrt vectorizes.
#include "optim_kernels.h"

#include <cmath>
#include <vector>

#include <immintrin.h>

namespace splinerl::nets::kernels {

namespace {

// ------------------------------------------------------------------------------------------
// The loops. Each line is one ATen operation of torch::optim::Adam::step (1.13), in its
// order; kFused says whether that ATen build fuses add-with-alpha and addcmul.
// ------------------------------------------------------------------------------------------

template <bool kFused, bool kDecay, bool kUnitCorrection>
[[gnu::always_inline]] inline void adam_loop(float* __restrict p, const float* __restrict g, float* __restrict m,
                                             float* __restrict v, int64_t n, const AdamScalars& s) {
  for (int64_t i = 0; i < n; ++i) {
    float grad = g[i];
    if constexpr (kDecay) {  // grad = grad.add(p, weight_decay)
      grad = kFused ? __builtin_fmaf(p[i], s.weight_decay, grad) : grad + s.weight_decay * p[i];
    }
    float mi = m[i] * s.beta1;  // exp_avg.mul_(beta1).add_(grad, 1 - beta1)
    mi = kFused ? __builtin_fmaf(grad, s.one_minus_beta1, mi) : mi + s.one_minus_beta1 * grad;
    float vi = v[i] * s.beta2;  // exp_avg_sq.mul_(beta2).addcmul_(grad, grad, 1 - beta2)
    const float scaled = s.one_minus_beta2 * grad;
    vi = kFused ? __builtin_fmaf(scaled, grad, vi) : vi + scaled * grad;
    // denom = (exp_avg_sq.sqrt() / sqrt(bias_correction2)).add_(eps)
    // Past the step where sqrt(bias_correction2) rounds to 1.0f (16,588 steps at the
    // default beta2 0.999), the division is by exactly 1 and returns its operand's bits,
    // so it is skipped: one of the loop's three sqrt/div instructions.
    const float root = __builtin_sqrtf(vi);
    const float denom = (kUnitCorrection ? root : root / s.sqrt_bias_correction2) + s.eps;
    p[i] = p[i] + (s.neg_step_size * mi) / denom;  // p.addcdiv_(exp_avg, denom, -step_size)
    m[i] = mi;
    v[i] = vi;
  }
}

__attribute__((target("avx2,fma"))) void adam_fused(float* p, const float* g, float* m, float* v, int64_t n,
                                                    const AdamScalars& s, bool decay) {
  const bool unit = s.sqrt_bias_correction2 == 1.0f;
  if (decay) {
    unit ? adam_loop<true, true, true>(p, g, m, v, n, s) : adam_loop<true, true, false>(p, g, m, v, n, s);
  } else {
    unit ? adam_loop<true, false, true>(p, g, m, v, n, s) : adam_loop<true, false, false>(p, g, m, v, n, s);
  }
}

void adam_plain(float* p, const float* g, float* m, float* v, int64_t n, const AdamScalars& s, bool decay) {
  const bool unit = s.sqrt_bias_correction2 == 1.0f;
  if (decay) {
    unit ? adam_loop<false, true, true>(p, g, m, v, n, s) : adam_loop<false, true, false>(p, g, m, v, n, s);
  } else {
    unit ? adam_loop<false, false, true>(p, g, m, v, n, s) : adam_loop<false, false, false>(p, g, m, v, n, s);
  }
}

// torch::optim::RMSprop::step (1.13), not centered, no momentum, no weight decay.
template <bool kFused>
[[gnu::always_inline]] inline void rmsprop_loop(float* __restrict p, const float* __restrict g,
                                                float* __restrict sq, int64_t n, const RmspropScalars& s) {
  for (int64_t i = 0; i < n; ++i) {
    const float grad = g[i];
    float a = sq[i] * s.alpha;  // square_avg.mul_(alpha).addcmul_(grad, grad, 1 - alpha)
    const float scaled = s.one_minus_alpha * grad;
    a = kFused ? __builtin_fmaf(scaled, grad, a) : a + scaled * grad;
    const float avg = __builtin_sqrtf(a) + s.eps;  // square_avg.sqrt().add_(eps)
    p[i] = p[i] + (s.neg_lr * grad) / avg;         // p.addcdiv_(grad, avg, -lr)
    sq[i] = a;
  }
}

__attribute__((target("avx2,fma"))) void rmsprop_fused(float* p, const float* g, float* sq, int64_t n,
                                                       const RmspropScalars& s) {
  rmsprop_loop<true>(p, g, sq, n, s);
}

void rmsprop_plain(float* p, const float* g, float* sq, int64_t n, const RmspropScalars& s) {
  rmsprop_loop<false>(p, g, sq, n, s);
}


template <bool kFused>
[[gnu::always_inline]] inline void soft_update_loop(float* __restrict to, const float* __restrict from, int64_t n,
                                                    float keep, float sigma) {
  for (int64_t i = 0; i < n; ++i) {
    const float kept = to[i] * keep;  // to.mul_(1 - sigma)
    to[i] = kFused ? __builtin_fmaf(from[i], sigma, kept) : kept + sigma * from[i];  // .add_(from, sigma)
  }
}

__attribute__((target("avx2,fma"))) void soft_update_fused(float* to, const float* from, int64_t n, float keep,
                                                           float sigma) {
  soft_update_loop<true>(to, from, n, keep, sigma);
}

void soft_update_plain(float* to, const float* from, int64_t n, float keep, float sigma) {
  soft_update_loop<false>(to, from, n, keep, sigma);
}

}  // namespace

// The vector loop: one accumulator of 8 lanes, a multiply-add per element (as the AVX2 build
// of ATen contracts acc_vec += data_vec * data_vec), then the lanes added left to right. The
// remainder (fewer than 8): GCC vectorized ATen's scalar loop `buffer[0] += x * x` four
// elements at a time where four are left, the squares rounded and then added in order, and
// contracted the last 0-3 into multiply-adds. Found by comparing with at::norm bit for bit
// (tests/core/test_optim.cpp, GradNorm.*), not assumed.
__attribute__((target("avx2,fma"))) float aten_avx2_norm(const float* x, int64_t n) {
  __m256 acc = _mm256_setzero_ps();
  int64_t d = 0;
  for (; d + 8 <= n; d += 8) {
    const __m256 v = _mm256_loadu_ps(x + d);
    acc = _mm256_fmadd_ps(v, v, acc);
  }
  alignas(32) float lane[8];
  _mm256_store_ps(lane, acc);
  float sum = lane[0];
  for (int j = 1; j < 8; ++j) sum = sum + lane[j];
  if (n - d >= 4) {
    float sq[4];
    for (int k = 0; k < 4; ++k) sq[k] = x[d + k] * x[d + k];
    for (int k = 0; k < 4; ++k) sum = sum + sq[k];
    d += 4;
  }
  for (; d < n; ++d) sum = __builtin_fmaf(x[d], x[d], sum);
  return __builtin_sqrtf(sum);
}

// ATen 1.13's float sum over the rows of a [rows, cols] matrix, per column, for cols a
// multiple of 32 (four vectors of eight columns at a time) and rows <= 2^16: a cascade of four
// accumulators in blocks of 16 rows. Block after block is added into level 0, level 0 into
// level 1 (and so on up while the row count is a multiple of 16^l), each level cleared as it
// is carried; the last rows into level 0; then levels 1, 2, 3 added to level 0 in turn.
void aten_column_sums(const float* x, int64_t rows, int64_t cols, float* out) {
  std::vector<float> level(static_cast<size_t>(4 * cols), 0.0f);
  float* acc[4] = {level.data(), level.data() + cols, level.data() + 2 * cols, level.data() + 3 * cols};
  int64_t i = 0;
  while (i + 16 <= rows) {
    for (int64_t r = 0; r < 16; ++r, ++i) {
      const float* row = x + i * cols;
      for (int64_t j = 0; j < cols; ++j) acc[0][j] = acc[0][j] + row[j];
    }
    for (int l = 1; l < 4; ++l) {
      for (int64_t j = 0; j < cols; ++j) {
        acc[l][j] = acc[l][j] + acc[l - 1][j];
        acc[l - 1][j] = 0.0f;
      }
      if ((i & (int64_t{15} << (4 * l))) != 0) break;
    }
  }
  for (; i < rows; ++i) {
    const float* row = x + i * cols;
    for (int64_t j = 0; j < cols; ++j) acc[0][j] = acc[0][j] + row[j];
  }
  for (int64_t j = 0; j < cols; ++j) out[j] = ((acc[0][j] + acc[1][j]) + acc[2][j]) + acc[3][j];
}

void soft_update(float* to, const float* from, int64_t n, float keep, float sigma, bool fused) {
  if (fused) {
    soft_update_fused(to, from, n, keep, sigma);
  } else {
    soft_update_plain(to, from, n, keep, sigma);
  }
}

void adam(float* p, const float* g, float* m, float* v, int64_t n, const AdamScalars& s, bool decay, bool fused) {
  if (fused) {
    adam_fused(p, g, m, v, n, s, decay);
  } else {
    adam_plain(p, g, m, v, n, s, decay);
  }
}

void rmsprop(float* p, const float* g, float* square_avg, int64_t n, const RmspropScalars& s, bool fused) {
  if (fused) {
    rmsprop_fused(p, g, square_avg, n, s);
  } else {
    rmsprop_plain(p, g, square_avg, n, s);
  }
}

float multiply_add(float a, float alpha, float b, bool fused) { return fused ? std::fmaf(b, alpha, a) : a + alpha * b; }

float multiply_multiply_add(float a, float alpha, float b, float c, bool fused) {
  const float scaled = alpha * b;
  return fused ? std::fmaf(scaled, c, a) : a + scaled * c;
}

}  // namespace splinerl::nets::kernels
