// Fused forward and analytic backward of the rational-quadratic spline quantile function.
// Notation follows the paper: bin k spans [x_k, x_{k+1}] in tau and [y_k, y_{k+1}] in the
// normalized value; W = x_{k+1} - x_k, H = y_{k+1} - y_k, g = H / W (the bin's secant
// slope g_k), theta = h_k(tau) = (tau - x_k) / W, t = theta (1 - theta).
//   f(tau) = y_k + H (g theta^2 + d_k t) / (g + (d_k + d_{k+1} - 2 g) t)        (Eq. 11)
#include "splinerl/distributions/spline.h"

#include <ATen/Parallel.h>
#include <c10/util/accumulate.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <mutex>
#include <string>
#include <vector>

namespace splinerl::distributions {

using torch::Tensor;
using torch::autograd::AutogradContext;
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
// One row: knots from logits (Eq. 12-13) and Eq. 11 with its partial derivatives
// ---------------------------------------------------------------------------------------

struct Params {
  int64_t K;
  double min_w, min_h, min_d, bound_d;
};

// Per-row working storage, reused across the rows of one parallel chunk.
struct Row {
  std::vector<double> sw, sh;      // softmax of width / height logits [K]
  std::vector<double> x, y, d;     // normalized knots [K+1]
  std::vector<double> sig;         // sigmoid of derivative logits [K-1] (softplus')
  double scale = 1.0;              // exp(alpha)
  // Gradient accumulators w.r.t. the normalized knots.
  std::vector<double> gx, gy, gd;
  explicit Row(int64_t K)
      : sw(K), sh(K), x(K + 1), y(K + 1), d(K + 1), sig(K > 1 ? K - 1 : 0), gx(K + 1),
        gy(K + 1), gd(K + 1) {}
  void zero_grads() {
    std::fill(gx.begin(), gx.end(), 0.0);
    std::fill(gy.begin(), gy.end(), 0.0);
    std::fill(gd.begin(), gd.end(), 0.0);
  }
  // The forward pass keeps each row's knots (everything build_row computes) so that the
  // backward pass reloads them instead of recomputing softmax, softplus and exp.
  static int64_t packed_size(int64_t K) { return 2 * K + 3 * (K + 1) + (K - 1) + 1; }
  void store(double* out) const {
    out = std::copy(sw.begin(), sw.end(), out);
    out = std::copy(sh.begin(), sh.end(), out);
    out = std::copy(x.begin(), x.end(), out);
    out = std::copy(y.begin(), y.end(), out);
    out = std::copy(d.begin(), d.end(), out);
    out = std::copy(sig.begin(), sig.end(), out);
    *out = scale;
  }
  void load(const double* in) {
    for (auto* v : {&sw, &sh, &x, &y, &d, &sig}) {
      std::copy(in, in + v->size(), v->begin());
      in += v->size();
    }
    scale = *in;
  }
};

inline void softmax(const double* logits, int64_t K, double* out) {
  double m = logits[0];
  for (int64_t i = 1; i < K; ++i) m = std::max(m, logits[i]);
  double s = 0.0;
  for (int64_t i = 0; i < K; ++i) {
    out[i] = std::exp(logits[i] - m);
    s += out[i];
  }
  for (int64_t i = 0; i < K; ++i) out[i] /= s;
}


template <typename T>
void build_row(const Params& p, const T* wl, const T* hl, const T* dl, T alpha, Row& r,
               std::vector<double>& tmp) {
  const int64_t K = p.K;
  tmp.resize(K);
  for (int64_t i = 0; i < K; ++i) tmp[i] = static_cast<double>(wl[i]);
  softmax(tmp.data(), K, r.sw.data());
  for (int64_t i = 0; i < K; ++i) tmp[i] = static_cast<double>(hl[i]);
  softmax(tmp.data(), K, r.sh.data());
  const double cw = 1.0 - p.min_w * K, ch = 1.0 - p.min_h * K;
  // Eq. 12: tau_0 = 0, cumulative widths, tau_K = 1 exactly.
  r.x[0] = 0.0;
  r.y[0] = 0.0;
  for (int64_t k = 1; k < K; ++k) {
    r.x[k] = r.x[k - 1] + (p.min_w + cw * r.sw[k - 1]);
    r.y[k] = r.y[k - 1] + (p.min_h + ch * r.sh[k - 1]);
  }
  r.x[K] = 1.0;
  r.y[K] = 1.0;
  // Section 3.1: fixed endpoint derivatives; softplus for the inner knots.
  r.d[0] = p.bound_d;
  r.d[K] = p.bound_d;
  for (int64_t k = 1; k < K; ++k) {
    // softplus(v) = max(v, 0) + log1p(e) and sigmoid(v) from the same e = exp(-|v|).
    const double v = static_cast<double>(dl[k - 1]);
    const double e = std::exp(-std::abs(v));
    r.d[k] = p.min_d + std::max(v, 0.0) + std::log1p(e);
    r.sig[k - 1] = v >= 0 ? 1.0 / (1.0 + e) : e / (1.0 + e);
  }
  r.scale = std::exp(static_cast<double>(alpha));  // Eq. 13
}

// Index of the bin holding tau: the number of inner knots x_1..x_{K-1} that are <= tau.
// tau = x_k exactly lands at the left edge of bin k; tau = 1 in the last bin.
inline int64_t find_bin(const Row& r, int64_t K, double tau) {
  const double* first = r.x.data() + 1;
  return std::upper_bound(first, first + (K - 1), tau) - first;
}

struct Eval {
  double f;      // normalized value
  double slope;  // normalized df/dtau
};

// Eq. 11 inside bin k. When `coef` is non-zero, adds coef * (partial derivatives of f) to
// the row's knot gradients and returns coef * df/dtau in *gtau (tau held as an input).
inline Eval eval_bin(Row& r, int64_t k, double tau, double coef, double* gtau) {
  // Two divisions per call (1 / W and 1 / den); everything else multiplies.
  const double xk = r.x[k], W = r.x[k + 1] - xk, inv_W = 1.0 / W;
  const double H = r.y[k + 1] - r.y[k];
  const double g = H * inv_W;
  // tau at the right edge (tau = 1 in the last bin) gives theta = 1 exactly.
  double th = tau >= r.x[k + 1] ? 1.0 : (tau - xk) * inv_W;
  th = std::min(1.0, std::max(0.0, th));
  const double t = th * (1.0 - th);
  const double d0 = r.d[k], d1 = r.d[k + 1];
  const double A = g * th * th + d0 * t;
  const double num = H * A;
  const double c = d0 + d1 - 2.0 * g;
  const double den = g + c * t;
  const double inv_den = 1.0 / den;
  const double ratio = num * inv_den;
  Eval e;
  e.f = r.y[k] + ratio;
  const double om = 1.0 - th;
  e.slope = g * g * (d1 * th * th + 2.0 * g * t + d0 * om * om) * (inv_den * inv_den);
  if (coef != 0.0) {
    const double omt = 1.0 - 2.0 * t;
    const double one_m_2th = 1.0 - 2.0 * th;
    const double dr_dH = ((2.0 * g * th * th + d0 * t) - ratio * omt * inv_W) * inv_den;
    const double dr_dW = ((-g * g * th * th) + ratio * g * omt * inv_W) * inv_den;
    const double dr_dth = (H * (2.0 * g * th + d0 * one_m_2th) - ratio * c * one_m_2th) * inv_den;
    const double dr_dd0 = (H - ratio) * t * inv_den;
    const double dr_dd1 = -ratio * t * inv_den;
    // theta = (tau - x_k) / W: d/dtau = 1/W, d/dx_k = -1/W, d/dW = -theta/W.
    const double dth = dr_dth * inv_W;
    const double df_dW = dr_dW - dth * th;
    r.gx[k] += coef * (-dth - df_dW);  // W = x_{k+1} - x_k
    r.gx[k + 1] += coef * df_dW;
    r.gy[k] += coef * (1.0 - dr_dH);  // H = y_{k+1} - y_k, plus the y_k term
    r.gy[k + 1] += coef * dr_dH;
    r.gd[k] += coef * dr_dd0;
    r.gd[k + 1] += coef * dr_dd1;
    if (gtau) *gtau = coef * dth;
  }
  return e;
}

// A value with its partial derivatives with respect to (g, d_k, d_{k+1}): forward-mode
// differentiation of the closed-form bin integral below.
struct Dual {
  double v;
  std::array<double, 3> p;
};
inline Dual operator+(Dual a, Dual b) { return {a.v + b.v, {a.p[0] + b.p[0], a.p[1] + b.p[1], a.p[2] + b.p[2]}}; }
inline Dual operator-(Dual a, Dual b) { return {a.v - b.v, {a.p[0] - b.p[0], a.p[1] - b.p[1], a.p[2] - b.p[2]}}; }
inline Dual operator*(Dual a, Dual b) {
  return {a.v * b.v, {a.p[0] * b.v + a.v * b.p[0], a.p[1] * b.v + a.v * b.p[1], a.p[2] * b.v + a.v * b.p[2]}};
}
inline Dual operator/(Dual a, Dual b) {
  const double q = a.v / b.v;
  return {q, {(a.p[0] - q * b.p[0]) / b.v, (a.p[1] - q * b.p[1]) / b.v, (a.p[2] - q * b.p[2]) / b.v}};
}
inline Dual scale(Dual a, double s) { return {a.v * s, {a.p[0] * s, a.p[1] * s, a.p[2] * s}}; }
inline double scale(double a, double s) { return a * s; }
template <typename V> V constant(double c);
template <> inline Dual constant<Dual>(double c) { return {c, {0.0, 0.0, 0.0}}; }
template <> inline double constant<double>(double c) { return c; }
inline double value(const Dual& a) { return a.v; }
inline double value(double a) { return a; }
using std::atan;
using std::atanh;
using std::sqrt;
inline Dual chain(Dual a, double fv, double dfv) {
  return {fv, {a.p[0] * dfv, a.p[1] * dfv, a.p[2] * dfv}};
}
inline Dual sqrt(Dual a) { const double s = std::sqrt(a.v); return chain(a, s, 0.5 / s); }
inline Dual atanh(Dual a) { return chain(a, std::atanh(a.v), 1.0 / (1.0 - a.v * a.v)); }
inline Dual atan(Dual a) { return chain(a, std::atan(a.v), 1.0 / (1.0 + a.v * a.v)); }

// Phi(g, d0, d1) = integral over theta in [0, 1] of r(theta) / H, where r is the rational
// part of Eq. 11, in closed form. With u = theta (1 - theta) and c = d0 + d1 - 2 g,
//   r / H = (g theta + (d0 - g) u) / (g + c u),
// and since g + c u is symmetric about theta = 1/2, the integral of theta / (g + c u) is
// half of J0 = integral of 1 / (g + c u), so
//   Phi = g J0 / 2 + (d0 - g) (1 - g J0) / c,
//   J0 = 2 / sqrt(A c) atanh(sqrt(c / A) / 2)      (c > 0),  A = g + c / 4 > 0
//   J0 = 2 / sqrt(-A c) atan(sqrt(-c / A) / 2)     (c < 0).
// For |c / g| < 1e-2 both terms use the series in z = c / g built from the moments
// m_n = integral of u^n = (n!)^2 / (2n+1)!, which avoids the cancellation in 1 - g J0.
template <typename V>
inline V bin_integral(V g, V d0, V d1) {
  const V c = d0 + d1 - scale(g, 2.0);
  const V z = c / g;
  if (std::abs(value(z)) < 1e-2) {
    static constexpr double m[] = {1.0, 1.0 / 6, 1.0 / 30, 1.0 / 140, 1.0 / 630, 1.0 / 2772, 1.0 / 12012};
    // gJ0 = sum_n (-z)^n m_n;  (1 - g J0) / c = (1/g) sum_{n>=1} (-1)^{n+1} z^{n-1} m_n
    V gj0 = constant<V>(m[6]), s = constant<V>(m[6]);
    for (int n = 5; n >= 0; --n) gj0 = constant<V>(m[n]) - z * gj0;
    for (int n = 5; n >= 1; --n) s = constant<V>(m[n]) - z * s;
    return scale(gj0, 0.5) + (d0 - g) * s / g;
  }
  const V A = g + scale(c, 0.25);
  V j0;
  if (value(c) > 0) {
    const V ac = A * c;
    j0 = scale(atanh(scale(sqrt(c / A), 0.5)), 2.0) / sqrt(ac);
  } else {
    const V ac = scale(A * c, -1.0);
    j0 = scale(atan(scale(sqrt(scale(c, -1.0) / A), 0.5)), 2.0) / sqrt(ac);
  }
  const V gj0 = g * j0;
  return scale(gj0, 0.5) + (d0 - g) * (constant<V>(1.0) - gj0) / c;
}

// Integral of f over the whole of bin k, W (y_k + H Phi). With a non-zero `coef`, adds
// coef * its derivatives with respect to the knots to the row's gradients.
inline double full_bin_integral(Row& r, int64_t k, double coef) {
  const double W = r.x[k + 1] - r.x[k], H = r.y[k + 1] - r.y[k], g = H / W;
  if (coef == 0.0) return W * (r.y[k] + H * bin_integral<double>(g, r.d[k], r.d[k + 1]));
  const Dual phi = bin_integral<Dual>({g, {1.0, 0.0, 0.0}}, {r.d[k], {0.0, 1.0, 0.0}},
                                {r.d[k + 1], {0.0, 0.0, 1.0}});
  {
    // g = H / W: dg/dH = 1 / W, dg/dW = -g / W.
    const double dI_dW = r.y[k] + H * phi.v - H * g * phi.p[0];
    const double dI_dH = W * phi.v + H * phi.p[0];
    r.gx[k] -= coef * dI_dW;
    r.gx[k + 1] += coef * dI_dW;
    r.gy[k] += coef * (W - dI_dH);
    r.gy[k + 1] += coef * dI_dH;
    r.gd[k] += coef * W * H * phi.p[1];
    r.gd[k + 1] += coef * W * H * phi.p[2];
  }
  return W * (r.y[k] + H * phi.v);
}

// Integral of f over [0, a], a in (0, 1]: whole bins in closed form (full_bin_integral),
// the bin cut by a with Gauss-Legendre. With a non-zero `coef`, adds coef *
// d(integral)/d(knots) to the row's gradients.
inline double integrate(Row& r, int64_t K, double a, const Quadrature& q, double coef) {
  double total = 0.0;
  const size_t n = q.nodes.size();
  for (int64_t k = 0; k < K; ++k) {
    const double lo = r.x[k];
    if (lo >= a) break;
    if (r.x[k + 1] <= a) {
      total += full_bin_integral(r, k, coef);
      continue;
    }
    // The cut bin: I = L sum_g w_g f(lo + L xi_g) with L = a - lo. Its exact derivative
    // with respect to lo is taken, so the gradient is that of the number computed.
    const double L = a - lo;
    double s = 0.0, d_lo = 0.0;
    for (size_t g = 0; g < n; ++g) {
      const double w = q.weights[g] * L;
      double gt = 0.0;  // coef * w * df/dtau at the node
      const double fv = eval_bin(r, k, lo + L * q.nodes[g], coef * w, coef != 0.0 ? &gt : nullptr).f;
      s += w * fv;
      d_lo += -q.weights[g] * fv * coef + gt * (1.0 - q.nodes[g]);
    }
    total += s;
    if (coef != 0.0) r.gx[k] += d_lo;
    break;
  }
  return total;
}

// Chains knot gradients back to the logits (softmax, cumulative sums, softplus).
template <typename T>
void knots_to_logits(const Params& p, Row& r, T* gwl, T* ghl, T* gdl, std::vector<double>& tmp) {
  const int64_t K = p.K;
  tmp.resize(K);
  auto chain = [&](const std::vector<double>& gknot, const std::vector<double>& s, double c, T* out) {
    // knot_k = sum_{j<k} w_j for 1 <= k <= K-1 (knot_0 and knot_K are constants)
    double acc = 0.0;
    for (int64_t j = K - 1; j >= 0; --j) {
      tmp[j] = acc * c;  // dL/dsoftmax_j = c * sum_{k>j, k<=K-1} gknot_k
      if (j >= 1) acc += gknot[j];
    }
    double dot = 0.0;
    for (int64_t j = 0; j < K; ++j) dot += s[j] * tmp[j];
    for (int64_t j = 0; j < K; ++j) out[j] = static_cast<T>(s[j] * (tmp[j] - dot));
  };
  chain(r.gx, r.sw, 1.0 - p.min_w * K, gwl);
  chain(r.gy, r.sh, 1.0 - p.min_h * K, ghl);
  for (int64_t k = 1; k < K; ++k) gdl[k - 1] = static_cast<T>(r.gd[k] * r.sig[k - 1]);
}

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
  for (int64_t i = 0; i < n; ++i) {
    const double v = static_cast<double>(p[i]);
    TORCH_CHECK(v >= 0.0 && v <= 1.0, "spline: tau must lie in [0, 1], found ", v,
                " at flat index ", i);
  }
}

