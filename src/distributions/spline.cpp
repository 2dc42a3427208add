// Fused forward and analytic backward of the rational-quadratic spline quantile function.
// Notation follows the paper: bin k spans [x_k, x_{k+1}] in tau and [y_k, y_{k+1}] in the
// normalized value; W = x_{k+1} - x_k, H = y_{k+1} - y_k, g = H / W (the bin's secant
// slope g_k), theta = h_k(tau) = (tau - x_k) / W, t = theta (1 - theta).
//   f(tau) = y_k + H (g theta^2 + d_k t) / (g + (d_k + d_{k+1} - 2 g) t)        (Eq. 11)
//
// Both entry points end in one kernel over rows of packed parameters [M, 3K+1] (K width
// logits, K height logits, K-1 derivative logits, alpha, beta). The forward kernel builds
// each row's knots (softmax, softplus, exp: the only transcendentals besides the mean's one
// per bin), evaluates the queries, and, only when a gradient will be needed, keeps the knots
// (and the mean's per-bin partial derivatives) for the backward kernel, which reloads them
// instead of recomputing anything. The graph gets one node (SplineFunctionBackward) whose
// inputs are params and tau, so a head's linear output receives its gradient as one tensor.
// Non-finite logits are detected inside the forward kernel (a NaN-propagating sum per row)
// and reported afterwards by a scan that names the argument. The forward kernel takes rows
// four at a time where it can (forward_lanes, "Four rows at once"), and the backward the
// same groups (backward_lanes), with the bits of the one-row code they transliterate.
#include "splinerl/distributions/spline.h"

#include "spline_reference.h"
#include "splinerl/common/kernels.h"

#include "../common/vector_clones.h"

#include <ATen/Parallel.h>
#include <c10/util/SmallVector.h>
#include <c10/util/accumulate.h>
#include <torch/csrc/autograd/function.h>
#include <torch/csrc/autograd/functions/utils.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <mutex>
#include <string>
#include <type_traits>
#include <vector>

namespace splinerl::distributions {

using torch::Tensor;
using torch::autograd::variable_list;

void SplineOptions::validate(int64_t K) const {
  TORCH_CHECK(K >= 1, "spline: number of bins K must be >= 1, got ", K);
  TORCH_CHECK(std::isfinite(min_bin_width) && min_bin_width > 0 && min_bin_width * K < 1,
              "spline: min_bin_width must be in (0, 1/K) = (0, ", 1.0 / K, ") for K = ", K,
              ", got ", min_bin_width);
  TORCH_CHECK(std::isfinite(min_bin_height) && min_bin_height > 0 && min_bin_height * K < 1,
              "spline: min_bin_height must be in (0, 1/K) = (0, ", 1.0 / K, ") for K = ", K,
              ", got ", min_bin_height);
  TORCH_CHECK(std::isfinite(min_derivative) && min_derivative >= 0,
              "spline: min_derivative must be finite and >= 0, got ", min_derivative);
  TORCH_CHECK(std::isfinite(boundary_derivative) && boundary_derivative > 0,
              "spline: boundary_derivative must be finite and > 0, got ", boundary_derivative);
  TORCH_CHECK(quadrature_order >= 1 && quadrature_order <= 64,
              "spline: quadrature_order must be in [1, 64], got ", quadrature_order);
  TORCH_CHECK(scale_map == ScaleMap::Exp || scale_map == ScaleMap::Softplus || scale_map == ScaleMap::Bounded,
              "spline: scale_map must be Exp, Softplus or Bounded, got ", static_cast<int>(scale_map));
  TORCH_CHECK(scale_map != ScaleMap::Bounded || (std::isfinite(max_range) && max_range > 1),
              "spline: max_range must be finite and > 1 with the bounded scale map, got ", max_range);
  TORCH_CHECK(derivative_scale == DerivativeScale::Range || derivative_scale == DerivativeScale::Absolute,
              "spline: derivative_scale must be Range or Absolute, got ", static_cast<int>(derivative_scale));
}

// ---------------------------------------------------------------------------------------
// Gauss-Legendre quadrature on [0, 1]
// ---------------------------------------------------------------------------------------

void gauss_legendre_unit(int order, std::vector<double>& nodes, std::vector<double>& weights) {
  TORCH_CHECK(order >= 1 && order <= 64, "gauss_legendre_unit: order must be in [1, 64], got ", order);
  const int n = order;
  nodes.assign(n, 0.0);
  weights.assign(n, 0.0);
  for (int i = 0; i < (n + 1) / 2; ++i) {
    // Newton's method on the Legendre polynomial P_n, from the usual cosine guess.
    double z = std::cos(M_PI * (i + 0.75) / (n + 0.5));
    double dp = 1.0;
    for (int it = 0; it < 100; ++it) {
      double p1 = 1.0, p2 = 0.0;  // P_j(z), P_{j-1}(z)
      for (int j = 1; j <= n; ++j) {
        const double p3 = p2;
        p2 = p1;
        p1 = ((2.0 * j - 1.0) * z * p2 - (j - 1.0) * p3) / j;
      }
      dp = n * (z * p1 - p2) / (z * z - 1.0);
      const double step = p1 / dp;
      z -= step;
      if (std::abs(step) < 1e-15) break;
    }
    // Map [-1, 1] to [0, 1]: nodes (1 +- z)/2, weights halved so that they sum to 1.
    const double w = 1.0 / ((1.0 - z * z) * dp * dp);
    nodes[i] = 0.5 * (1.0 - z);
    nodes[n - 1 - i] = 0.5 * (1.0 + z);
    weights[i] = w;
    weights[n - 1 - i] = w;
  }
}

namespace {

struct Quadrature {
  std::vector<double> nodes, weights;
};

const Quadrature& quadrature(int order) {
  static std::array<Quadrature, 65> table;
  static std::array<std::once_flag, 65> once;
  std::call_once(once[order], [order] {
    gauss_legendre_unit(order, table[order].nodes, table[order].weights);
  });
  return table[order];
}

// ---------------------------------------------------------------------------------------
// Transcendentals over short arrays
// ---------------------------------------------------------------------------------------
// exp, log1p and atan over the K logits (or bins) of a row, in place. On x86-64 glibc
// >= 2.35 with AVX2 and FMA, four at a time through glibc's libmvec (the vector variants GCC
// itself calls for vectorized loops; documented accuracy within 4 ulp, in practice 1-2, so
// the results agree with the scalar libm ones far below the tests' 1e-10), else, and for the
// remainder, the scalar libm function. Which path runs depends only on the CPU, never on
// the batch, so a row gives the same bits alone or in any batch.
#if defined(__x86_64__) && defined(__GLIBC__) && \
    (__GLIBC__ > 2 || (__GLIBC__ == 2 && __GLIBC_MINOR__ >= 35))
#define SPLINERL_SPLINE_MVEC 1
#include <immintrin.h>
#pragma GCC push_options
#pragma GCC target("avx2,fma")
extern "C" {  // the target attribute again for clang, which does not apply the pragma to declarations
__attribute__((target("avx2,fma"))) __m256d _ZGVdN4v_exp(__m256d);
__attribute__((target("avx2,fma"))) __m256d _ZGVdN4v_log1p(__m256d);
__attribute__((target("avx2,fma"))) __m256d _ZGVdN4v_atan(__m256d);
}
__attribute__((target("avx2,fma"))) void mvec_exp(double* v, int64_t n) {
  for (int64_t i = 0; i < n; i += 4) _mm256_storeu_pd(v + i, _ZGVdN4v_exp(_mm256_loadu_pd(v + i)));
}
__attribute__((target("avx2,fma"))) void mvec_log1p(double* v, int64_t n) {
  for (int64_t i = 0; i < n; i += 4)
    _mm256_storeu_pd(v + i, _ZGVdN4v_log1p(_mm256_loadu_pd(v + i)));
}
__attribute__((target("avx2,fma"))) void mvec_atan(double* v, int64_t n) {
  for (int64_t i = 0; i < n; i += 4) _mm256_storeu_pd(v + i, _ZGVdN4v_atan(_mm256_loadu_pd(v + i)));
}
#pragma GCC pop_options
bool have_avx2_fma() {
  __builtin_cpu_init();  // this may run among the static constructors, before libgcc's
  return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
}
const bool kHaveAvx2 = have_avx2_fma();
#endif

enum class Fn { Exp, Log1p, Atan };

// F on the n elements of a row (kRows = 1), or on the [n][4] elements of four interleaved
// rows (kRows = 4, the four-row kernel's): element i of every row through libmvec where
// i < n rounded down to 4, so a row's element gets the same function in either layout.
template <Fn F, int kRows = 1>
inline void apply_fn(double* v, int64_t n) {
  int64_t done = 0;
#ifdef SPLINERL_SPLINE_MVEC
  if (kHaveAvx2 && n >= 4) {
    done = n & ~int64_t{3};
    if constexpr (F == Fn::Exp) mvec_exp(v, kRows * done);
    if constexpr (F == Fn::Log1p) mvec_log1p(v, kRows * done);
    if constexpr (F == Fn::Atan) mvec_atan(v, kRows * done);
  }
#endif
  for (int64_t i = kRows * done; i < kRows * n; ++i) {
    if constexpr (F == Fn::Exp) v[i] = std::exp(v[i]);
    if constexpr (F == Fn::Log1p) v[i] = std::log1p(v[i]);
    if constexpr (F == Fn::Atan) v[i] = std::atan(v[i]);
  }
}

// ---------------------------------------------------------------------------------------
// One row: knots from logits (Eq. 12-13)
// ---------------------------------------------------------------------------------------

struct Params {
  int64_t K;
  double min_w, min_h, min_d, bound_d;
  bool softplus_scale = false;  // SplineOptions::scale_map == ScaleMap::Softplus
  double max_range = 0.0;       // SplineOptions::max_range with ScaleMap::Bounded, else 0
  bool absolute_d = false;      // SplineOptions::derivative_scale == DerivativeScale::Absolute
};

// A row's knots in a flat array of doubles (the forward pass writes it straight into the
// tensor kept for backward when a gradient is needed, else into per-chunk scratch):
//   sw [K] sh [K]     softmax of the width / height logits
//   x, y, d [K+1]     normalized knots (y in [0, 1], d before the exp(alpha) scale)
//   sig [K-1]         sigmoid of the derivative logits (softplus')
//   scale [1]         exp(alpha) (Eq. 13), softplus(alpha) or R / (1 + (R - 1) exp(-alpha))
//   phi [4K]          only with the mean and a gradient: per bin Phi, dPhi/dg, dPhi/dd_k,
//                     dPhi/dd_{k+1} (see bin_phi)
// Rows that the four-row forward kernel wrote are interleaved in the saved tensor: element
// e of lane l of a group at 4 e + l. RowAt<4> reads one such row through Span<4>; RowAt<1>
// (Row) is a contiguous row with plain pointers.
template <int kStride>
struct Span {
  double* p;
  double& operator[](int64_t i) const { return p[i * kStride]; }
  double& operator*() const { return *p; }
  Span operator+(int64_t i) const { return {p + i * kStride}; }
};

template <int kStride>
struct RowAt {
  using Ptr = std::conditional_t<kStride == 1, double*, Span<kStride>>;
  Ptr sw, sh, x, y, d, sig, scale, phi;
  RowAt(double* b, int64_t K)
      : sw(at(b, 0)), sh(at(b, K)), x(at(b, 2 * K)), y(at(b, 3 * K + 1)), d(at(b, 4 * K + 2)),
        sig(at(b, 5 * K + 3)), scale(at(b, 6 * K + 2)), phi(at(b, 6 * K + 3)) {}
  static int64_t size(int64_t K, bool with_phi) { return 6 * K + 3 + (with_phi ? 4 * K : 0); }

