// The spline quantile function in LibTorch operations: the reference, written to be read
// beside the paper (Section 3.1-3.2). Autograd differentiates it. Every row's arithmetic is
// in float64 (as the fast kernel's), and the outputs have the inputs' dtype.
//
// For one row, with K bins:
//   widths  w = m_w + (1 - K m_w) softmax(width logits)              Eq. 12
//   heights h = m_h + (1 - K m_h) softmax(height logits)
//   knots   x_0 = 0, x_k = w_1 + ... + w_k, x_K = 1; y likewise from h (the unit square)
//   derivatives d_0 = d_K = boundary_derivative, d_k = m_d + softplus(derivative logit k)
//   the range exp(alpha) (Eq. 13), or softplus(alpha), or R / (1 + (R - 1) exp(-alpha))
//   q(tau) = range f(tau) + beta, f Gregory and Delbourgo's rational quadratic in the bin
//   that holds tau                                                    Eq. 11
// and the mean, the integral of q over [0, 1], bin by bin in closed form (below).
#include "spline_reference.h"

#include <c10/util/accumulate.h>

#include <cmath>
#include <vector>

namespace splinerl::distributions::detail {
namespace {

using torch::Tensor;

// Eq. 12: m + (1 - K m) softmax(logits) [M, K] into `sizes`, and the knots [M, K + 1]: 0, the
// running sums, and 1 exactly.
Tensor knots_of(const Tensor& logits, double m, Tensor& sizes) {
  const int64_t K = logits.size(-1);
  sizes = m + (1.0 - static_cast<double>(K) * m) * torch::softmax(logits, -1);
  const Tensor zero = torch::zeros_like(sizes.narrow(-1, 0, 1));
  return torch::cat({zero, torch::cumsum(sizes, -1).narrow(-1, 0, K - 1), torch::ones_like(zero)}, -1);
}

// Eq. 13's range from alpha [M], for each of SplineOptions::scale_map.
Tensor range_of(const Tensor& alpha, const SplineOptions& o) {
  switch (o.scale_map) {
    case ScaleMap::Softplus: return torch::softplus(alpha);
    case ScaleMap::Bounded: return o.max_range / (1.0 + (o.max_range - 1.0) * torch::exp(-alpha));
    case ScaleMap::Exp: break;
  }
  return torch::exp(alpha);
}

// The unit-square spline at fractions t [M, N]: the knots of the bin that holds each t (the
// number of inner knots x_1 .. x_{K-1} at or below it), Eq. 11's value there and its slope.
struct AtFractions {
  Tensor f, slope;
};
AtFractions unit_spline_at(const Tensor& x, const Tensor& y, const Tensor& d, const Tensor& t, bool want_slope) {
  const int64_t K = x.size(-1) - 1;
  const Tensor k = K == 1 ? torch::zeros(t.sizes(), t.options().dtype(torch::kLong))
                          : torch::searchsorted(x.narrow(-1, 1, K - 1).detach().contiguous(), t.detach().contiguous(),
                                                /*out_int32=*/false, /*right=*/true);
  const Tensor k1 = k + 1;
  const Tensor xk = x.gather(-1, k), xk1 = x.gather(-1, k1), yk = y.gather(-1, k), yk1 = y.gather(-1, k1);
  const Tensor dk = d.gather(-1, k), dk1 = d.gather(-1, k1);
  const Tensor s = (yk1 - yk) / (xk1 - xk);     // the bin's secant slope g_k
  const Tensor xi = (t - xk) / (xk1 - xk);      // h_k(tau)
  const Tensor mid = xi * (1.0 - xi);
  const Tensor den = s + (dk1 + dk - 2.0 * s) * mid;
  AtFractions r;
  r.f = yk + (yk1 - yk) * (s * xi * xi + dk * mid) / den;  // Eq. 11
  if (want_slope) {
    r.slope = s * s * (dk1 * xi * xi + 2.0 * s * mid + dk * (1.0 - xi) * (1.0 - xi)) / (den * den);
  }
  return r;
}

// The integral over [0, 1] of Eq. 11's fraction N(h) / D(h), N = s h^2 + d0 h (1 - h),
// D = s + c h (1 - h), c = d0 + d1 - 2 s, for every bin [M, K]. With a = D(1/2) = s + c / 4
// (> 0) and r = c / a, writing h = 1/2 + u:
//   N / D = (d0 - s) / c + (s h + s (s - d0) / c) / D,  and  integral of du / (a - c u^2)
//   over [-1/2, 1/2] = S(r) / a,  S(r) = atanh(sqrt(r) / 2) / (sqrt(r) / 2) (r > 0), or
//   atan(sqrt(-r) / 2) / (sqrt(-r) / 2) (r < 0),
// so that the integral is (d0 - s) T(r) / a + s S(r) / (2 a) with T(r) = (1 - (1 - r / 4)
// S(r)) / r. Near c = 0 the two terms of T cancel; there both come from their series,
// S(r) = sum_n r^n / (4^n (2n + 1)) and T(r) = sum_{n >= 1} 2 r^(n-1) / (4^n (2n - 1) (2n + 1))
// (|r| < 1/2: each term at most an eighth of the last). At c = 0: 1/3 + d0 / (6 s).
Tensor bin_fraction_integrals(const Tensor& s, const Tensor& d0, const Tensor& d1) {
  const Tensor c = d0 + d1 - 2.0 * s;
  const Tensor a = s + 0.25 * c;
  const Tensor r = c / a;
  const Tensor small = r.abs() < 0.5;
  // Each branch sees only the inputs it is good for (else its gradient would be NaN).
  const Tensor rs = torch::where(small, r, torch::zeros_like(r));
  const Tensor rb = torch::where(small, torch::ones_like(r), r);
  Tensor s_series = torch::ones_like(r), t_series = torch::zeros_like(r);
  Tensor previous = torch::ones_like(r);  // rs^(n-1)
  double four = 1.0;                      // 4^n
  for (int n = 1; n <= 24; ++n) {
    four *= 4.0;
    t_series = t_series + 2.0 * previous / (four * (2 * n - 1) * (2 * n + 1));
    previous = previous * rs;  // rs^n
    s_series = s_series + previous / (four * (2 * n + 1));
  }
  const Tensor z = rb.abs().sqrt() * 0.5;
  const Tensor s_closed = torch::where(rb > 0, torch::atanh(z) / z, torch::atan(z) / z);
  const Tensor t_closed = (1.0 - (1.0 - 0.25 * rb) * s_closed) / rb;
  const Tensor S = torch::where(small, s_series, s_closed), T = torch::where(small, t_series, t_closed);
  return (d0 - s) * T / a + s * S / (2.0 * a);
}

}  // namespace

SplineQuantiles spline_reference(const Tensor& params, c10::IntArrayRef batch, int64_t K, const Tensor& tau, bool shared,
                                 const SplineOptions& o, const SplineQuery& query,
                                 const std::function<void()>& report_nonfinite) {
  if (!torch::isfinite(params.detach()).all().item<bool>()) report_nonfinite();
  const auto dtype = params.scalar_type();
  const int64_t M = c10::multiply_integers(batch), N = tau.size(-1);
  const Tensor v = params.reshape({M, 3 * K + 1}).to(torch::kDouble);
  const Tensor alpha = v.select(-1, 3 * K - 1), beta = v.select(-1, 3 * K);
  Tensor w, h;
  const Tensor x = knots_of(v.narrow(-1, 0, K), o.min_bin_width, w);    // [M, K + 1]
  const Tensor y = knots_of(v.narrow(-1, K, K), o.min_bin_height, h);   // the unit square's heights
  // Section 3.1: fixed derivatives at the ends, softplus inside.
  const Tensor ends = torch::full({M, 1}, o.boundary_derivative, v.options());
  Tensor d = torch::cat({ends, o.min_derivative + torch::softplus(v.narrow(-1, 2 * K, K - 1)), ends}, -1);
  const Tensor range = range_of(alpha, o);                               // [M]
  // DerivativeScale::Absolute: those are dq/dtau; the unit square's are them over the range.
  if (o.derivative_scale == DerivativeScale::Absolute) d = d / range.unsqueeze(-1);

  SplineQuantiles out;
  const auto shaped = [&](const Tensor& t, int64_t last) {
    std::vector<int64_t> s(batch.begin(), batch.end());
    if (last >= 0) s.push_back(last);
    return t.to(dtype).reshape(s);
  };
  // The quantiles at tau (and their slopes).
  const Tensor t = (shared ? tau.to(torch::kDouble).unsqueeze(0).expand({M, N}) : tau.to(torch::kDouble)).contiguous();
  if (N > 0) {
    const AtFractions at = unit_spline_at(x, y, d, t, query.slopes);
    out.quantiles = shaped(range.unsqueeze(-1) * at.f + beta.unsqueeze(-1), N);
    if (query.slopes) out.slopes = shaped((range.unsqueeze(-1) * at.slope).detach(), N);
  } else {
    out.quantiles = shaped(torch::zeros({M, 0}, v.options()), 0);
    if (query.slopes) out.slopes = out.quantiles.detach();
  }
  // The integrals of every bin in the unit square: w_k (y_k + (y_{k+1} - y_k) Phi_k).
  Tensor bins;
  if (query.mean || query.cvar_alpha) {
    const Tensor dy = y.narrow(-1, 1, K) - y.narrow(-1, 0, K);
    const Tensor s = dy / w;
    bins = w * (y.narrow(-1, 0, K) + dy * bin_fraction_integrals(s, d.narrow(-1, 0, K), d.narrow(-1, 1, K)));
  }
  if (query.mean) out.mean = shaped(range * bins.sum(-1) + beta, -1);
  if (query.cvar_alpha) {
    // The lower-tail CVaR at level a: (1/a) times the integral of q over [0, a]; the bins
    // below a whole, the one a cuts by Gauss-Legendre over [x_k, a].
    const double level = *query.cvar_alpha;
    Tensor below;
    if (level >= 1.0) {
      below = bins.sum(-1);
    } else {
      const Tensor lv = torch::full({M, 1}, level, v.options());
      const Tensor kc = K == 1 ? torch::zeros({M, 1}, torch::kLong)
                               : torch::searchsorted(x.narrow(-1, 1, K - 1).detach().contiguous(), lv, false, true);
      const Tensor whole = (torch::arange(K, torch::kLong).unsqueeze(0) < kc).to(v.scalar_type());
      const Tensor xc = x.gather(-1, kc);                                // [M, 1]
      std::vector<double> nodes, weights;
      gauss_legendre_unit(o.quadrature_order, nodes, weights);
      const Tensor u = torch::tensor(nodes, v.options()).unsqueeze(0), wq = torch::tensor(weights, v.options());
      const Tensor taus = xc + (level - xc) * u;                         // [M, order], all in bin kc
      const Tensor cut = (level - xc.squeeze(-1)) * (unit_spline_at(x, y, d, taus, false).f * wq).sum(-1);
      below = (bins * whole).sum(-1) + cut;
    }
    out.cvar = shaped((range * below + beta * level) / level, -1);
  }
  if (query.knots) {
    out.x = shaped(x, K + 1);
    out.y = shaped(range.unsqueeze(-1) * y + beta.unsqueeze(-1), K + 1);
    out.d = shaped(range.unsqueeze(-1) * d, K + 1);
  }
  return out;
}

}  // namespace splinerl::distributions::detail