// ---------------------------------------------------------------------------------------
// The autograd function on flattened inputs
// ---------------------------------------------------------------------------------------

// Inputs (contiguous): wl [M,K], hl [M,K], dl [M,K-1], alpha [M], beta [M], tau [M,N] or
// [N] (shared). Outputs: q [M,N], slope [M,N], mean [M], cvar [M] (or [0]), x, y, d [M,K+1].
class SplineFunction : public torch::autograd::Function<SplineFunction> {
 public:
  static variable_list forward(AutogradContext* ctx, Tensor wl, Tensor hl, Tensor dl,
                               Tensor alpha, Tensor beta, Tensor tau, Params p, int order,
                               bool want_mean, double cvar_alpha) {
    const int64_t M = wl.size(0), K = p.K, N = tau.size(-1);
    const bool shared_tau = tau.dim() == 1;
    const bool want_cvar = cvar_alpha > 0;
    auto opts = wl.options();
    Tensor q = torch::empty({M, N}, opts), slope = torch::empty({M, N}, opts);
    Tensor mean = torch::empty({want_mean ? M : 0}, opts), cvar = torch::empty({want_cvar ? M : 0}, opts);
    Tensor xo = torch::empty({M, K + 1}, opts), yo = torch::empty({M, K + 1}, opts),
           doo = torch::empty({M, K + 1}, opts);
    const int64_t S = Row::packed_size(K);
    Tensor packed = torch::empty({M, S}, opts.dtype(torch::kFloat64));
    double* pk = packed.data_ptr<double>();
    AT_DISPATCH_FLOATING_TYPES(wl.scalar_type(), "spline_forward", [&] {
      using T = scalar_t;
      const T *pw = wl.data_ptr<T>(), *ph = hl.data_ptr<T>(), *pd = dl.data_ptr<T>(),
              *pa = alpha.data_ptr<T>(), *pb = beta.data_ptr<T>(), *pt = tau.data_ptr<T>();
      T *pq = q.data_ptr<T>(), *ps = slope.data_ptr<T>(),
        *pm = want_mean ? mean.data_ptr<T>() : nullptr,
        *pc = want_cvar ? cvar.data_ptr<T>() : nullptr, *px = xo.data_ptr<T>(),
        *py = yo.data_ptr<T>(), *pdd = doo.data_ptr<T>();
      const Quadrature& quad = quadrature(order);
      at::parallel_for(0, M, grain(N, K, order), [&](int64_t begin, int64_t end) {
        Row r(K);
        std::vector<double> tmp;
        for (int64_t m = begin; m < end; ++m) {
          build_row(p, pw + m * K, ph + m * K, pd + m * (K - 1), pa[m], r, tmp);
          r.store(pk + m * S);
          const double sc = r.scale, sh = static_cast<double>(pb[m]);
          const T* tr = shared_tau ? pt : pt + m * N;
          for (int64_t n = 0; n < N; ++n) {
            const double t = static_cast<double>(tr[n]);
            const Eval e = eval_bin(r, find_bin(r, K, t), t, 0.0, nullptr);
            pq[m * N + n] = static_cast<T>(sc * e.f + sh);
            ps[m * N + n] = static_cast<T>(sc * e.slope);
          }
          if (pm) pm[m] = static_cast<T>(sc * integrate(r, K, 1.0, quad, 0.0) + sh);
          if (want_cvar) {
            pc[m] = static_cast<T>(sc * integrate(r, K, cvar_alpha, quad, 0.0) / cvar_alpha + sh);
          }
          for (int64_t k = 0; k <= K; ++k) {
            px[m * (K + 1) + k] = static_cast<T>(r.x[k]);
            py[m * (K + 1) + k] = static_cast<T>(sc * r.y[k] + sh);
            pdd[m * (K + 1) + k] = static_cast<T>(sc * r.d[k]);
          }
        }
      });
    });
    ctx->save_for_backward({packed, tau});
    ctx->saved_data["K"] = K;
    ctx->saved_data["min_w"] = p.min_w;
    ctx->saved_data["min_h"] = p.min_h;
    ctx->saved_data["min_d"] = p.min_d;
    ctx->saved_data["bound_d"] = p.bound_d;
    ctx->saved_data["order"] = static_cast<int64_t>(order);
    ctx->saved_data["cvar_alpha"] = cvar_alpha;
    ctx->saved_data["want_mean"] = want_mean;
    ctx->mark_non_differentiable({slope});
    // Outputs without an incoming gradient (usually x, y, d, mean) stay undefined in
    // backward instead of being materialized as zero tensors.
    ctx->set_materialize_grads(false);
    return {q, slope, mean, cvar, xo, yo, doo};
  }

