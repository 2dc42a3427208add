// Flat-buffer optimizer loops (optim_kernels.h). Compiled with -ffp-contract=off, so
// the compiler fuses no multiply and add by itself: where ATen's kernels round once, the
// loops say so with __builtin_fmaf; and with -fno-math-errno, so that sqrt vectorizes.
#include "optim_kernels.h"

#include <cmath>

namespace splinerl::nets::kernels {

namespace {

// ------------------------------------------------------------------------------------------
// The loops. Each line is one ATen operation of torch::optim::Adam::step (1.13), in its
// order; kFused says whether that ATen build fuses add-with-alpha and addcmul.
// ------------------------------------------------------------------------------------------

template <bool kFused, bool kDecay>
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
    const float denom = __builtin_sqrtf(vi) / s.sqrt_bias_correction2 + s.eps;
    p[i] = p[i] + (s.neg_step_size * mi) / denom;  // p.addcdiv_(exp_avg, denom, -step_size)
    m[i] = mi;
    v[i] = vi;
  }
}

__attribute__((target("avx2,fma"))) void adam_fused(float* p, const float* g, float* m, float* v, int64_t n,
                                                    const AdamScalars& s, bool decay) {
  if (decay) {
    adam_loop<true, true>(p, g, m, v, n, s);
  } else {
    adam_loop<true, false>(p, g, m, v, n, s);
  }
}

void adam_plain(float* p, const float* g, float* m, float* v, int64_t n, const AdamScalars& s, bool decay) {
  if (decay) {
    adam_loop<false, true>(p, g, m, v, n, s);
  } else {
    adam_loop<false, false>(p, g, m, v, n, s);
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
