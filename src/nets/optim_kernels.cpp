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

// aten_avx2_norm's remainder: the last r < 8 elements x[0..r) onto the lanes' sum, then
// the square root.
__attribute__((target("avx2,fma"))) float aten_avx2_norm_tail(const float* x, int64_t r, float sum) {
  int64_t d = 0;
  if (r >= 4) {
    float sq[4];
    for (int k = 0; k < 4; ++k) sq[k] = x[k] * x[k];
    for (int k = 0; k < 4; ++k) sum = sum + sq[k];
    d = 4;
  }
  for (; d < r; ++d) sum = __builtin_fmaf(x[d], x[d], sum);
  return __builtin_sqrtf(sum);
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
  return aten_avx2_norm_tail(x + d, n - d, sum);
}

// adam_loop<true, ...> on eight elements at a time, each element the same operations in
// the same order (so the same bits as GCC's vectorization of it, or as the scalar loop),
// with aten_avx2_norm's multiply-adds of the gradients in the same registers' pass; the
// remainder of fewer than eight through adam_loop and aten_avx2_norm's tail.
template <bool kDecay, bool kUnitCorrection>
__attribute__((target("avx2,fma"))) float adam_norm_loop(float* p, const float* g, float* m, float* v, int64_t n,
                                                         const AdamScalars& s) {
  const __m256 beta1 = _mm256_set1_ps(s.beta1), omb1 = _mm256_set1_ps(s.one_minus_beta1);
  const __m256 beta2 = _mm256_set1_ps(s.beta2), omb2 = _mm256_set1_ps(s.one_minus_beta2);
  const __m256 sbc2 = _mm256_set1_ps(s.sqrt_bias_correction2), eps = _mm256_set1_ps(s.eps);
  const __m256 nss = _mm256_set1_ps(s.neg_step_size), wd = _mm256_set1_ps(s.weight_decay);
  __m256 acc = _mm256_setzero_ps();
  int64_t d = 0;
  for (; d + 8 <= n; d += 8) {
    const __m256 raw = _mm256_loadu_ps(g + d), pv = _mm256_loadu_ps(p + d);
    acc = _mm256_fmadd_ps(raw, raw, acc);
    __m256 grad = raw;
    if constexpr (kDecay) grad = _mm256_fmadd_ps(pv, wd, grad);
    __m256 mi = _mm256_mul_ps(_mm256_loadu_ps(m + d), beta1);
    mi = _mm256_fmadd_ps(grad, omb1, mi);
    __m256 vi = _mm256_mul_ps(_mm256_loadu_ps(v + d), beta2);
    vi = _mm256_fmadd_ps(_mm256_mul_ps(omb2, grad), grad, vi);
    const __m256 root = _mm256_sqrt_ps(vi);
    const __m256 denom = _mm256_add_ps(kUnitCorrection ? root : _mm256_div_ps(root, sbc2), eps);
    _mm256_storeu_ps(p + d, _mm256_add_ps(pv, _mm256_div_ps(_mm256_mul_ps(nss, mi), denom)));
    _mm256_storeu_ps(m + d, mi);
    _mm256_storeu_ps(v + d, vi);
  }
  alignas(32) float lane[8];
  _mm256_store_ps(lane, acc);
  float sum = lane[0];
  for (int j = 1; j < 8; ++j) sum = sum + lane[j];
  const float tail = aten_avx2_norm_tail(g + d, n - d, sum);
  adam_loop<true, kDecay, kUnitCorrection>(p + d, g + d, m + d, v + d, n - d, s);
  return tail;
}

float adam_with_norm(float* p, const float* g, float* m, float* v, int64_t n, const AdamScalars& s, bool decay) {
  const bool unit = s.sqrt_bias_correction2 == 1.0f;
  if (decay) {
    return unit ? adam_norm_loop<true, true>(p, g, m, v, n, s) : adam_norm_loop<true, false>(p, g, m, v, n, s);
  }
  return unit ? adam_norm_loop<false, true>(p, g, m, v, n, s) : adam_norm_loop<false, false>(p, g, m, v, n, s);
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