  static variable_list backward(AutogradContext* ctx, variable_list grads) {
    auto saved = ctx->get_saved_variables();
    const Tensor packed = saved[0], tau = saved[1];
    Params p;
    p.K = ctx->saved_data["K"].toInt();
    p.min_w = ctx->saved_data["min_w"].toDouble();
    p.min_h = ctx->saved_data["min_h"].toDouble();
    p.min_d = ctx->saved_data["min_d"].toDouble();
    p.bound_d = ctx->saved_data["bound_d"].toDouble();
    const int order = static_cast<int>(ctx->saved_data["order"].toInt());
    const double cvar_alpha = ctx->saved_data["cvar_alpha"].toDouble();
    const int64_t M = packed.size(0), K = p.K, N = tau.size(-1), S = packed.size(1);
    const bool shared_tau = tau.dim() == 1;
    const bool tau_grad = ctx->needs_input_grad(5);

    // Undefined incoming gradients are zeros.
    auto grad_or_empty = [](const Tensor& g) { return g.defined() ? g.contiguous() : Tensor(); };
    Tensor gq = grad_or_empty(grads[0]), gm = grad_or_empty(grads[2]),
           gc = grad_or_empty(grads[3]), gx = grad_or_empty(grads[4]),
           gy = grad_or_empty(grads[5]), gd = grad_or_empty(grads[6]);
    if (cvar_alpha <= 0) gc = Tensor();
    if (!ctx->saved_data["want_mean"].toBool()) gm = Tensor();

    auto opts = tau.options();
    Tensor gwl = torch::empty({M, K}, opts), ghl = torch::empty({M, K}, opts),
           gdl = torch::empty({M, std::max<int64_t>(K - 1, 0)}, opts);
    Tensor ga = torch::empty({M}, opts), gb = torch::empty({M}, opts);
    Tensor gtau = tau_grad ? torch::zeros({M, N}, opts) : Tensor();

    const double* pk = packed.data_ptr<double>();
    AT_DISPATCH_FLOATING_TYPES(tau.scalar_type(), "spline_backward", [&] {
      using T = scalar_t;
      const T* pt = tau.data_ptr<T>();
      const T* pgq = gq.defined() ? gq.data_ptr<T>() : nullptr;
      const T* pgm = gm.defined() ? gm.data_ptr<T>() : nullptr;
      const T* pgc = gc.defined() ? gc.data_ptr<T>() : nullptr;
      const T* pgx = gx.defined() ? gx.data_ptr<T>() : nullptr;
      const T* pgy = gy.defined() ? gy.data_ptr<T>() : nullptr;
      const T* pgd = gd.defined() ? gd.data_ptr<T>() : nullptr;
      T *owl = gwl.data_ptr<T>(), *ohl = ghl.data_ptr<T>(), *odl = gdl.data_ptr<T>(),
        *oa = ga.data_ptr<T>(), *ob = gb.data_ptr<T>();
      T* ot = tau_grad ? gtau.data_ptr<T>() : nullptr;
      const Quadrature& quad = quadrature(order);
      at::parallel_for(0, M, grain(N, K, order), [&](int64_t begin, int64_t end) {
        Row r(K);
        std::vector<double> tmp;
        for (int64_t m = begin; m < end; ++m) {
          r.load(pk + m * S);
          r.zero_grads();
          const double sc = r.scale;
          double g_alpha = 0.0, g_beta = 0.0;
          if (pgq) {
            const T* tr = shared_tau ? pt : pt + m * N;
            for (int64_t n = 0; n < N; ++n) {
              const double up = static_cast<double>(pgq[m * N + n]);
              if (up == 0.0) continue;
              const double t = static_cast<double>(tr[n]);
              double gt = 0.0;
              // q = sc * f + beta
              const Eval e = eval_bin(r, find_bin(r, K, t), t, up * sc, &gt);
              g_alpha += up * sc * e.f;
              g_beta += up;
              if (ot) ot[m * N + n] = static_cast<T>(gt);
            }
          }
          if (pgm && pgm[m] != 0) {
            const double up = static_cast<double>(pgm[m]);
            g_alpha += up * sc * integrate(r, K, 1.0, quad, up * sc);
            g_beta += up;
          }
          if (pgc && pgc[m] != 0) {
            const double up = static_cast<double>(pgc[m]);
            g_alpha += up * sc * integrate(r, K, cvar_alpha, quad, up * sc / cvar_alpha) / cvar_alpha;
            g_beta += up;
          }
          for (int64_t k = 0; k <= K; ++k) {
            const int64_t i = m * (K + 1) + k;
            if (pgx) r.gx[k] += static_cast<double>(pgx[i]);
            if (pgy) {
              const double up = static_cast<double>(pgy[i]);
              r.gy[k] += up * sc;
              g_alpha += up * sc * r.y[k];
              g_beta += up;
            }
            if (pgd) {
              const double up = static_cast<double>(pgd[i]);
              r.gd[k] += up * sc;
              g_alpha += up * sc * r.d[k];
            }
          }
          knots_to_logits(p, r, owl + m * K, ohl + m * K, odl + m * (K - 1), tmp);
          oa[m] = static_cast<T>(g_alpha);
          ob[m] = static_cast<T>(g_beta);
        }
      });
    });
    if (tau_grad && shared_tau) gtau = gtau.sum(0);
    return {gwl, ghl, gdl, ga, gb, gtau, Tensor(), Tensor(), Tensor(), Tensor()};
  }