 private:
  static Ptr at(double* b, int64_t offset) {
    if constexpr (kStride == 1) {
      return b + offset;
    } else {
      return Ptr{b + offset * kStride};
    }
  }
};
using Row = RowAt<1>;

// Gradient accumulators with respect to a row's normalized knots.
struct Grad {
  double *gx, *gy, *gd;
  Grad(double* b, int64_t K) : gx(b), gy(b + K + 1), gd(b + 2 * (K + 1)) {}
  static int64_t size(int64_t K) { return 3 * (K + 1); }
};

// Softmax of K logits into s, then the cumulative knots (Eq. 12): knot_0 = 0, knot_K = 1
// exactly. Returns a sum that is NaN exactly when a logit is NaN or infinite.
template <typename T>
inline double softmax_knots(const T* l, int64_t K, double min_v, double* s, double* knot) {
  double mx = static_cast<double>(l[0]), chk = 0.0;
  for (int64_t i = 0; i < K; ++i) {
    const double v = static_cast<double>(l[i]);
    chk += v - v;  // 0 for finite v, NaN for NaN and +-inf
    mx = std::max(mx, v);
  }
  for (int64_t i = 0; i < K; ++i) s[i] = static_cast<double>(l[i]) - mx;
  apply_fn<Fn::Exp>(s, K);
  double sum = 0.0;
  for (int64_t i = 0; i < K; ++i) sum += s[i];
  const double inv = 1.0 / sum, c = 1.0 - min_v * K;
  for (int64_t i = 0; i < K; ++i) s[i] *= inv;
  double acc = 0.0;
  knot[0] = 0.0;
  for (int64_t k = 1; k < K; ++k) {
    acc += min_v + c * s[k - 1];
    knot[k] = acc;
  }
  knot[K] = 1.0;
  return chk;
}

// The range q(1) - q(0) from alpha: Eq. 13's exp(alpha); softplus(alpha) = max(alpha, 0) +
// log1p(exp(-|alpha|)) with ScaleMap::Softplus; R / (1 + (R - 1) exp(-alpha)) with
// ScaleMap::Bounded (max_range R > 1).
inline double scale_of(const Params& p, double alpha) {
  if (p.softplus_scale) return std::max(alpha, 0.0) + std::log1p(std::exp(-std::abs(alpha)));
  if (p.max_range > 0) return p.max_range / (1.0 + (p.max_range - 1.0) * std::exp(-alpha));
  return std::exp(alpha);
}

// Builds a row's knots from its packed logits `in` [3K+1]. Returns NaN when an input is
// not finite (0 otherwise).
template <typename T>
inline double build_row(const Params& p, const T* in, const Row& r) {
  const int64_t K = p.K;
  double chk = softmax_knots(in, K, p.min_w, r.sw, r.x);
  chk += softmax_knots(in + K, K, p.min_h, r.sh, r.y);
  // Section 3.1: fixed endpoint derivatives; softplus for the inner knots.
  r.d[0] = p.bound_d;
  r.d[K] = p.bound_d;
  // softplus(v) = max(v, 0) + log1p(e) and sigmoid(v) from the same e = exp(-|v|); e is
  // built in sig, log1p(e) in d[1..K-1], then both are finished in place.
  const T* dl = in + 2 * K;
  double* e = r.sig;
  double* lg = r.d + 1;
  for (int64_t k = 0; k + 1 < K; ++k) {
    const double v = static_cast<double>(dl[k]);
    chk += v - v;
    e[k] = -std::abs(v);
  }
  apply_fn<Fn::Exp>(e, K - 1);
  for (int64_t k = 0; k + 1 < K; ++k) lg[k] = e[k];
  apply_fn<Fn::Log1p>(lg, K - 1);
  for (int64_t k = 0; k + 1 < K; ++k) {
    const double v = static_cast<double>(dl[k]);
    const double inv = 1.0 / (1.0 + e[k]);
    lg[k] += p.min_d + std::max(v, 0.0);
    e[k] = v >= 0 ? inv : e[k] * inv;
  }
  const double alpha = static_cast<double>(in[3 * K - 1]), beta = static_cast<double>(in[3 * K]);
  chk += (alpha - alpha) + (beta - beta);
  *r.scale = scale_of(p, alpha);
  // DerivativeScale::Absolute: the derivatives above are dq/dtau itself (the paper's
  // softplus(v^D)), so the unit square's are those divided by the range.
  if (p.absolute_d) {
    const double inv = 1.0 / *r.scale;
    for (int64_t k = 0; k <= K; ++k) r.d[k] *= inv;
  }
  return chk;
}

// Index of the bin holding tau: the number of inner knots x_1..x_{K-1} that are <= tau.
// tau = x_k exactly lands at the left edge of bin k; tau = 1 in the last bin. A branch-free
// count for the usual small K (no mispredicted branches), binary search beyond.
inline int64_t find_bin(const double* x, int64_t K, double tau) {
  if (K <= 48) {
    int64_t n = 0;
    for (int64_t k = 1; k < K; ++k) n += x[k] <= tau ? 1 : 0;
    return n;
  }
  return std::upper_bound(x + 1, x + K, tau) - (x + 1);
}

// ---------------------------------------------------------------------------------------
// Eq. 11 in one bin, with its partial derivatives
// ---------------------------------------------------------------------------------------

struct BinValue {
  double f;      // normalized value
  double slope;  // normalized df/dtau (only when asked)
};

// The arithmetic of one bin below is written once for V = double (one row) and for V = a
// vector of four rows' doubles (forward_lanes, "Four rows at once"), with selects in place
// of branches: max_of and min_of are std::max and std::min, (a < b) ? b : a and (b < a) ? b
// : a, and splat<V>(s) is s in every lane.
//
// Every function from here on that takes or returns a vector is inlined into the clones
// of forward_lanes (always_inline, and flatten on forward_lanes for these templates, which
// the one-row code leaves to the inliner), so none is ever called across the vector ABI
// that -Wpsabi warns about; the pragma holds to the end of the file, where GCC reports it.
#pragma GCC diagnostic ignored "-Wpsabi"
template <class V>
inline V splat(double s) {
  if constexpr (std::is_same_v<V, double>) {
    return s;
  } else {
    return V{s, s, s, s};
  }
}
template <class V>
inline V max_of(V a, V b) {
  return a < b ? b : a;
}
template <class V>
inline V min_of(V a, V b) {
  return b < a ? b : a;
}

// The pieces of Eq. 11 at tau inside bin k (knots x_k, x_{k+1}, y_k, y_{k+1}, d_k, d_{k+1})
// that the value and its partials share. Two divisions (1 / W and 1 / den); everything
// else multiplies.
template <class V>
struct BinPointOf {
  V inv_W, H, g, th, t, d0, d1, c, inv_den, ratio;  // ratio = the rational part of f
};
template <class V>
inline BinPointOf<V> bin_point_of(V xk, V xk1, V yk, V yk1, V d0, V d1, V tau) {
  BinPointOf<V> p;
  p.inv_W = 1.0 / (xk1 - xk);
  p.H = yk1 - yk;
  p.g = p.H * p.inv_W;
  // tau at the right edge (tau = 1 in the last bin) gives theta = 1 exactly.
  const V th = tau >= xk1 ? splat<V>(1.0) : (tau - xk) * p.inv_W;
  p.th = min_of(splat<V>(1.0), max_of(splat<V>(0.0), th));
  p.t = p.th * (1.0 - p.th);
  p.d0 = d0;
  p.d1 = d1;
  p.c = p.d0 + p.d1 - 2.0 * p.g;
  p.inv_den = 1.0 / (p.g + p.c * p.t);
  p.ratio = p.H * (p.g * p.th * p.th + p.d0 * p.t) * p.inv_den;
  return p;
}
// The partial derivatives of f = y_k + ratio into part[0..6]: df/dx_k, df/dx_{k+1},
// df/dy_k, df/dy_{k+1}, df/dd_k, df/dd_{k+1} and df/dtau.
template <class V>
inline void bin_partials(const BinPointOf<V>& p, V* part) {
  const V inv_W = p.inv_W, H = p.H, g = p.g, th = p.th, t = p.t, d0 = p.d0, c = p.c;
  const V inv_den = p.inv_den, ratio = p.ratio;
  const V omt = 1.0 - 2.0 * t;
  const V one_m_2th = 1.0 - 2.0 * th;
  const V dr_dH = ((2.0 * g * th * th + d0 * t) - ratio * omt * inv_W) * inv_den;
  const V dr_dW = ((-g * g * th * th) + ratio * g * omt * inv_W) * inv_den;
  const V dr_dth = (H * (2.0 * g * th + d0 * one_m_2th) - ratio * c * one_m_2th) * inv_den;
  // theta = (tau - x_k) / W: d/dtau = 1/W, d/dx_k = -1/W, d/dW = -theta/W.
  const V dth = dr_dth * inv_W;
  const V df_dW = dr_dW - dth * th;
  part[0] = -dth - df_dW;  // W = x_{k+1} - x_k
  part[1] = df_dW;
  part[2] = 1.0 - dr_dH;  // H = y_{k+1} - y_k, plus the y_k term
  part[3] = dr_dH;
  part[4] = (H - ratio) * t * inv_den;
  part[5] = -ratio * t * inv_den;
  part[6] = dth;
}

using BinPoint = BinPointOf<double>;
template <class R>
inline BinPoint bin_point(const R& r, int64_t k, double tau) {
  return bin_point_of<double>(r.x[k], r.x[k + 1], r.y[k], r.y[k + 1], r.d[k], r.d[k + 1], tau);
}

template <bool kSlope, class R>
inline BinValue eval_bin(const R& r, int64_t k, double tau) {
  const BinPoint p = bin_point(r, k, tau);
  BinValue e;
  e.f = r.y[k] + p.ratio;
  if constexpr (kSlope) {
    const double om = 1.0 - p.th;
    e.slope = p.g * p.g * (p.d1 * p.th * p.th + 2.0 * p.g * p.t + p.d0 * om * om) * (p.inv_den * p.inv_den);
  } else {
    e.slope = 0.0;
  }
  return e;
}

// Eq. 11 inside bin k with its partial derivatives: returns f and writes them, as
// bin_partials orders them, into part[0..6].
template <class R>
inline double eval_bin_partials(const R& r, int64_t k, double tau, double* part) {
  const BinPoint p = bin_point(r, k, tau);
  bin_partials(p, part);
  return r.y[k] + p.ratio;
}

// Adds coef * (partials of f in bin k) to the knot gradients; returns coef * df/dtau.
template <class P>
inline double add_partials(const Grad& gr, int64_t k, const P& part, double coef) {
  gr.gx[k] += coef * part[0];
  gr.gx[k + 1] += coef * part[1];
  gr.gy[k] += coef * part[2];
  gr.gy[k + 1] += coef * part[3];
  gr.gd[k] += coef * part[4];
  gr.gd[k + 1] += coef * part[5];
  return coef * part[6];
}

// ---------------------------------------------------------------------------------------
// Closed-form bin integral (the exact mean)
// ---------------------------------------------------------------------------------------

// Phi(g, d0, d1) = integral over theta in [0, 1] of r(theta) / H, where r is the rational
// part of Eq. 11, with its partial derivatives. With u = theta (1 - theta) and
// c = d0 + d1 - 2 g, r / H = (g theta + (d0 - g) u) / (g + c u); g + c u is symmetric
// about theta = 1/2, so the integral of theta / (g + c u) is half of
// J0 = integral of 1 / (g + c u), and with G = g J0,
//   Phi = G / 2 + (d0 - g) R,  R = (1 - G) / c.
// With A = g + c / 4 > 0:
//   c > 0: J0 = 2 atanh(s / 2) / (A s), s = sqrt(c / A) in (0, 2). Since
//          2 - s = 4 g / (A (2 + s)), 2 atanh(s / 2) = log1p(s A (2 + s) / (2 g)) without
//          the cancellation of 2 - s when s is near 2.
//   c < 0: J0 = 2 atan(s / 2) / (A s), s = sqrt(-c / A) in (0, 2).
// Derivatives need no further transcendental: J2 = integral of (g + c u)^-2 satisfies
// (2 g + c / 2) J2 - J0 = 1 / g (integrate d/dtheta[(theta - 1/2) / (g + c u)]), so
// J2 = (1 + G) / (2 A g); dJ0/dg = -J2 and, J0 being homogeneous of degree -1,
// dJ0/dc = (g J2 - J0) / c = P / c. Hence, at fixed (g, d0, c),
//   dG/dg = -P, dG/dc = g P / c, dR/dg = P / c, dR/dc = -(g P / c + R) / c,
// and the chain through c = d0 + d1 - 2 g gives d/dg - 2 d/dc, d/dd0 + d/dc, d/dc.
// For |c / g| < 1e-2 everything uses the series in z = c / g built from the moments
// m_n = integral of u^n = (n!)^2 / (2n+1)!, which avoids the cancellation in 1 - G:
//   G = sum_n (-z)^n m_n,  R = S / g with S = sum_{n>=1} (-1)^{n+1} z^{n-1} m_n.
struct Phi {
  double v, dg, dd0, dd1;
};

inline bool use_series(double g, double d0, double d1) {
  return std::abs(d0 + d1 - 2.0 * g) < 1e-2 * g;  // |z| < 1e-2, z = c / g
}

// The transcendental of J0 outside the series range: J0 = log1p(*arg) / den for c > 0,
// J0 = 2 atan(*arg) / -den for c < 0 (den carries the sign).
inline void j0_argument(double g, double d0, double d1, double* arg, double* den) {
  const double c = d0 + d1 - 2.0 * g;
  const double A = g + 0.25 * c;
  if (c > 0) {
    const double s = std::sqrt(c / A);
    *arg = s * A * (2.0 + s) * (0.5 / g);
    *den = A * s;
  } else {
    const double s = std::sqrt(-c / A);
    *arg = 0.5 * s;
    *den = -(A * s);
  }
}

inline double j0_from(double fn_value, double den) {
  return den > 0 ? fn_value / den : 2.0 * fn_value / -den;
}

// Phi from J0 (ignored in the series range).
template <bool kGrad>
inline Phi bin_phi_j0(double g, double d0, double d1, double J0) {
  const double c = d0 + d1 - 2.0 * g;
  const double inv_g = 1.0 / g;
  const double z = c * inv_g;
  Phi r{0.0, 0.0, 0.0, 0.0};
  double dg_c, dd0_c, dc;       // partials at fixed (g, d0, c)
  if (use_series(g, d0, d1)) {  // the same test as the callers', so J0 is set otherwise
    static constexpr double m[] = {1.0,       1.0 / 6,    1.0 / 30,   1.0 / 140,
                                   1.0 / 630, 1.0 / 2772, 1.0 / 12012};
    // Horner in z for G(z), S(z) and (with kGrad) their derivatives G'(z), S'(z).
    double G = m[6], S = m[6], Gp = 0.0, Sp = 0.0;
    for (int n = 5; n >= 0; --n) {
      if constexpr (kGrad) Gp = -G - z * Gp;
      G = m[n] - z * G;
    }
    for (int n = 5; n >= 1; --n) {
      if constexpr (kGrad) Sp = -S - z * Sp;
      S = m[n] - z * S;
    }
    const double e = d0 * inv_g - 1.0;  // (d0 - g) / g
    r.v = 0.5 * G + e * S;
    if constexpr (!kGrad) return r;
    // Phi(g, d0, c) = G(z) / 2 + (d0 / g - 1) S(z), dz/dg = -z / g, dz/dc = 1 / g.
    dg_c = (-0.5 * Gp * z - d0 * inv_g * S - e * Sp * z) * inv_g;
    dd0_c = S * inv_g;
    dc = (0.5 * Gp + e * Sp) * inv_g;
  } else {
    const double A = g + 0.25 * c;
    const double G = g * J0;
    const double inv_c = 1.0 / c;
    const double R = (1.0 - G) * inv_c;
    r.v = 0.5 * G + (d0 - g) * R;
    if constexpr (!kGrad) return r;
    const double P = (1.0 + G) / (2.0 * A) - J0;  // g J2 - J0
    const double Pc = P * inv_c;
    dg_c = -0.5 * P - R + (d0 - g) * Pc;
    dd0_c = R;
    dc = 0.5 * g * Pc - (d0 - g) * (g * Pc + R) * inv_c;
  }
  r.dg = dg_c - 2.0 * dc;
  r.dd0 = dd0_c + dc;
  r.dd1 = dc;
  return r;
}

// Phi for one bin with scalar transcendentals.
template <bool kGrad>
inline Phi bin_phi(double g, double d0, double d1) {
  double J0 = 0.0;
  if (!use_series(g, d0, d1)) {
    double arg, den;
    j0_argument(g, d0, d1, &arg, &den);
    J0 = j0_from(den > 0 ? std::log1p(arg) : std::atan(arg), den);
  }
  return bin_phi_j0<kGrad>(g, d0, d1, J0);
}

// Integral of f over the whole of bin k, W (y_k + H Phi), and its knot gradient (times
// coef) from Phi and its partials.
template <class R>
inline void full_bin_grad(const R& r, const Grad& gr, int64_t k, const Phi& phi, double coef) {
  const double W = r.x[k + 1] - r.x[k], H = r.y[k + 1] - r.y[k], g = H / W;
  // g = H / W: dg/dH = 1 / W, dg/dW = -g / W.
  const double dI_dW = r.y[k] + H * phi.v - H * g * phi.dg;
  const double dI_dH = W * phi.v + H * phi.dg;
  gr.gx[k] -= coef * dI_dW;
  gr.gx[k + 1] += coef * dI_dW;
  gr.gy[k] += coef * (W - dI_dH);
  gr.gy[k + 1] += coef * dI_dH;
  gr.gd[k] += coef * W * H * phi.dd0;
  gr.gd[k + 1] += coef * W * H * phi.dd1;
}

// Integral of f over [0, 1]. With kStore, keeps Phi and its partials per bin in r.phi.
// The bins' transcendentals go through apply_fn together; `work` holds 4K doubles.
template <bool kStore>
inline double integrate_all(const Row& r, int64_t K, double* work) {
  double *g = work, *la = work + K, *ta = work + 2 * K, *den = work + 3 * K;
  for (int64_t k = 0; k < K; ++k) {
    g[k] = (r.y[k + 1] - r.y[k]) / (r.x[k + 1] - r.x[k]);
    la[k] = ta[k] = den[k] = 0.0;  // den = 0: the series range
    if (use_series(g[k], r.d[k], r.d[k + 1])) continue;
    double arg;
    j0_argument(g[k], r.d[k], r.d[k + 1], &arg, &den[k]);
    (den[k] > 0 ? la[k] : ta[k]) = arg;
  }
  apply_fn<Fn::Log1p>(la, K);
  apply_fn<Fn::Atan>(ta, K);
  double total = 0.0;
  for (int64_t k = 0; k < K; ++k) {
    const double J0 = den[k] == 0.0 ? 0.0 : j0_from(den[k] > 0 ? la[k] : ta[k], den[k]);
    const Phi phi = bin_phi_j0<kStore>(g[k], r.d[k], r.d[k + 1], J0);
    if constexpr (kStore) {
      double* o = r.phi + 4 * k;
      o[0] = phi.v;
      o[1] = phi.dg;
      o[2] = phi.dd0;
      o[3] = phi.dd1;
    }
    total += (r.x[k + 1] - r.x[k]) * (r.y[k] + (r.y[k + 1] - r.y[k]) * phi.v);
  }
  return total;
}

// Integral of f over [0, a], a in (0, 1]: whole bins in closed form, the bin cut by a with
// Gauss-Legendre. With `gr`, adds coef * d(integral)/d(knots) to it; the cut bin's exact
// derivative with respect to its lower edge is taken, so the gradient is that of the
// number computed.
template <class R>
inline double integrate_to(const R& r, const Grad* gr, int64_t K, double a, const Quadrature& q,
                           double coef) {
  double total = 0.0;
  const size_t n = q.nodes.size();
  for (int64_t k = 0; k < K; ++k) {
    const double lo = r.x[k];
    if (lo >= a) break;
    if (r.x[k + 1] <= a) {
      const double W = r.x[k + 1] - lo, H = r.y[k + 1] - r.y[k];
      Phi phi;
      if (gr) {
        phi = bin_phi<true>(H / W, r.d[k], r.d[k + 1]);
        full_bin_grad(r, *gr, k, phi, coef);
      } else {
        phi = bin_phi<false>(H / W, r.d[k], r.d[k + 1]);
      }
      total += W * (r.y[k] + H * phi.v);
      continue;
    }
    // The cut bin: I = L sum_g w_g f(lo + L xi_g) with L = a - lo.
    const double L = a - lo;
    double s = 0.0, d_lo = 0.0;
    for (size_t j = 0; j < n; ++j) {
      const double w = q.weights[j] * L;
      const double tau = lo + L * q.nodes[j];
      if (gr) {
        double part[7];
        const double fv = eval_bin_partials(r, k, tau, part);
        const double gt = add_partials(*gr, k, part, coef * w);  // coef * w * df/dtau
        s += w * fv;
        d_lo += -q.weights[j] * fv * coef + gt * (1.0 - q.nodes[j]);
      } else {
        s += w * eval_bin<false>(r, k, tau).f;
      }
    }
    total += s;
    if (gr) gr->gx[k] += d_lo;
    break;
  }
  return total;
}

// Chains knot gradients back to the packed logits `out` [3K+1] (softmax, cumulative sums,
// softplus); alpha's and beta's entries are written by the caller.
template <typename T, class R>
inline void knots_to_logits(const Params& p, const R& r, const Grad& gr, T* out, double* tmp) {
  const int64_t K = p.K;
  auto chain = [&](const double* gknot, const auto& s, double c, T* o) {
    // knot_k = sum_{j<k} w_j for 1 <= k <= K-1 (knot_0 and knot_K are constants)
    double acc = 0.0;
    for (int64_t j = K - 1; j >= 0; --j) {
      tmp[j] = acc * c;  // dL/dsoftmax_j = c * sum_{k>j, k<=K-1} gknot_k
      if (j >= 1) acc += gknot[j];
    }
    double dot = 0.0;
    for (int64_t j = 0; j < K; ++j) dot += s[j] * tmp[j];
    for (int64_t j = 0; j < K; ++j) o[j] = static_cast<T>(s[j] * (tmp[j] - dot));
  };
  chain(gr.gx, r.sw, 1.0 - p.min_w * K, out);
  chain(gr.gy, r.sh, 1.0 - p.min_h * K, out + K);
  // With absolute derivatives the unit square's d_k is (m_d + softplus(v)) / range.
  const double dscale = p.absolute_d ? 1.0 / *r.scale : 1.0;
  for (int64_t k = 1; k < K; ++k) out[2 * K + k - 1] = static_cast<T>(gr.gd[k] * r.sig[k - 1] * dscale);
}

// Rows per task for at::parallel_for: small batches stay on one thread.
int64_t grain(int64_t N, int64_t K, int order) {
  const int64_t work = N + K * (order + 2);
  return std::max<int64_t>(1, 32768 / std::max<int64_t>(1, work));
}

// ---------------------------------------------------------------------------------------
// Kernels over rows of packed parameters
// ---------------------------------------------------------------------------------------

struct Job {
  Params p;
  int64_t M = 0, N = 0;
  bool shared_tau = true;
  bool tau_sorted = false;  // shared tau only: ascending
  bool want_mean = false;
  double cvar_alpha = -1.0;  // <= 0: no CVaR
  int order = 32;
  bool lanes = false;  // the forward kernel ran rows 0 .. M / 4 * 4 - 1 in four-row groups
};

// What the forward pass keeps per row for backward: the knots (Row), then per query
// kQuerySlot doubles: the bin index, the normalized value f and its 7 partial derivatives
// (eval_bin_partials), so that backward neither searches nor divides.
constexpr int64_t kQuerySlot = 9;
int64_t saved_row_size(const Job& j) { return Row::size(j.p.K, j.want_mean) + kQuerySlot * j.N; }

template <typename T>
bool ascending(const T* t, int64_t n) {
  bool ok = true;
  for (int64_t i = 1; i < n; ++i) ok &= t[i - 1] <= t[i];
  return ok;
}

template <typename T>
struct Outputs {
  T *q = nullptr, *slope = nullptr, *mean = nullptr, *cvar = nullptr;
  T *x = nullptr, *y = nullptr, *d = nullptr;
};

// ---------------------------------------------------------------------------------------
// Four rows at once (issue 19)
// ---------------------------------------------------------------------------------------
// The forward kernel's row work (build_row, the queries of eval_bin / eval_bin_partials,
// integrate_all), written over four rows at a time: each double of the scalar code becomes
// a 4-vector (GCC's vector extension: AVX2 where the CPU has it, two SSE2 halves
// otherwise) holding that double of four rows, and each operation is the scalar code's, in
// its order, lane by lane. IEEE arithmetic, sqrt, comparisons and selects are exact per
// lane and no multiply-add is fused (neither target has FMA enabled), so every row gets
// the bits of the scalar kernel; tests/core/test_spline.cpp holds the two together. The
// transcendentals keep their assignment: element i of a length-n array goes through
// libmvec exactly where apply_fn sends it there (i < n rounded down to 4, on AVX2 + FMA),
// which is sound because a libmvec lane depends on its own input alone; the others go
// through scalar libm, lane by lane. Rows are a chunk's four latency-bound chains side by
// side, so the core overlaps them: the scalar kernel runs one row's chain at a time.
//
// Layout: a group's block of 4 S doubles holds its rows interleaved, element e of lane l
// at 4 e + l (RowAt<4> reads one row of it); `in` and the queries are [.][4] the same way.

using v4d = double __attribute__((vector_size(32)));
using v4l = long long __attribute__((vector_size(32)));

[[gnu::always_inline]] inline v4d vld(const double* p) {
  v4d v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
[[gnu::always_inline]] inline void vst(double* p, v4d v) { std::memcpy(p, &v, sizeof v); }
[[gnu::always_inline]] inline v4d vabs(v4d a) {
  const long long m = std::numeric_limits<long long>::max();
  return (v4d)((v4l)a & v4l{m, m, m, m});
}

// A group's knots: Row's arrays, each [.][4] (where RowAt<4> of the group's lane 0 starts them).
struct RowLanes {
  double *sw, *sh, *x, *y, *d, *sig, *scale, *phi;
  explicit RowLanes(const RowAt<4>& r)
      : sw(r.sw.p), sh(r.sh.p), x(r.x.p), y(r.y.p), d(r.d.p), sig(r.sig.p), scale(r.scale.p), phi(r.phi.p) {}
};

// softmax_knots, four rows.
[[gnu::always_inline]] inline v4d softmax_knots_lanes(const double* l, int64_t K, double min_v, double* s,
                                                      double* knot) {
  v4d mx = vld(l), chk = splat<v4d>(0.0);
  for (int64_t i = 0; i < K; ++i) {
    const v4d v = vld(l + 4 * i);
    chk += v - v;
    mx = max_of(mx, v);
  }
  for (int64_t i = 0; i < K; ++i) vst(s + 4 * i, vld(l + 4 * i) - mx);
  apply_fn<Fn::Exp, 4>(s, K);
  v4d sum = splat<v4d>(0.0);
  for (int64_t i = 0; i < K; ++i) sum += vld(s + 4 * i);
  const v4d inv = 1.0 / sum;
  const double c = 1.0 - min_v * K;
  for (int64_t i = 0; i < K; ++i) vst(s + 4 * i, vld(s + 4 * i) * inv);
  v4d acc = splat<v4d>(0.0);
  vst(knot, splat<v4d>(0.0));
  for (int64_t k = 1; k < K; ++k) {
    acc += min_v + c * vld(s + 4 * (k - 1));
    vst(knot + 4 * k, acc);
  }
  vst(knot + 4 * K, splat<v4d>(1.0));
  return chk;
}

// build_row, four rows: in [3K+1][4].
[[gnu::always_inline]] inline v4d build_row_lanes(const Params& p, const double* in, const RowLanes& r) {
  const int64_t K = p.K;
  v4d chk = softmax_knots_lanes(in, K, p.min_w, r.sw, r.x);
  chk += softmax_knots_lanes(in + 4 * K, K, p.min_h, r.sh, r.y);
  vst(r.d, splat<v4d>(p.bound_d));
  vst(r.d + 4 * K, splat<v4d>(p.bound_d));
  const double* dl = in + 4 * (2 * K);
  double* e = r.sig;
  double* lg = r.d + 4;
  for (int64_t k = 0; k + 1 < K; ++k) {
    const v4d v = vld(dl + 4 * k);
    chk += v - v;
    vst(e + 4 * k, -vabs(v));
  }
  apply_fn<Fn::Exp, 4>(e, K - 1);
  std::memcpy(lg, e, sizeof(double) * 4 * (K - 1));
  apply_fn<Fn::Log1p, 4>(lg, K - 1);
  for (int64_t k = 0; k + 1 < K; ++k) {
    const v4d v = vld(dl + 4 * k), ek = vld(e + 4 * k);
    const v4d inv = 1.0 / (1.0 + ek);
    vst(lg + 4 * k, vld(lg + 4 * k) + (p.min_d + max_of(v, splat<v4d>(0.0))));
    vst(e + 4 * k, v >= 0.0 ? inv : ek * inv);
  }
  const v4d alpha = vld(in + 4 * (3 * K - 1)), beta = vld(in + 4 * (3 * K));
  chk += (alpha - alpha) + (beta - beta);
  for (int l = 0; l < 4; ++l) {  // scalar libm, as build_row
    const double a = alpha[l];
    r.scale[l] = scale_of(p, a);
  }
  if (p.absolute_d) {
    const v4d inv = 1.0 / vld(r.scale);
    for (int64_t k = 0; k <= K; ++k) vst(r.d + 4 * k, vld(r.d + 4 * k) * inv);
  }
  return chk;
}

// bin_point and eval_bin_partials, four rows, each lane in its own bin kb[l].
struct BinLanes {
  v4d xk, xk1, yk, yk1, d0, d1;
};
[[gnu::always_inline]] inline BinLanes gather_bin(const RowLanes& r, const v4l& kb) {
  BinLanes b;
  for (int l = 0; l < 4; ++l) {
    const int64_t k = 4 * kb[l] + l;
    b.xk[l] = r.x[k];
    b.xk1[l] = r.x[k + 4];
    b.yk[l] = r.y[k];
    b.yk1[l] = r.y[k + 4];
    b.d0[l] = r.d[k];
    b.d1[l] = r.d[k + 4];
  }
  return b;
}

// f at tau, and with `part` its seven partial derivatives (bin_partials' order).
[[gnu::always_inline]] inline v4d eval_bin_lanes(const BinLanes& b, v4d tau, v4d* part) {
  const BinPointOf<v4d> p = bin_point_of<v4d>(b.xk, b.xk1, b.yk, b.yk1, b.d0, b.d1, tau);
  if (part) bin_partials(p, part);
  return b.yk + p.ratio;
}

// integrate_all, four rows: both of bin_phi_j0's branches on every lane, each lane keeping
// the one the scalar code takes. `work` holds 4 [K][4] arrays.
template <bool kStore>
[[gnu::always_inline]] inline v4d integrate_all_lanes(const RowLanes& r, int64_t K, double* work) {
  double *g = work, *la = work + 4 * K, *ta = work + 8 * K, *den = work + 12 * K;
  for (int64_t k = 0; k < K; ++k) {
    const v4d x0 = vld(r.x + 4 * k), x1 = vld(r.x + 4 * k + 4), y0 = vld(r.y + 4 * k), y1 = vld(r.y + 4 * k + 4);
    const v4d d0 = vld(r.d + 4 * k), d1 = vld(r.d + 4 * k + 4);
    const v4d gk = (y1 - y0) / (x1 - x0);
    vst(g + 4 * k, gk);
    // use_series, then j0_argument on both signs of c.
    const v4l series = vabs(d0 + d1 - 2.0 * gk) < 1e-2 * gk;
    const v4d c = d0 + d1 - 2.0 * gk;
    const v4d A = gk + 0.25 * c;
    const v4l pos = c > 0.0;
    // s = sqrt(c / A) or sqrt(-c / A): one square root per lane, of the side it takes (the
    // other side's would be of a negative number, which costs libm's error path).
    const v4d q = pos ? c / A : -c / A;
    v4d sq;
    for (int l = 0; l < 4; ++l) sq[l] = std::sqrt(q[l]);
    const v4d arg = pos ? sq * A * (2.0 + sq) * (0.5 / gk) : 0.5 * sq;
    const v4d dk = pos ? A * sq : -(A * sq);
    const v4d zero = splat<v4d>(0.0);
    vst(den + 4 * k, series ? zero : dk);
    vst(la + 4 * k, series ? zero : (dk > 0.0 ? arg : zero));
    vst(ta + 4 * k, series ? zero : (dk > 0.0 ? zero : arg));
  }
  apply_fn<Fn::Log1p, 4>(la, K);
  apply_fn<Fn::Atan, 4>(ta, K);
  v4d total = splat<v4d>(0.0);
  for (int64_t k = 0; k < K; ++k) {
    const v4d gk = vld(g + 4 * k), d0 = vld(r.d + 4 * k), d1 = vld(r.d + 4 * k + 4);
    const v4d dk = vld(den + 4 * k);
    // j0_from
    const v4d fv = dk > 0.0 ? vld(la + 4 * k) : vld(ta + 4 * k);
    const v4d J0 = dk == 0.0 ? splat<v4d>(0.0) : (dk > 0.0 ? fv / dk : 2.0 * fv / -dk);
    // bin_phi_j0
    const v4d c = d0 + d1 - 2.0 * gk;
    const v4d inv_g = 1.0 / gk;
    const v4d z = c * inv_g;
    const v4l series = vabs(d0 + d1 - 2.0 * gk) < 1e-2 * gk;
    static constexpr double m[] = {1.0,       1.0 / 6,    1.0 / 30,   1.0 / 140,
                                   1.0 / 630, 1.0 / 2772, 1.0 / 12012};
    v4d Gs = splat<v4d>(m[6]), Ss = splat<v4d>(m[6]), Gp = splat<v4d>(0.0), Sp = splat<v4d>(0.0);
    for (int n = 5; n >= 0; --n) {
      if constexpr (kStore) Gp = -Gs - z * Gp;
      Gs = m[n] - z * Gs;
    }
    for (int n = 5; n >= 1; --n) {
      if constexpr (kStore) Sp = -Ss - z * Sp;
      Ss = m[n] - z * Ss;
    }
    const v4d e = d0 * inv_g - 1.0;
    const v4d v_series = 0.5 * Gs + e * Ss;
    const v4d A = gk + 0.25 * c;
    const v4d G = gk * J0;
    const v4d inv_c = 1.0 / c;
    const v4d Rr = (1.0 - G) * inv_c;
    const v4d v_closed = 0.5 * G + (d0 - gk) * Rr;
    const v4d pv = series ? v_series : v_closed;
    if constexpr (kStore) {
      const v4d dg_s = (-0.5 * Gp * z - d0 * inv_g * Ss - e * Sp * z) * inv_g;
      const v4d dd0_s = Ss * inv_g;
      const v4d dc_s = (0.5 * Gp + e * Sp) * inv_g;
      const v4d P = (1.0 + G) / (2.0 * A) - J0;
      const v4d Pc = P * inv_c;
      const v4d dg_f = -0.5 * P - Rr + (d0 - gk) * Pc;
      const v4d dd0_f = Rr;
      const v4d dc_f = 0.5 * gk * Pc - (d0 - gk) * (gk * Pc + Rr) * inv_c;
      const v4d dg_c = series ? dg_s : dg_f, dd0_c = series ? dd0_s : dd0_f, dc = series ? dc_s : dc_f;
      double* o = r.phi + 4 * (4 * k);
      vst(o, pv);
      vst(o + 4, dg_c - 2.0 * dc);
      vst(o + 8, dd0_c + dc);
      vst(o + 12, dc);
    }
    const v4d x0 = vld(r.x + 4 * k), x1 = vld(r.x + 4 * k + 4), y0 = vld(r.y + 4 * k), y1 = vld(r.y + 4 * k + 4);
    total += (x1 - x0) * (y0 + (y1 - y0) * pv);
  }
  return total;
}

// Rows 4 g .. 4 g + 3 of the forward kernel (no slopes, CVaR or knots; K <= 48). in [3K+1][4]
// and tau [N][4] as doubles; blk the group's block (the saved tensor's when `store`, else
// scratch of Row::size(K, false) per row); work 4 [K][4] arrays. Writes q [N][4] (the
// quantiles sc f + beta, before the cast to T), mean [4] and chk [4] (the rows' checks: 0,
// or NaN for a row with a non-finite input). No vector crosses this function's boundary,
// whose two clones differ in their vector ABI.
SPLINERL_VECTOR_CLONES [[gnu::flatten]]
void forward_lanes(const Job& j, const double* in, const double* tau, double* blk, bool store, double* work,
                   double* q, double* mean, double* chk_out) {
  const int64_t K = j.p.K, N = j.N;
  const RowLanes r(RowAt<4>(blk, K));
  const v4d chk = build_row_lanes(j.p, in, r);
  const v4d sc = vld(r.scale), sh = vld(in + 4 * (3 * K));
  // The slots of query n (kQuerySlot doubles per lane) after the knots (and phi).
  double* slots = blk + 4 * Row::size(K, store && j.want_mean);
  for (int64_t n = 0; n < N; ++n) {
    const v4d t = vld(tau + 4 * n);
    // The bin: the number of inner knots <= tau (find_bin; the merge pass of sorted
    // fractions lands on the same bin, the knots being non-decreasing).
    v4l kb = {0, 0, 0, 0};
    for (int64_t k = 1; k < K; ++k) kb -= (vld(r.x + 4 * k) <= t);
    const BinLanes b = gather_bin(r, kb);
    v4d f;
    if (store) {
      v4d part[7];
      f = eval_bin_lanes(b, t, part);
      double* slot = slots + 4 * (kQuerySlot * n);
      vst(slot, v4d{static_cast<double>(kb[0]), static_cast<double>(kb[1]), static_cast<double>(kb[2]),
                    static_cast<double>(kb[3])});
      vst(slot + 4, f);
      for (int i = 0; i < 7; ++i) vst(slot + 4 * (2 + i), part[i]);
    } else {
      f = eval_bin_lanes(b, t, nullptr);
    }
    vst(q + 4 * n, sc * f + sh);
  }
  if (j.want_mean) {
    const v4d total = store ? integrate_all_lanes<true>(r, K, work) : integrate_all_lanes<false>(r, K, work);
    vst(mean, sc * total + sh);
  }
  vst(chk_out, chk);
}

// The backward kernel's row work (backward_kernel's row_body) for the four rows of a group
// that forward_lanes wrote, given only the quantiles' and the mean's gradients (the only
// outputs forward_lanes gives). `blk` is the group's block of the saved tensor; u [N][4]
// the quantiles' incoming gradients (nullptr: none), um [4] the mean's (nullptr: none), as
// doubles. Writes the rows' logit gradients to o [3K+1][4] and, with gt, the fractions'
// gradients of the queries with u != 0 to gt [N][4]; the caller writes zeros for rows
// without any nonzero incoming gradient, as row_body does. The queries' partials go into
// each lane's knot gradients lane by lane (each lane's bin is its own), in row_body's
// order; the mean's bins and the chains back through the softmaxes (knots_to_logits) run
// on 4-vectors, each lane the scalar code's operations in its order, and where row_body
// skips a row's term (u = 0), a select keeps that lane's sums as they were. work holds
// 3 [K+1][4] + [K][4] doubles.
SPLINERL_VECTOR_CLONES [[gnu::flatten]]
void backward_lanes(const Job& j, const double* blk, const double* u, const double* um, double* o, double* gt,
                    double* work) {
  const int64_t K = j.p.K, N = j.N;
  const RowLanes r(RowAt<4>(const_cast<double*>(blk), K));
  double *gx = work, *gy = gx + 4 * (K + 1), *gd = gy + 4 * (K + 1), *tmp = gd + 4 * (K + 1);
  std::fill(work, work + 12 * (K + 1), 0.0);
  const v4d sc = vld(r.scale);
  alignas(32) double a4[4] = {0.0, 0.0, 0.0, 0.0}, b4[4] = {0.0, 0.0, 0.0, 0.0};  // g_alpha, g_beta
  if (u) {
    const double* slots = blk + 4 * Row::size(K, j.want_mean);
    for (int64_t n = 0; n < N; ++n) {
      const double* slot = slots + 4 * (kQuerySlot * n);
      const v4d un = vld(u + 4 * n);
      const v4d c = un * sc;  // add_partials(gr, k, slot + 2, u * sc)
      v4d cp[7];
      for (int i = 0; i < 7; ++i) cp[i] = c * vld(slot + 4 * (2 + i));
      const v4d ca = c * vld(slot + 4);  // u * sc * slot[1]
      for (int l = 0; l < 4; ++l) {
        if (un[l] == 0.0) continue;
        const int64_t k = static_cast<int64_t>(slot[l]);
        gx[4 * k + l] += cp[0][l];
        gx[4 * k + 4 + l] += cp[1][l];
        gy[4 * k + l] += cp[2][l];
        gy[4 * k + 4 + l] += cp[3][l];
        gd[4 * k + l] += cp[4][l];
        gd[4 * k + 4 + l] += cp[5][l];
        if (gt) gt[4 * n + l] = cp[6][l];
        a4[l] += ca[l];
        b4[l] += un[l];
      }
    }
  }
  v4d ga = vld(a4), gb = vld(b4);
  if (um) {  // full_bin_grad over every bin, where the lane's u != 0
    const v4d uv = vld(um), coef = uv * sc;
    const v4l on = uv != 0.0;
    v4d total = splat<v4d>(0.0);
    for (int64_t k = 0; k < K; ++k) {
      const double* ph = r.phi + 4 * (4 * k);
      const v4d pv = vld(ph), pdg = vld(ph + 4), pd0 = vld(ph + 8), pd1 = vld(ph + 12);
      const v4d x0 = vld(r.x + 4 * k), x1 = vld(r.x + 4 * k + 4), y0 = vld(r.y + 4 * k), y1 = vld(r.y + 4 * k + 4);
      const v4d W = x1 - x0, H = y1 - y0, g = H / W;
      const v4d dI_dW = y0 + H * pv - H * g * pdg;
      const v4d dI_dH = W * pv + H * pdg;
      double *ax = gx + 4 * k, *ay = gy + 4 * k, *ad = gd + 4 * k;
      vst(ax, on ? vld(ax) - coef * dI_dW : vld(ax));
      vst(ax + 4, on ? vld(ax + 4) + coef * dI_dW : vld(ax + 4));
      vst(ay, on ? vld(ay) + coef * (W - dI_dH) : vld(ay));
      vst(ay + 4, on ? vld(ay + 4) + coef * dI_dH : vld(ay + 4));
      vst(ad, on ? vld(ad) + coef * W * H * pd0 : vld(ad));
      vst(ad + 4, on ? vld(ad + 4) + coef * W * H * pd1 : vld(ad + 4));
      total += W * (y0 + H * pv);
    }
    ga = on ? ga + coef * total : ga;
    gb = on ? gb + uv : gb;
  }
  // knots_to_logits, four rows.
  auto chain = [&](const double* gknot, const double* s, double c, double* out) {
    v4d acc = splat<v4d>(0.0);
    for (int64_t i = K - 1; i >= 0; --i) {
      vst(tmp + 4 * i, acc * c);
      if (i >= 1) acc += vld(gknot + 4 * i);
    }
    v4d dot = splat<v4d>(0.0);
    for (int64_t i = 0; i < K; ++i) dot += vld(s + 4 * i) * vld(tmp + 4 * i);
    for (int64_t i = 0; i < K; ++i) vst(out + 4 * i, vld(s + 4 * i) * (vld(tmp + 4 * i) - dot));
  };
  chain(gx, r.sw, 1.0 - j.p.min_w * K, o);
  chain(gy, r.sh, 1.0 - j.p.min_h * K, o + 4 * K);
  const v4d dscale = j.p.absolute_d ? 1.0 / sc : splat<v4d>(1.0);
  for (int64_t k = 1; k < K; ++k) vst(o + 4 * (2 * K + k - 1), vld(gd + 4 * k) * vld(r.sig + 4 * (k - 1)) * dscale);
  if (j.p.absolute_d) {
    for (int64_t k = 0; k <= K; ++k) ga -= vld(gd + 4 * k) * vld(r.d + 4 * k);
  }
  if (j.p.softplus_scale) {
    for (int l = 0; l < 4; ++l) {  // scalar libm, as row_body
      if (sc[l] > 0) ga[l] *= -std::expm1(-sc[l]) / sc[l];
    }
  }
  if (j.p.max_range > 0) {
    for (int l = 0; l < 4; ++l) ga[l] *= 1.0 - sc[l] / j.p.max_range;  // as row_body
  }
  vst(o + 4 * (3 * K - 1), ga);
  vst(o + 4 * (3 * K), gb);
}

// Whether the four-row kernel serves a job (set_spline_lanes switches it off for tests).
std::atomic<bool> g_lanes{true};

template <typename T>
bool lanes_serve(const Job& j, const Outputs<T>& o) {
  return g_lanes.load(std::memory_order_relaxed) && j.M >= 4 && j.p.K <= 48 && !o.cvar && !o.slope && !o.x;
}

// Forward over all rows. `saved` [M, saved_row_size] receives the knots and the per-query
// partials when a gradient will be needed (nullptr otherwise). Returns false when some
// input was not finite.
// Rows in groups of four through forward_lanes where it serves the job (j.lanes), the rest
// one at a time; either way the same bits.
template <typename T>
bool forward_kernel(Job& j, const T* in, const T* tau, const Outputs<T>& o, double* saved) {
  const int64_t K = j.p.K, N = j.N, L = 3 * K + 1;
  const bool store = saved != nullptr;
  const int64_t S = store ? saved_row_size(j) : Row::size(K, false);
  const int64_t R = Row::size(K, store && j.want_mean);  // offset of the query slots
  const Quadrature* quad = j.cvar_alpha > 0 ? &quadrature(j.order) : nullptr;
  std::atomic<bool> finite{true};
  j.lanes = lanes_serve(j, o);
  const int64_t grouped = j.lanes ? j.M / 4 * 4 : 0;
  if (grouped > 0) {
    at::parallel_for(0, grouped / 4, std::max<int64_t>(1, grain(N, K, j.order) / 4), [&](int64_t begin, int64_t end) {
      // in [L][4], tau [N][4], q [N][4], mean [4], chk [4], integrate_all's work 4 [K][4],
      // and without a saved tensor the group's block.
      std::vector<double> buf(4 * L + 8 * N + 8 + 16 * K + (store ? 0 : 4 * S));
      double *in4 = buf.data(), *tau4 = in4 + 4 * L, *q4 = tau4 + 4 * N, *mean4 = q4 + 4 * N;
      double *chk4 = mean4 + 4, *work = chk4 + 4, *scratch = work + 16 * K;
      if (j.shared_tau) {  // the same fractions in every lane, for every group
        for (int64_t n = 0; n < N; ++n) {
          for (int l = 0; l < 4; ++l) tau4[4 * n + l] = static_cast<double>(tau[n]);
        }
      }
      bool ok = true;
      for (int64_t g = begin; g < end; ++g) {
        const int64_t m0 = 4 * g;
        for (int l = 0; l < 4; ++l) {
          const T* pin = in + (m0 + l) * L;
          for (int64_t e = 0; e < L; ++e) in4[4 * e + l] = static_cast<double>(pin[e]);
          if (!j.shared_tau) {
            for (int64_t n = 0; n < N; ++n) tau4[4 * n + l] = static_cast<double>(tau[(m0 + l) * N + n]);
          }
        }
        forward_lanes(j, in4, tau4, store ? saved + m0 * S : scratch, store, work, q4, mean4, chk4);
        for (int l = 0; l < 4; ++l) {
          ok &= chk4[l] == 0.0;  // false for NaN
          T* qr = o.q + (m0 + l) * N;
          for (int64_t n = 0; n < N; ++n) qr[n] = static_cast<T>(q4[4 * n + l]);
          if (o.mean) o.mean[m0 + l] = static_cast<T>(mean4[l]);
        }
      }
      if (!ok) finite.store(false);
    });
  }
  if (grouped == j.M) return finite.load();
  at::parallel_for(grouped, j.M, grain(N, K, j.order), [&](int64_t begin, int64_t end) {
    c10::SmallVector<double, 256> scratch((store ? 0 : S) + 4 * K);
    double* work = scratch.data() + (store ? 0 : S);  // integrate_all's
    bool ok = true;
    for (int64_t m = begin; m < end; ++m) {
      double* base = store ? saved + m * S : scratch.data();
      const Row r(base, K);
      const T* pin = in + m * L;
      ok &= build_row(j.p, pin, r) == 0.0;  // false for NaN
      const double sc = *r.scale, sh = static_cast<double>(pin[3 * K]);
      const T* tr = j.shared_tau ? tau : tau + m * N;
      // Ascending fractions (the usual fixed midpoints) walk the bins in one merge pass.
      const bool sorted = j.shared_tau ? j.tau_sorted : ascending(tr, N);
      T* qr = o.q + m * N;
      T* sr = o.slope ? o.slope + m * N : nullptr;
      double* slots = store ? base + R : nullptr;
      int64_t kb = 0;
      for (int64_t n = 0; n < N; ++n) {
        const double t = static_cast<double>(tr[n]);
        if (sorted) {
          while (kb + 1 < K && r.x[kb + 1] <= t) ++kb;
        } else {
          kb = find_bin(r.x, K, t);
        }
        double f;
        if (slots) {
          double* slot = slots + kQuerySlot * n;
          f = eval_bin_partials(r, kb, t, slot + 2);
          slot[0] = static_cast<double>(kb);
          slot[1] = f;
          if (sr) sr[n] = static_cast<T>(sc * eval_bin<true>(r, kb, t).slope);
        } else if (sr) {
          const BinValue e = eval_bin<true>(r, kb, t);
          f = e.f;
          sr[n] = static_cast<T>(sc * e.slope);
        } else {
          f = eval_bin<false>(r, kb, t).f;
        }
        qr[n] = static_cast<T>(sc * f + sh);
      }
      if (o.mean) {
        const double total =
            store ? integrate_all<true>(r, K, work) : integrate_all<false>(r, K, work);
        o.mean[m] = static_cast<T>(sc * total + sh);
      }
      if (o.cvar) {
        const double a = j.cvar_alpha;
        o.cvar[m] = static_cast<T>(sc * integrate_to(r, nullptr, K, a, *quad, 0.0) / a + sh);
      }
      if (o.x) {
        for (int64_t k = 0; k <= K; ++k) {
          o.x[m * (K + 1) + k] = static_cast<T>(r.x[k]);
          o.y[m * (K + 1) + k] = static_cast<T>(sc * r.y[k] + sh);
          o.d[m * (K + 1) + k] = static_cast<T>(sc * r.d[k]);
        }
      }
    }
    if (!ok) finite.store(false);
  });
  return finite.load();
}

template <typename T>
struct UpGrads {  // incoming gradients, contiguous, nullptr when undefined
  const T *q = nullptr, *mean = nullptr, *cvar = nullptr, *x = nullptr, *y = nullptr, *d = nullptr;
};

// Backward over all rows: gp [M, 3K+1] (every entry written), gtau [M, N] (zero-filled by
// the caller; may be nullptr).
template <typename T>
void backward_kernel(const Job& j, const double* saved, const UpGrads<T>& g, T* gp, T* gtau) {
  const int64_t K = j.p.K, N = j.N, L = 3 * K + 1;
  const int64_t S = saved_row_size(j), R = Row::size(K, j.want_mean);
  const Quadrature* quad = j.cvar_alpha > 0 ? &quadrature(j.order) : nullptr;
  const int64_t grouped = j.lanes ? j.M / 4 * 4 : 0;  // rows the four-row kernel wrote
  // Those rows' backward in groups too, when only the quantiles and the mean have gradients.
  const bool lanes = grouped > 0 && !g.cvar && !g.x && !g.y && !g.d;
  if (lanes) {
    at::parallel_for(0, grouped / 4, std::max<int64_t>(1, grain(N, K, j.order) / 4), [&](int64_t begin, int64_t end) {
      // u [N][4], um [4], o [L][4], gt [N][4], backward_lanes' work 3 [K+1][4] + [K][4].
      std::vector<double> buf(8 * N + 4 + 4 * L + 16 * K + 12);
      double *u = buf.data(), *um = u + 4 * N, *o = um + 4, *gt = o + 4 * L, *work = gt + 4 * N;
      for (int64_t grp = begin; grp < end; ++grp) {
        const int64_t m0 = 4 * grp;
        bool any[4] = {false, false, false, false};
        for (int l = 0; l < 4; ++l) {
          const int64_t m = m0 + l;
          if (g.q) {
            for (int64_t n = 0; n < N; ++n) {
              u[4 * n + l] = static_cast<double>(g.q[m * N + n]);
              any[l] |= u[4 * n + l] != 0.0;
            }
          }
          if (g.mean) {
            um[l] = static_cast<double>(g.mean[m]);
            any[l] |= um[l] != 0.0;
          }
        }
        backward_lanes(j, saved + m0 * S, g.q ? u : nullptr, g.mean ? um : nullptr, o, gtau ? gt : nullptr, work);
        for (int l = 0; l < 4; ++l) {
          const int64_t m = m0 + l;
          T* out = gp + m * L;
          if (!any[l]) {
            std::fill(out, out + L, T(0));
            continue;
          }
          for (int64_t e = 0; e < L; ++e) out[e] = static_cast<T>(o[4 * e + l]);
          if (gtau && g.q) {
            for (int64_t n = 0; n < N; ++n) {
              if (u[4 * n + l] != 0.0) gtau[m * N + n] = static_cast<T>(gt[4 * n + l]);
            }
          }
        }
      }
    });
  }
  at::parallel_for(lanes ? grouped : 0, j.M, grain(N, K, j.order), [&](int64_t begin, int64_t end) {
    c10::SmallVector<double, 128> scratch(Grad::size(K) + K);
    const Grad gr(scratch.data(), K);
    double* tmp = scratch.data() + Grad::size(K);
    // Row m of the saved tensor, contiguous or in a four-row group (see RowAt), and its
    // query slots. The saved tensor is only read; rows hold mutable pointers for the forward.
    auto row_body = [&](int64_t m, const auto& r, const auto& slots) {
      std::fill(scratch.begin(), scratch.begin() + Grad::size(K), 0.0);
      const double sc = *r.scale;
      double g_alpha = 0.0, g_beta = 0.0;
      bool any = false;
      if (g.q) {
        const T* up = g.q + m * N;
        for (int64_t n = 0; n < N; ++n) {
          const double u = static_cast<double>(up[n]);
          if (u == 0.0) continue;  // e.g. the actions not taken, after a gather
          any = true;
          const auto slot = slots + kQuerySlot * n;
          // q = sc * f + beta
          const double gt = add_partials(gr, static_cast<int64_t>(slot[0]), slot + 2, u * sc);
          g_alpha += u * sc * slot[1];
          g_beta += u;
          if (gtau) gtau[m * N + n] = static_cast<T>(gt);
        }
      }
      if (g.mean && g.mean[m] != 0) {
        any = true;
        const double u = static_cast<double>(g.mean[m]), coef = u * sc;
        double total = 0.0;
        for (int64_t k = 0; k < K; ++k) {
          const auto ph = r.phi + 4 * k;
          full_bin_grad(r, gr, k, Phi{ph[0], ph[1], ph[2], ph[3]}, coef);
          total += (r.x[k + 1] - r.x[k]) * (r.y[k] + (r.y[k + 1] - r.y[k]) * ph[0]);
        }
        g_alpha += coef * total;
        g_beta += u;
      }
      if (g.cvar && g.cvar[m] != 0) {
        any = true;
        const double u = static_cast<double>(g.cvar[m]), a = j.cvar_alpha;
        g_alpha += u * sc * integrate_to(r, &gr, K, a, *quad, u * sc / a) / a;
        g_beta += u;
      }
      if (g.x || g.y || g.d) {
        any = true;
        for (int64_t k = 0; k <= K; ++k) {
          const int64_t i = m * (K + 1) + k;
          if (g.x) gr.gx[k] += static_cast<double>(g.x[i]);
          if (g.y) {
            const double u = static_cast<double>(g.y[i]);
            gr.gy[k] += u * sc;
            g_alpha += u * sc * r.y[k];
            g_beta += u;
          }
          if (g.d) {
            const double u = static_cast<double>(g.d[i]);
            gr.gd[k] += u * sc;
            g_alpha += u * sc * r.d[k];
          }
        }
      }
      T* o = gp + m * L;
      if (!any) {
        std::fill(o, o + L, T(0));
        return;
      }
      knots_to_logits(j.p, r, gr, o, tmp);
      // Absolute derivatives: the unit square's d_k = a_k / scale also moves with the
      // scale, d(d_k)/d(scale) * scale = -d_k.
      if (j.p.absolute_d) {
        for (int64_t k = 0; k <= K; ++k) g_alpha -= gr.gd[k] * r.d[k];
      }
      // g_alpha holds dL/d(scale) * scale, the exact gradient for scale = exp(alpha). For
      // scale = softplus(alpha), d(scale)/d(alpha) = sigmoid(alpha) = 1 - exp(-scale), so
      // the factor is (1 - exp(-scale)) / scale (-> 1 as scale -> 0, where softplus ~ exp).
      if (j.p.softplus_scale && sc > 0) g_alpha *= -std::expm1(-sc) / sc;
      // For scale = R / (1 + (R - 1) exp(-alpha)), d(scale)/d(alpha) = scale (1 - scale / R).
      if (j.p.max_range > 0) g_alpha *= 1.0 - sc / j.p.max_range;
      o[3 * K - 1] = static_cast<T>(g_alpha);
      o[3 * K] = static_cast<T>(g_beta);
    };
    for (int64_t m = begin; m < end; ++m) {
      double* b = const_cast<double*>(saved);
      if (m < grouped) {
        double* lane = b + m / 4 * 4 * S + m % 4;
        row_body(m, RowAt<4>(lane, K), Span<4>{lane} + R);
      } else {
        row_body(m, Row(b + m * S, K), b + m * S + R);
      }
    }
  });
}

// ---------------------------------------------------------------------------------------
// The autograd node: inputs (params [..., 3K+1], tau [N] or [M, N]); outputs in the order
// they were attached (quantiles, then mean, cvar, x, y, d when computed).
// ---------------------------------------------------------------------------------------

class SplineBackward : public torch::autograd::Node {
 public:
  Job job;
  Tensor saved;  // [M, saved_row_size] float64: knots and per-query partials (forward)
  c10::ScalarType dtype = torch::kFloat32;
  std::vector<int64_t> param_sizes;
  int idx_q = -1, idx_mean = -1, idx_cvar = -1, idx_x = -1, idx_y = -1, idx_d = -1;

  std::string name() const override { return "SplineFunctionBackward"; }
  void release_variables() override { saved.reset(); }

  variable_list apply(variable_list&& grads) override {
    TORCH_CHECK(saved.defined(),
                "spline: backward through the graph a second time; use retain_graph=true");
    const bool want_params = task_should_compute_output(0);
    const bool want_tau = task_should_compute_output(1);
    auto get = [&](int idx) {
      return idx >= 0 && grads[idx].defined() ? grads[idx].contiguous() : Tensor();
    };
    const Tensor gq = get(idx_q), gm = get(idx_mean), gc = get(idx_cvar), gx = get(idx_x),
                 gy = get(idx_y), gd = get(idx_d);
    const auto opts = torch::TensorOptions().dtype(dtype);
    Tensor gp = torch::empty(param_sizes, opts);
    Tensor gt = want_tau ? torch::zeros({job.M, job.N}, opts) : Tensor();
    AT_DISPATCH_FLOATING_TYPES(dtype, "spline_backward", [&] {
      using T = scalar_t;
      auto ptr = [](const Tensor& x) { return x.defined() ? x.data_ptr<T>() : nullptr; };
      UpGrads<T> g;
      g.q = ptr(gq);
      g.mean = ptr(gm);
      g.cvar = ptr(gc);
      g.x = ptr(gx);
      g.y = ptr(gy);
      g.d = ptr(gd);
      backward_kernel<T>(job, saved.data_ptr<double>(), g, gp.data_ptr<T>(),
                         want_tau ? gt.data_ptr<T>() : nullptr);
    });
    if (want_tau && job.shared_tau) gt = gt.sum(0);
    return {want_params ? gp : Tensor(), gt};
  }
};

// ---------------------------------------------------------------------------------------
// Input checking
// ---------------------------------------------------------------------------------------

template <typename T>
void check_finite(const Tensor& t, const char* name) {
  const T* p = t.data_ptr<T>();
  const int64_t n = t.numel();
  for (int64_t i = 0; i < n; ++i) {
    TORCH_CHECK(std::isfinite(static_cast<double>(p[i])), "spline: ", name,
                " must be finite, found ", static_cast<double>(p[i]), " at flat index ", i);
  }
}

template <typename T>
void check_tau(const Tensor& t) {
  const T* p = t.data_ptr<T>();
  const int64_t n = t.numel();
  int64_t bad = 0;  // branch-free first pass; the message comes from the second
  for (int64_t i = 0; i < n; ++i) bad += (p[i] >= T(0) && p[i] <= T(1)) ? 0 : 1;
  if (bad == 0) return;
  for (int64_t i = 0; i < n; ++i) {
    const double v = static_cast<double>(p[i]);
    TORCH_CHECK(v >= 0.0 && v <= 1.0, "spline: tau must lie in [0, 1], found ", v,
                " at flat index ", i);
  }
}

// Checks tau against the batch shape and returns it as [N] (shared by every row) or
// [M, N], contiguous, with its values in [0, 1].
Tensor prepare_tau(const Tensor& tau, c10::ScalarType dtype, c10::IntArrayRef batch, bool& shared) {
  TORCH_CHECK(tau.defined(), "spline: tau is undefined");
  TORCH_CHECK(tau.device().is_cpu(), "spline: tau must be a CPU tensor");
  TORCH_CHECK(tau.scalar_type() == dtype, "spline: tau has dtype ", tau.scalar_type(),
              " but the spline parameters have ", dtype, "; all inputs must share one dtype");
  TORCH_CHECK(tau.dim() >= 1,
              "spline: tau must have shape broadcastable to [..., N], got a scalar");
  TORCH_CHECK(tau.dim() <= static_cast<int64_t>(batch.size()) + 1, "spline: tau has rank ",
              tau.dim(), " but the batch has rank ", batch.size(),
              "; tau must be broadcastable to [..., N]");
  const int64_t N = tau.size(-1);
  shared = true;
  for (int64_t i = 0; i + 1 < tau.dim(); ++i) {
    const int64_t bi = static_cast<int64_t>(batch.size()) - (tau.dim() - 1) + i;
    const int64_t ts = tau.size(i), bs = batch[bi];
    TORCH_CHECK(ts == bs || ts == 1, "spline: tau of shape ", tau.sizes(),
                " is not broadcastable to the batch shape ", batch, " plus [N]");
    if (ts != 1) shared = false;
  }
  Tensor t;
  if (shared) {
    t = tau.dim() == 1 ? tau.contiguous() : tau.reshape({N}).contiguous();
  } else {
    std::vector<int64_t> full(batch.begin(), batch.end());
    full.push_back(N);
    t = tau.expand(full).reshape({c10::multiply_integers(batch), N}).contiguous();
  }
  AT_DISPATCH_FLOATING_TYPES(dtype, "spline_check_tau", [&] { check_tau<scalar_t>(t); });
  return t;
}

std::vector<int64_t> with_last(c10::IntArrayRef batch, int64_t last) {
  std::vector<int64_t> s(batch.begin(), batch.end());
  s.push_back(last);
  return s;
}

// The shared core. params: contiguous [M, 3K+1] in memory with batch shape `batch`; tau as
// prepare_tau returns it. `report_nonfinite` raises the error naming the bad argument.
SplineQuantiles run(const Tensor& params, c10::IntArrayRef batch, int64_t K, const Tensor& tau,
                    bool shared, const SplineOptions& options, const SplineQuery& query,
                    const std::function<void()>& report_nonfinite) {
  Job j;
  j.p = Params{K, options.min_bin_width, options.min_bin_height, options.min_derivative,
               options.boundary_derivative, options.scale_map == ScaleMap::Softplus,
               options.scale_map == ScaleMap::Bounded ? options.max_range : 0.0,
               options.derivative_scale == DerivativeScale::Absolute};
  j.M = c10::multiply_integers(batch);
  j.N = tau.size(-1);
  j.shared_tau = shared;
  j.want_mean = query.mean;
  j.cvar_alpha = query.cvar_alpha ? *query.cvar_alpha : -1.0;
  j.order = options.quadrature_order;
  const bool need_grad = torch::autograd::compute_requires_grad(params, tau);
  const auto dtype = params.scalar_type();
  const auto opts = torch::TensorOptions().dtype(dtype);

  SplineQuantiles r;
  r.quantiles = torch::empty(with_last(batch, j.N), opts);
  if (query.slopes) r.slopes = torch::empty(with_last(batch, j.N), opts);
  if (query.mean) r.mean = torch::empty(batch, opts);
  if (query.cvar_alpha) r.cvar = torch::empty(batch, opts);
  if (query.knots) {
    r.x = torch::empty(with_last(batch, K + 1), opts);
    r.y = torch::empty(with_last(batch, K + 1), opts);
    r.d = torch::empty(with_last(batch, K + 1), opts);
  }
  Tensor saved;
  if (need_grad) saved = torch::empty({j.M, saved_row_size(j)}, torch::kFloat64);
  if (shared) {
    AT_DISPATCH_FLOATING_TYPES(dtype, "spline_sorted",
                               [&] { j.tau_sorted = ascending(tau.data_ptr<scalar_t>(), j.N); });
  }
  bool finite = true;
  AT_DISPATCH_FLOATING_TYPES(dtype, "spline_forward", [&] {
    using T = scalar_t;
    auto ptr = [](const Tensor& x) { return x.defined() ? x.data_ptr<T>() : nullptr; };
    Outputs<T> o;
    o.q = ptr(r.quantiles);
    o.slope = ptr(r.slopes);
    o.mean = ptr(r.mean);
    o.cvar = ptr(r.cvar);
    o.x = ptr(r.x);
    o.y = ptr(r.y);
    o.d = ptr(r.d);
    finite = forward_kernel<T>(j, params.data_ptr<T>(), tau.data_ptr<T>(), o,
                               need_grad ? saved.data_ptr<double>() : nullptr);
  });
  if (!finite) {
    report_nonfinite();
    TORCH_CHECK(false, "spline: an input is not finite");  // report_nonfinite always raises
  }
  if (need_grad) {
    std::shared_ptr<SplineBackward> node(new SplineBackward(), torch::autograd::deleteNode);
    node->set_next_edges(torch::autograd::collect_next_edges(params, tau));
    node->job = j;
    node->saved = std::move(saved);
    node->dtype = dtype;
    node->param_sizes = params.sizes().vec();
    int next = 0;
    auto attach = [&](Tensor& t, int& idx) {
      if (!t.defined()) return;
      torch::autograd::set_history(t, node);
      idx = next++;
    };
    attach(r.quantiles, node->idx_q);
    attach(r.mean, node->idx_mean);
    attach(r.cvar, node->idx_cvar);
    attach(r.x, node->idx_x);
    attach(r.y, node->idx_y);
    attach(r.d, node->idx_d);
  }
  return r;
}

void check_common(const Tensor& t, const char* name) {
  TORCH_CHECK(t.defined(), "spline: ", name, " is undefined");
}

}  // namespace

// ---------------------------------------------------------------------------------------
// Public entry points: validation, broadcasting, packing
// ---------------------------------------------------------------------------------------

SplineQuantiles spline_quantiles_packed(const Tensor& params, const Tensor& tau,
                                        const SplineOptions& options, const SplineQuery& query) {
  check_common(params, "params");
  TORCH_CHECK(params.device().is_cpu(), "spline: params must be a CPU tensor");
  const auto dtype = params.scalar_type();
  TORCH_CHECK(dtype == torch::kFloat32 || dtype == torch::kFloat64,
              "spline: params must be float32 or float64, got ", dtype);
  TORCH_CHECK(params.dim() >= 1, "spline: params must have shape [..., 3K+1], got a scalar");
  const int64_t L = params.size(-1);
  TORCH_CHECK(L >= 4 && (L - 1) % 3 == 0,
              "spline: params must have shape [..., 3K+1] with K >= 1 bins, got last dimension ",
              L);
  const int64_t K = (L - 1) / 3;
  options.validate(K);
  if (query.cvar_alpha) {
    TORCH_CHECK(std::isfinite(*query.cvar_alpha) && *query.cvar_alpha > 0 && *query.cvar_alpha <= 1,
                "spline: cvar_alpha must be in (0, 1], got ", *query.cvar_alpha);
  }
  const auto batch = params.sizes().slice(0, params.dim() - 1);
  bool shared = true;
  const Tensor t = prepare_tau(tau, dtype, batch, shared);
  const Tensor p = params.contiguous();
  auto report = [&] {
    AT_DISPATCH_FLOATING_TYPES(dtype, "spline_report", [&] {
      const scalar_t* v = p.data_ptr<scalar_t>();
      for (int64_t i = 0; i < p.numel(); ++i) {
        const double x = static_cast<double>(v[i]);
        if (std::isfinite(x)) continue;
        const int64_t row = i / L, col = i % L;
        std::string what;
        if (col < K) {
          what = "width logit " + std::to_string(col);
        } else if (col < 2 * K) {
          what = "height logit " + std::to_string(col - K);
        } else if (col < 3 * K - 1) {
          what = "derivative logit " + std::to_string(col - 2 * K);
        } else {
          what = col == 3 * K - 1 ? "log_scale" : "shift";
        }
        TORCH_CHECK(false, "spline: params must be finite, found ", x, " at flat index ", i, " (",
                    what, " of row ", row, ")");
      }
    });
  };
  if (!fast_kernels()) return detail::spline_reference(p, batch, K, t, shared, options, query, report);
  return run(p, batch, K, t, shared, options, query, report);
}

SplineQuantiles spline_quantiles(const Tensor& width_logits, const Tensor& height_logits,
                                 const Tensor& derivative_logits, const Tensor& log_scale,
                                 const Tensor& shift, const Tensor& tau,
                                 const SplineOptions& options, const SplineQuery& query) {
  const std::optional<double>& cvar_alpha = query.cvar_alpha;
  check_common(width_logits, "width_logits");
  check_common(height_logits, "height_logits");
  check_common(derivative_logits, "derivative_logits");
  check_common(log_scale, "log_scale");
  check_common(shift, "shift");
  check_common(tau, "tau");
  TORCH_CHECK(width_logits.dim() >= 1, "spline: width_logits must have shape [..., K], got a scalar");
  const int64_t K = width_logits.size(-1);
  TORCH_CHECK(K >= 1, "spline: width_logits must have K >= 1 bins in its last dimension, got ", K);
  options.validate(K);

  const auto dtype = width_logits.scalar_type();
  TORCH_CHECK(dtype == torch::kFloat32 || dtype == torch::kFloat64,
              "spline: width_logits must be float32 or float64, got ", dtype);
  const std::pair<const Tensor*, const char*> all[] = {
      {&width_logits, "width_logits"}, {&height_logits, "height_logits"},
      {&derivative_logits, "derivative_logits"}, {&log_scale, "log_scale"},
      {&shift, "shift"}, {&tau, "tau"}};
  for (const auto& [t, name] : all) {
    TORCH_CHECK(t->device().is_cpu(), "spline: ", name, " must be a CPU tensor");
    TORCH_CHECK(t->scalar_type() == dtype, "spline: ", name, " has dtype ", t->scalar_type(),
                " but width_logits has ", dtype, "; all inputs must share one dtype");
  }

  const auto batch = width_logits.sizes().slice(0, width_logits.dim() - 1);
  TORCH_CHECK(height_logits.sizes() == width_logits.sizes(), "spline: height_logits must have shape ",
              width_logits.sizes(), " (same as width_logits), got ", height_logits.sizes());
  const std::vector<int64_t> dshape = with_last(batch, K - 1);
  TORCH_CHECK(derivative_logits.sizes() == c10::IntArrayRef(dshape),
              "spline: derivative_logits must have shape ", c10::IntArrayRef(dshape),
              " ([..., K-1]), got ", derivative_logits.sizes());
  TORCH_CHECK(log_scale.sizes() == batch, "spline: log_scale must have the batch shape ", batch,
              ", got ", log_scale.sizes());
  TORCH_CHECK(shift.sizes() == batch, "spline: shift must have the batch shape ", batch, ", got ",
              shift.sizes());
  bool shared = true;
  const Tensor t = prepare_tau(tau, dtype, batch, shared);
  if (cvar_alpha) {
    TORCH_CHECK(std::isfinite(*cvar_alpha) && *cvar_alpha > 0 && *cvar_alpha <= 1,
                "spline: cvar_alpha must be in (0, 1], got ", *cvar_alpha);
  }

  // One packed [..., 3K+1] tensor; cat's backward hands each argument its gradient.
  const Tensor packed = torch::cat({width_logits, height_logits, derivative_logits,
                                    log_scale.unsqueeze(-1), shift.unsqueeze(-1)},
                                   -1);
  auto report = [&] {
    AT_DISPATCH_FLOATING_TYPES(dtype, "spline_check", [&] {
      for (const auto& [x, name] : all) {
        if (x != &tau) check_finite<scalar_t>(x->contiguous(), name);
      }
    });
  };
  if (!fast_kernels()) return detail::spline_reference(packed, batch, K, t, shared, options, query, report);
  return run(packed, batch, K, t, shared, options, query, report);
}

namespace detail {
void set_spline_lanes(bool on) { g_lanes.store(on, std::memory_order_relaxed); }
}  // namespace detail

}  // namespace splinerl::distributions
