// The loops of the flat-buffer optimizers (optim.h), free of torch so that their
// translation unit can be compiled with its own floating-point flags (src/CMakeLists.txt:
// -ffp-contract=off, -fno-math-errno, no precompiled header).
#pragma once

#include <cstdint>

namespace splinerl::nets::kernels {

struct AdamScalars {
  float beta1, one_minus_beta1, beta2, one_minus_beta2;
  float sqrt_bias_correction2, eps, neg_step_size, weight_decay;
};

// One Adam step over n elements of parameters p, gradients g, moments m and v.
// fused: the multiply-adds of add-with-alpha and addcmul are one rounding (fmaf).
void adam(float* p, const float* g, float* m, float* v, int64_t n, const AdamScalars& s, bool decay, bool fused);

struct RmspropScalars {
  float alpha, one_minus_alpha, eps, neg_lr;
};

void rmsprop(float* p, const float* g, float* square_avg, int64_t n, const RmspropScalars& s, bool fused);

// to <- keep to + sigma from, as to.mul_(keep).add_(from, sigma) rounds it.
void soft_update(float* to, const float* from, int64_t n, float keep, float sigma, bool fused);

// The L2 norm of x[0..n) as LibTorch 1.13's AVX2 kernel computes it (the last-dimension
// fast path of at::norm for float), bit for bit. Needs AVX2 and FMA; whether ATen runs that
// kernel is for the caller to check (nets::grad_norm probes it).
float aten_avx2_norm(const float* x, int64_t n);

// adam(..., fused = true) and aten_avx2_norm(g, n) in one pass over the gradients: the
// same step, and returns the same norm, bit for bit (AVX2 and FMA; the caller checks that
// ATen fuses and that its norm is that kernel's, as for each of them alone).
float adam_with_norm(float* p, const float* g, float* m, float* v, int64_t n, const AdamScalars& s, bool decay);

// The sum over the rows of x [rows, cols] (row-major) into out [cols], as LibTorch 1.13's
// float sum(0) adds them, for cols % 32 == 0 and rows <= 65536 (the caller checks both, and
// probes that ATen runs that kernel: nets::column_sum_loop_matches_aten).
void aten_column_sums(const float* x, int64_t rows, int64_t cols, float* out);

// a + alpha b and a + (alpha b) c, each rounded once (fused) or twice: what the probe of
// ATen's kernels compares with.
float multiply_add(float a, float alpha, float b, bool fused);
float multiply_multiply_add(float a, float alpha, float b, float c, bool fused);

}  // namespace splinerl::nets::kernels