 private:
  // Rows per task for at::parallel_for: small batches stay on one thread.
  static int64_t grain(int64_t N, int64_t K, int order) {
    const int64_t work = N + K * (order + 2);
    return std::max<int64_t>(1, 32768 / std::max<int64_t>(1, work));
  }
};

}  // namespace

// ---------------------------------------------------------------------------------------
// Public entry point: validation, broadcasting, reshaping
// ---------------------------------------------------------------------------------------

SplineQuantiles spline_quantiles(const Tensor& width_logits, const Tensor& height_logits,
                                 const Tensor& derivative_logits, const Tensor& log_scale,
                                 const Tensor& shift, const Tensor& tau,
                                 const SplineOptions& options, const SplineQuery& query) {
  const std::optional<double>& cvar_alpha = query.cvar_alpha;
  TORCH_CHECK(width_logits.defined(), "spline: width_logits is undefined");
  TORCH_CHECK(height_logits.defined(), "spline: height_logits is undefined");
  TORCH_CHECK(derivative_logits.defined(), "spline: derivative_logits is undefined");
  TORCH_CHECK(log_scale.defined(), "spline: log_scale is undefined");
  TORCH_CHECK(shift.defined(), "spline: shift is undefined");
  TORCH_CHECK(tau.defined(), "spline: tau is undefined");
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
  std::vector<int64_t> dshape(batch.begin(), batch.end());
  dshape.push_back(K - 1);
  TORCH_CHECK(derivative_logits.sizes() == c10::IntArrayRef(dshape),
              "spline: derivative_logits must have shape ", c10::IntArrayRef(dshape),
              " ([..., K-1]), got ", derivative_logits.sizes());
  TORCH_CHECK(log_scale.sizes() == batch, "spline: log_scale must have the batch shape ", batch,
              ", got ", log_scale.sizes());
  TORCH_CHECK(shift.sizes() == batch, "spline: shift must have the batch shape ", batch, ", got ",
              shift.sizes());
  TORCH_CHECK(tau.dim() >= 1, "spline: tau must have shape broadcastable to [..., N], got a scalar");
  TORCH_CHECK(tau.dim() <= static_cast<int64_t>(batch.size()) + 1, "spline: tau has rank ", tau.dim(),
              " but the batch has rank ", batch.size(), "; tau must be broadcastable to [..., N]");
  const int64_t N = tau.size(-1);
  // Broadcast tau's leading dimensions against the batch shape.
  bool shared = true;
  for (int64_t i = 0; i + 1 < tau.dim(); ++i) {
    const int64_t bi = static_cast<int64_t>(batch.size()) - (tau.dim() - 1) + i;
    const int64_t ts = tau.size(i), bs = batch[bi];
    TORCH_CHECK(ts == bs || ts == 1, "spline: tau of shape ", tau.sizes(),
                " is not broadcastable to the batch shape ", batch, " plus [N]");
    if (ts != 1) shared = false;
  }
  if (cvar_alpha) {
    TORCH_CHECK(std::isfinite(*cvar_alpha) && *cvar_alpha > 0 && *cvar_alpha <= 1,
                "spline: cvar_alpha must be in (0, 1], got ", *cvar_alpha);
  }

  const int64_t M = c10::multiply_integers(batch);
  Tensor wl = width_logits.reshape({M, K}).contiguous();
  Tensor hl = height_logits.reshape({M, K}).contiguous();
  Tensor dl = derivative_logits.reshape({M, K - 1}).contiguous();
  Tensor a = log_scale.reshape({M}).contiguous();
  Tensor b = shift.reshape({M}).contiguous();
  Tensor t;
  if (shared) {
    t = tau.reshape({N}).contiguous();
  } else {
    std::vector<int64_t> full(batch.begin(), batch.end());
    full.push_back(N);
    t = tau.expand(full).reshape({M, N}).contiguous();
  }
  AT_DISPATCH_FLOATING_TYPES(dtype, "spline_check", [&] {
    check_finite<scalar_t>(wl, "width_logits");
    check_finite<scalar_t>(hl, "height_logits");
    check_finite<scalar_t>(dl, "derivative_logits");
    check_finite<scalar_t>(a, "log_scale");
    check_finite<scalar_t>(b, "shift");
    check_tau<scalar_t>(t);
  });

  Params p{K, options.min_bin_width, options.min_bin_height, options.min_derivative,
           options.boundary_derivative};
  auto out = SplineFunction::apply(wl, hl, dl, a, b, t, p, options.quadrature_order, query.mean,
                                   cvar_alpha ? *cvar_alpha : -1.0);

  std::vector<int64_t> qshape(batch.begin(), batch.end());
  qshape.push_back(N);
  std::vector<int64_t> kshape(batch.begin(), batch.end());
  kshape.push_back(K + 1);
  SplineQuantiles r;
  r.quantiles = out[0].view(qshape);
  r.slopes = out[1].view(qshape);
  if (query.mean) r.mean = out[2].view(batch);
  if (cvar_alpha) r.cvar = out[3].view(batch);
  r.x = out[4].view(kshape);
  r.y = out[5].view(kshape);
  r.d = out[6].view(kshape);
  return r;
}

}  // namespace splinerl::distributions
