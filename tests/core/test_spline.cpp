// Tests of the rational-quadratic spline quantile function (Eq. 10-13).
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <functional>
#include <vector>

#include "splinerl/common/kernels.h"
#include "splinerl/distributions/spline.h"

namespace sd = splinerl::distributions;
using torch::Tensor;

namespace {

// A float tensor's bit patterns (torch::equal takes -0 for +0).
torch::Tensor bit_patterns(const torch::Tensor& t) {
  const torch::Tensor c = t.contiguous();
  return c.scalar_type() == torch::kFloat64 ? c.view(torch::kInt64) : c.view(torch::kInt32);
}

struct Inputs {
  Tensor wl, hl, dl, a, b;
};

Inputs random_inputs(std::vector<int64_t> batch, int64_t K, torch::Dtype dt, double spread = 2.0) {
  auto o = torch::TensorOptions().dtype(dt);
  auto with = [&](int64_t last) {
    auto s = batch;
    s.push_back(last);
    return s;
  };
  Inputs in;
  in.wl = torch::randn(with(K), o) * spread;
  in.hl = torch::randn(with(K), o) * spread;
  in.dl = torch::randn(with(K - 1), o) * spread;
  in.a = torch::randn(batch, o);
  in.b = torch::randn(batch, o) * 3;
  return in;
}

sd::SplineQuantiles eval(const Inputs& in, const Tensor& tau, const sd::SplineOptions& o = {},
                         std::optional<double> cvar = std::nullopt) {
  return sd::spline_quantiles(in.wl, in.hl, in.dl, in.a, in.b, tau, o, {true, cvar});
}

// Direct scalar implementation of Eq. 11-13, written independently of the library: the
// knots are built with plain loops, the bin is found by a linear scan, and Eq. 11 is used
// in the paper's form with un-normalized y and d.
double reference_quantile(const std::vector<double>& wl, const std::vector<double>& hl,
                          const std::vector<double>& dl, double alpha, double beta, double tau,
                          const sd::SplineOptions& o) {
  const size_t K = wl.size();
  auto softmax = [](const std::vector<double>& v) {
    double m = -INFINITY;
    for (double x : v) m = std::max(m, x);
    std::vector<double> e(v.size());
    double s = 0;
    for (size_t i = 0; i < v.size(); ++i) s += (e[i] = std::exp(v[i] - m));
    for (auto& x : e) x /= s;
    return e;
  };
  auto sw = softmax(wl), sh = softmax(hl);
  const double scale = std::exp(alpha);
  std::vector<double> x(K + 1), y(K + 1), d(K + 1);
  x[0] = 0;
  y[0] = beta;
  double cx = 0, cy = 0;
  for (size_t k = 1; k <= K; ++k) {
    cx += o.min_bin_width + (1 - K * o.min_bin_width) * sw[k - 1];
    cy += o.min_bin_height + (1 - K * o.min_bin_height) * sh[k - 1];
    x[k] = (k == K) ? 1.0 : cx;
    y[k] = scale * ((k == K) ? 1.0 : cy) + beta;
  }
  // Derivatives of the unit square scaled by the range, or (Absolute) dq/dtau as given.
  const double dunit = o.derivative_scale == sd::DerivativeScale::Absolute ? 1.0 : scale;
  d[0] = d[K] = dunit * o.boundary_derivative;
  for (size_t k = 1; k < K; ++k) d[k] = dunit * (o.min_derivative + std::log1p(std::exp(dl[k - 1])));
  size_t k = 0;
  while (k + 1 < K && tau >= x[k + 1]) ++k;
  const double g = (y[k + 1] - y[k]) / (x[k + 1] - x[k]);
  const double h = (tau - x[k]) / (x[k + 1] - x[k]);
  return y[k] + (y[k + 1] - y[k]) * (g * h * h + d[k] * h * (1 - h)) /
                    (g + (d[k + 1] + d[k] - 2 * g) * h * (1 - h));
}

std::vector<double> to_vec(const Tensor& t) {
  Tensor c = t.to(torch::kFloat64).contiguous();
  return std::vector<double>(c.data_ptr<double>(), c.data_ptr<double>() + c.numel());
}

// Central finite differences of the scalar `f` with respect to every element of `x`
// (modified in place and restored). Uses only forward evaluations.
Tensor finite_difference(const std::function<double()>& f, Tensor x, double eps = 1e-6) {
  Tensor g = torch::zeros_like(x);
  auto xa = x.accessor<double, 1>();
  for (int64_t i = 0; i < x.numel(); ++i) {
    const double orig = xa[i];
    xa[i] = orig + eps;
    const double fp = f();
    xa[i] = orig - eps;
    const double fm = f();
    xa[i] = orig;
    g[i] = (fp - fm) / (2 * eps);
  }
  return g;
}

// Largest relative disagreement between an analytic and a numeric gradient, entry by
// entry, each relative to its own size but never to less than 1e-3 of the largest entry
// (so that rounding in entries near 0 does not count as error).
double gradient_error(const Tensor& analytic, const Tensor& numeric) {
  const double floor = 1e-3 * numeric.abs().max().item<double>() + 1e-12;
  return ((analytic - numeric).abs() / (numeric.abs() + floor)).max().item<double>();
}

}  // namespace

TEST(Spline, MonotoneOnDenseGridForManySeeds) {
  Tensor tau = torch::linspace(0, 1, 1000, torch::kFloat64);
  for (int seed = 0; seed < 50; ++seed) {
    torch::manual_seed(seed);
    auto in = random_inputs({4}, 2 + seed % 20, torch::kFloat64, 3.0);
    auto r = eval(in, tau);
    Tensor diff = r.quantiles.diff(1, -1);
    EXPECT_GE(diff.min().item<double>(), 0.0) << "seed " << seed;
    // Every bin's height is above the minimum here, so the function strictly increases.
    EXPECT_GT(diff.min().item<double>(), 0.0) << "seed " << seed;
    EXPECT_TRUE((r.slopes > 0).all().item<bool>()) << "seed " << seed;
  }
}

TEST(Spline, InterpolatesKnotsExactlyAndEndpoints) {
  torch::manual_seed(1);
  auto in = random_inputs({3}, 7, torch::kFloat64, 1.0);
  auto r0 = eval(in, torch::tensor({0.5}, torch::kFloat64));
  for (int64_t m = 0; m < 3; ++m) {
    Tensor x = r0.x[m];
    EXPECT_EQ(x[0].item<double>(), 0.0);
    EXPECT_EQ(x[-1].item<double>(), 1.0);
    // Query exactly at the knots: values equal y_k.
    auto rm = sd::spline_quantiles(in.wl[m], in.hl[m], in.dl[m], in.a[m], in.b[m], x);
    auto diff = (rm.quantiles - r0.y[m]).abs().max().item<double>();
    EXPECT_LT(diff, 1e-12) << "row " << m;
    EXPECT_DOUBLE_EQ(r0.y[m][0].item<double>(), in.b[m].item<double>());
    EXPECT_NEAR(r0.y[m][-1].item<double>(), std::exp(in.a[m].item<double>()) + in.b[m].item<double>(),
                1e-12);
    // The reported slope at each knot equals d_k, and so does a central difference
    // taken inside the domain.
    EXPECT_LT((rm.slopes - r0.d[m]).abs().max().item<double>(), 1e-9 * (1 + r0.d[m].abs().max().item<double>()));
    for (int64_t k = 1; k < 7; ++k) {
      // The second derivative jumps at a knot (the spline is C1, not C2), so the central
      // difference errs by O(h): take h tiny relative to both neighbouring bins.
      const double xk = x[k].item<double>();
      const double h = 1e-7 * std::min(xk - x[k - 1].item<double>(), x[k + 1].item<double>() - xk);
      auto pm = sd::spline_quantiles(in.wl[m], in.hl[m], in.dl[m], in.a[m], in.b[m],
                                     torch::tensor({xk - h, xk + h}, torch::kFloat64));
      const double fd = (pm.quantiles[1].item<double>() - pm.quantiles[0].item<double>()) / (2 * h);
      EXPECT_NEAR(fd, r0.d[m][k].item<double>(), 1e-4 * (1 + std::abs(fd))) << "knot " << k;
    }
  }
}

TEST(Spline, AgreesWithScalarEquation11) {
  for (auto dscale : {sd::DerivativeScale::Range, sd::DerivativeScale::Absolute}) {
  SCOPED_TRACE(dscale == sd::DerivativeScale::Range ? "derivative_scale range" : "derivative_scale absolute");
  sd::SplineOptions o;
  o.min_bin_width = 0.01;
  o.min_bin_height = 0.02;
  o.min_derivative = 0.05;
  o.boundary_derivative = 0.3;
  o.derivative_scale = dscale;
  for (int seed = 0; seed < 20; ++seed) {
    torch::manual_seed(100 + seed);
    const int64_t K = 1 + seed;
    auto in = random_inputs({5}, K, torch::kFloat64);
    Tensor tau = torch::rand({5, 33}, torch::kFloat64);
    tau.index_put_({torch::indexing::Slice(), 0}, 0.0);
    tau.index_put_({torch::indexing::Slice(), 1}, 1.0);
    auto r = eval(in, tau, o);
    for (int64_t m = 0; m < 5; ++m) {
      auto wl = to_vec(in.wl[m]), hl = to_vec(in.hl[m]), dl = to_vec(in.dl[m]);
      for (int64_t n = 0; n < 33; ++n) {
        const double ref = reference_quantile(wl, hl, dl, in.a[m].item<double>(), in.b[m].item<double>(),
                                              tau[m][n].item<double>(), o);
        EXPECT_NEAR(r.quantiles[m][n].item<double>(), ref, 1e-10 * (1 + std::abs(ref)))
            << "seed " << seed << " m " << m << " n " << n;
      }
      // The knot derivatives reported are dq/dtau: with Absolute, the logits' own values.
      if (dscale == sd::DerivativeScale::Absolute) {
        EXPECT_NEAR(r.d[m][0].item<double>(), 0.3, 1e-12);
        EXPECT_NEAR(r.d[m][K].item<double>(), 0.3, 1e-12);
        for (int64_t k = 1; k < K; ++k) {
          EXPECT_NEAR(r.d[m][k].item<double>(), 0.05 + std::log1p(std::exp(dl[k - 1])), 1e-12);
        }
      }
    }
  }
  }
}

// For every map from alpha to the range: exp (Eq. 13), softplus and bounded (R = 3, so that
// the inputs' alphas reach the map's saturating part).
TEST(Spline, GradientsMatchFiniteDifferencesForEveryInput) {
  for (auto map : {sd::ScaleMap::Exp, sd::ScaleMap::Softplus, sd::ScaleMap::Bounded})
  for (auto dscale : {sd::DerivativeScale::Range, sd::DerivativeScale::Absolute}) {
  SCOPED_TRACE(std::string(map == sd::ScaleMap::Exp        ? "scale_map exp"
                           : map == sd::ScaleMap::Softplus ? "scale_map softplus"
                                                           : "scale_map bounded") +
               (dscale == sd::DerivativeScale::Range ? ", derivative_scale range" : ", derivative_scale absolute"));
  sd::SplineOptions opts;
  opts.scale_map = map;
  if (map == sd::ScaleMap::Bounded) opts.max_range = 3.0;
  opts.derivative_scale = dscale;
  torch::manual_seed(7);
  const int64_t K = 5;
  auto in = random_inputs({2}, K, torch::kFloat64);
  Tensor tau = torch::rand({2, 6}, torch::kFloat64);
  // Fixed random weights make every output contribute to one scalar.
  Tensor wq = torch::randn({2, 6}, torch::kFloat64), wm = torch::randn({2}, torch::kFloat64),
         wc = torch::randn({2}, torch::kFloat64), wy = torch::randn({2, K + 1}, torch::kFloat64),
         wd = torch::randn({2, K + 1}, torch::kFloat64), wx = torch::randn({2, K + 1}, torch::kFloat64);
  const double alpha = 0.37;
  auto objective = [&](const sd::SplineQuantiles& r) {
    return (r.quantiles * wq).sum() + (r.mean * wm).sum() + (r.cvar * wc).sum() + (r.y * wy).sum() +
           (r.d * wd).sum() + (r.x * wx).sum();
  };
  std::vector<Tensor*> inputs = {&in.wl, &in.hl, &in.dl, &in.a, &in.b, &tau};
  const char* names[] = {"width_logits", "height_logits", "derivative_logits", "log_scale", "shift", "tau"};
  // Per input, about 10-40x the error measured on this case (with both scale maps: widths
  // 8e-8, heights 6e-8, derivatives 5e-8, log_scale 2e-10, shift 2e-9, tau 2.5e-7: the
  // central differences' own rounding and truncation). A 0.1% error in one partial
  // derivative of Eq. 11 inside the kernel (tried: df/dd_{k+1}, df/dx_k, df/dy_{k+1})
  // fails it.
  const double kTolerance[] = {1e-6, 1e-6, 1e-6, 1e-8, 1e-7, 5e-6};
  for (auto* t : inputs) t->requires_grad_(true);
  auto r = sd::spline_quantiles(in.wl, in.hl, in.dl, in.a, in.b, tau, opts, {true, alpha});
  // Guard: the analytic gradient comes from the spline's own backward kernel, not from
  // autograd re-deriving the forward.
  ASSERT_TRUE(r.quantiles.grad_fn());
  std::string chain;
  for (auto* node = r.quantiles.grad_fn().get(); node;
       node = node->next_edges().empty() ? nullptr : node->next_edges()[0].function.get()) {
    chain += node->name() + " ";
  }
  EXPECT_NE(chain.find("SplineFunction"), std::string::npos) << chain;
  objective(r).backward();
  torch::NoGradGuard ng;
  for (size_t i = 0; i < inputs.size(); ++i) {
    Tensor flat = inputs[i]->detach().clone().reshape({-1});
    auto f = [&]() {
      std::vector<Tensor> cur;
      for (size_t j = 0; j < inputs.size(); ++j) cur.push_back(inputs[j]->detach());
      cur[i] = flat.view(inputs[i]->sizes());
      auto rr = sd::spline_quantiles(cur[0], cur[1], cur[2], cur[3], cur[4], cur[5], opts, {true, alpha});
      return objective(rr).item<double>();
    };
    Tensor numeric = finite_difference(f, flat);
    Tensor analytic = inputs[i]->grad().reshape({-1});
    EXPECT_LT(gradient_error(analytic, numeric), kTolerance[i]) << names[i] << "\nanalytic " << analytic
                                                                << "\nnumeric " << numeric;
    // Guard: the check is able to fail. A gradient off by 0.01% in its largest entry is
    // caught.
    Tensor wrong = analytic.clone();
    const int64_t big = numeric.abs().argmax().item<int64_t>();
    wrong[big] = wrong[big] * (1 + 1e-4);
    EXPECT_GT(gradient_error(wrong, numeric), kTolerance[i]) << names[i];
  }
  }
}

// With the softplus map, the spline is the exp-map spline at log(softplus(alpha)), for
// ordinary alphas and for alphas whose exp overflows or underflows.
TEST(Spline, SoftplusScaleIsTheExpSplineAtLogSoftplusAlpha) {
  torch::manual_seed(11);
  const int64_t K = 6;
  auto in = random_inputs({5}, K, torch::kFloat64);
  in.a = torch::tensor({-3.0, -0.2, 0.0, 1.5, 40.0}, torch::kFloat64);
  Tensor tau = torch::rand({5, 9}, torch::kFloat64);
  sd::SplineOptions soft;
  soft.scale_map = sd::ScaleMap::Softplus;
  auto r = eval(in, tau, soft, 0.3);
  Inputs ex = in;
  ex.a = torch::log(torch::nn::functional::softplus(in.a));
  auto e = eval(ex, tau, {}, 0.3);
  EXPECT_TRUE(torch::allclose(r.quantiles, e.quantiles, 1e-12, 1e-12));
  EXPECT_TRUE(torch::allclose(r.mean, e.mean, 1e-12, 1e-12));
  EXPECT_TRUE(torch::allclose(r.cvar, e.cvar, 1e-12, 1e-12));
  EXPECT_TRUE(torch::allclose(r.d, e.d, 1e-12, 1e-12));
  // The range q(1) - q(0) is softplus(alpha): alpha itself for large alpha, not exp(alpha).
  EXPECT_NEAR((r.y.select(-1, K) - r.y.select(-1, 0))[4].item<double>(), 40.0, 1e-9);
  EXPECT_NEAR((r.y.select(-1, K) - r.y.select(-1, 0))[0].item<double>(), std::log1p(std::exp(-3.0)), 1e-12);
  // Where exp(alpha) overflows, softplus stays finite, with a finite gradient of slope 1.
  Inputs big = in;
  big.a = torch::tensor({800.0, -800.0, 0.0, 0.0, 0.0}, torch::kFloat64).requires_grad_(true);
  auto b = eval(big, tau, soft);
  EXPECT_TRUE(torch::isfinite(b.quantiles).all().item<bool>());
  EXPECT_NEAR((b.y.select(-1, K) - b.y.select(-1, 0))[0].item<double>(), 800.0, 1e-9);
  b.mean.sum().backward();
  Tensor g = big.a.grad();
  EXPECT_TRUE(torch::isfinite(g).all().item<bool>()) << g;
  // d mean / d alpha = sigmoid(alpha) * (mean - beta) / range: for alpha = 800 that is the
  // normalized mean, in (0, 1).
  const double norm_mean = ((b.mean - big.b) / 800.0)[0].item<double>();
  EXPECT_NEAR(g[0].item<double>(), norm_mean, 1e-9);
  EXPECT_GT(norm_mean, 0.0);
  EXPECT_LT(norm_mean, 1.0);
}

TEST(Spline, ExtremeLogitsGiveFiniteValuesAndGradients) {
  const int64_t K = 8;
  auto o64 = torch::kFloat64;
  std::vector<std::pair<std::string, Inputs>> cases;
  for (double mag : {1e4, -1e4}) {
    Inputs in;
    in.wl = torch::full({2, K}, mag, o64);
    in.hl = torch::full({2, K}, -mag, o64);
    in.dl = torch::full({2, K - 1}, mag, o64);
    in.a = torch::full({2}, 5.0, o64);
    in.b = torch::zeros({2}, o64);
    cases.push_back({"constant " + std::to_string(mag), in});
  }
  {
    Inputs in;  // one-hot bins: one huge logit each, alternating signs of derivatives
    in.wl = torch::zeros({2, K}, o64);
    in.wl.index_put_({torch::indexing::Slice(), 3}, 1e4);
    in.hl = torch::zeros({2, K}, o64);
    in.hl.index_put_({torch::indexing::Slice(), 6}, 1e4);
    in.dl = torch::tensor({1e4, -1e4, 1e4, -1e4, 1e4, -1e4, 1e4}, o64).repeat({2, 1});
    in.a = torch::tensor({-20.0, 20.0}, o64);
    in.b = torch::tensor({1e3, -1e3}, o64);
    cases.push_back({"one-hot", in});
  }
  {
    Inputs in;  // minimum-width bins everywhere but one
    in.wl = torch::full({2, K}, -1e4, o64);
    in.wl.index_put_({torch::indexing::Slice(), 0}, 1e4);
    in.hl = torch::full({2, K}, 1e4, o64);
    in.hl.index_put_({torch::indexing::Slice(), 0}, -1e4);
    in.dl = torch::full({2, K - 1}, -1e4, o64);
    in.a = torch::zeros({2}, o64);
    in.b = torch::zeros({2}, o64);
    cases.push_back({"min-width", in});
  }
  Tensor tau = torch::linspace(0, 1, 257, o64);
  for (auto dt : {torch::kFloat64, torch::kFloat32}) {
    for (auto& [name, in0] : cases) {
      auto leaf = [&](const Tensor& t) { return t.detach().to(dt).clone().requires_grad_(); };
      Inputs in{leaf(in0.wl), leaf(in0.hl), leaf(in0.dl), leaf(in0.a), leaf(in0.b)};
      auto r = eval(in, tau.to(dt), {}, 0.25);
      for (auto& t : {r.quantiles, r.slopes, r.mean, r.cvar, r.x, r.y, r.d}) {
        EXPECT_TRUE(torch::isfinite(t).all().item<bool>()) << name;
      }
      EXPECT_GE(r.quantiles.diff(1, -1).min().item<double>(), 0.0) << name;
      (r.quantiles.sum() + r.mean.sum() + r.cvar.sum()).backward();
      for (auto* t : {&in.wl, &in.hl, &in.dl, &in.a, &in.b}) {
        EXPECT_TRUE(torch::isfinite(t->grad()).all().item<bool>()) << name;
      }
    }
  }
}

TEST(Spline, MeanAndCvarMatchDenseRiemannSums) {
  for (int seed = 0; seed < 10; ++seed) {
    torch::manual_seed(300 + seed);
    auto in = random_inputs({3}, 4 + 3 * seed, torch::kFloat64, 2.5);
    const int64_t n = 200000;
    Tensor mid = (torch::arange(n, torch::kFloat64) + 0.5) / n;  // midpoint rule
    for (double alpha : {0.05, 0.3, 0.77, 1.0}) {
      auto r = eval(in, mid * alpha, {}, alpha);
      Tensor riemann = r.quantiles.mean(-1);
      EXPECT_LT((r.cvar - riemann).abs().max().item<double>(), 1e-6) << "seed " << seed << " alpha " << alpha;
      if (alpha == 1.0) {
        EXPECT_LT((r.mean - riemann).abs().max().item<double>(), 1e-6);
        EXPECT_LT((r.cvar - r.mean).abs().max().item<double>(), 1e-12);
      }
    }
  }
}

TEST(Spline, BatchedEqualsPerElementAndBroadcastsTau) {
  torch::manual_seed(11);
  auto in = random_inputs({3, 2}, 6, torch::kFloat64);
  Tensor tau = torch::rand({3, 2, 9}, torch::kFloat64);
  auto r = eval(in, tau, {}, 0.4);
  for (int64_t i = 0; i < 3; ++i) {
    for (int64_t j = 0; j < 2; ++j) {
      auto e = sd::spline_quantiles(in.wl[i][j], in.hl[i][j], in.dl[i][j], in.a[i][j], in.b[i][j],
                                    tau[i][j], {}, {true, 0.4});
      EXPECT_TRUE(torch::equal(bit_patterns(e.quantiles), bit_patterns(r.quantiles[i][j])));
      EXPECT_TRUE(torch::equal(bit_patterns(e.mean), bit_patterns(r.mean[i][j])));
      EXPECT_TRUE(torch::equal(bit_patterns(e.cvar), bit_patterns(r.cvar[i][j])));
      EXPECT_TRUE(torch::equal(bit_patterns(e.y), bit_patterns(r.y[i][j])));
    }
  }
  // A shared [N] tau equals the same tau expanded over the batch; so does [2, N].
  Tensor shared = torch::rand({9}, torch::kFloat64);
  auto a = eval(in, shared), b = eval(in, shared.expand({3, 2, 9}).contiguous()),
       c = eval(in, shared.expand({2, 9}).contiguous());
  EXPECT_TRUE(torch::equal(bit_patterns(a.quantiles), bit_patterns(b.quantiles)));
  EXPECT_TRUE(torch::equal(bit_patterns(a.quantiles), bit_patterns(c.quantiles)));
  // Empty tau: the mean alone.
  auto m = eval(in, torch::empty({0}, torch::kFloat64));
  EXPECT_EQ(m.quantiles.size(-1), 0);
  EXPECT_TRUE(torch::equal(bit_patterns(m.mean), bit_patterns(a.mean)));
}

TEST(Spline, Float32AgreesWithFloat64) {
  torch::manual_seed(5);
  auto in = random_inputs({16}, 8, torch::kFloat64);
  Tensor tau = torch::rand({16, 12}, torch::kFloat64);
  auto r64 = eval(in, tau, {}, 0.1);
  Inputs f{in.wl.to(torch::kFloat32), in.hl.to(torch::kFloat32), in.dl.to(torch::kFloat32),
           in.a.to(torch::kFloat32), in.b.to(torch::kFloat32)};
  auto r32 = eval(f, tau.to(torch::kFloat32), {}, 0.1);
  EXPECT_EQ(r32.quantiles.scalar_type(), torch::kFloat32);
  EXPECT_LT((r32.quantiles.to(torch::kFloat64) - r64.quantiles).abs().max().item<double>(), 1e-4);
  EXPECT_LT((r32.mean.to(torch::kFloat64) - r64.mean).abs().max().item<double>(), 1e-4);
}

TEST(Spline, GaussLegendreIntegratesPolynomialsExactly) {
  std::vector<double> x, w;
  for (int order : {1, 2, 5, 8, 16, 64}) {
    sd::gauss_legendre_unit(order, x, w);
    for (int p = 0; p < 2 * order; ++p) {
      double s = 0;
      for (int i = 0; i < order; ++i) s += w[i] * std::pow(x[i], p);
      EXPECT_NEAR(s, 1.0 / (p + 1), 1e-13) << "order " << order << " power " << p;
    }
  }
}

TEST(Spline, InvalidInputsRaiseNamingTheArgument) {
  auto d = torch::kFloat64;
  auto ok = random_inputs({2}, 4, d);
  Tensor tau = torch::rand({5}, d);
  struct Case {
    std::string expect;
    std::function<void()> call;
  };
  auto call = [&](Inputs in, Tensor t, sd::SplineOptions o = {}, std::optional<double> cv = std::nullopt) {
    return [=] { sd::spline_quantiles(in.wl, in.hl, in.dl, in.a, in.b, t, o, {true, cv}); };
  };
  auto with = [&](std::function<void(Inputs&)> edit) {
    Inputs in{ok.wl.clone(), ok.hl.clone(), ok.dl.clone(), ok.a.clone(), ok.b.clone()};
    edit(in);
    return in;
  };
  sd::SplineOptions too_wide;
  too_wide.min_bin_width = 0.25;  // 4 * 0.25 = 1
  sd::SplineOptions zero_h;
  zero_h.min_bin_height = 0.0;
  sd::SplineOptions neg_d;
  neg_d.min_derivative = -1;
  sd::SplineOptions zero_bd;
  zero_bd.boundary_derivative = 0;
  sd::SplineOptions bad_order;
  bad_order.quadrature_order = 0;
  std::vector<Case> cases = {
      {"height_logits", call(with([](Inputs& i) { i.hl = i.hl.narrow(-1, 0, 3); }), tau)},
      {"derivative_logits", call(with([](Inputs& i) { i.dl = torch::zeros({2, 4}, torch::kFloat64); }), tau)},
      {"log_scale", call(with([](Inputs& i) { i.a = torch::zeros({3}, torch::kFloat64); }), tau)},
      {"shift", call(with([](Inputs& i) { i.b = torch::zeros({2, 1}, torch::kFloat64); }), tau)},
      {"K >= 1", call(with([](Inputs& i) {
         i.wl = torch::zeros({2, 0}, torch::kFloat64);
         i.hl = i.wl;
       }), tau)},
      {"width_logits", call(with([](Inputs& i) { i.wl = torch::zeros({}, torch::kFloat64); }), tau)},
      {"tau", call(ok, torch::tensor({0.5, 1.5}, d))},
      {"tau", call(ok, torch::tensor({-1e-9}, d))},
      {"tau", call(ok, torch::tensor({std::nan("")}, d))},
      {"tau", call(ok, torch::rand({3, 5}, d))},
      {"tau", call(ok, torch::tensor(0.5, d))},
      {"width_logits", call(with([](Inputs& i) { i.wl[0][1] = std::nan(""); }), tau)},
      {"height_logits", call(with([](Inputs& i) { i.hl[1][0] = INFINITY; }), tau)},
      {"derivative_logits", call(with([](Inputs& i) { i.dl[1][2] = -INFINITY; }), tau)},
      {"log_scale", call(with([](Inputs& i) { i.a[0] = std::nan(""); }), tau)},
      {"shift", call(with([](Inputs& i) { i.b[1] = INFINITY; }), tau)},
      {"dtype", call(with([](Inputs& i) { i.hl = i.hl.to(torch::kFloat32); }), tau)},
      {"float32 or float64", call(with([](Inputs& i) {
         i.wl = i.wl.to(torch::kInt64);
       }), tau)},
      {"min_bin_width", call(ok, tau, too_wide)},
      {"min_bin_height", call(ok, tau, zero_h)},
      {"min_derivative", call(ok, tau, neg_d)},
      {"boundary_derivative", call(ok, tau, zero_bd)},
      {"quadrature_order", call(ok, tau, bad_order)},
      {"cvar_alpha", call(ok, tau, {}, 0.0)},
      {"cvar_alpha", call(ok, tau, {}, 1.5)},
  };
  for (auto& c : cases) {
    try {
      c.call();
      ADD_FAILURE() << "no error for case expecting '" << c.expect << "'";
    } catch (const c10::Error& e) {
      EXPECT_NE(std::string(e.what()).find(c.expect), std::string::npos)
          << "expected '" << c.expect << "' in: " << e.what_without_backtrace();
    }
  }
}

// The packed entry point computes exactly what the six-tensor one does, values and
// gradients, and only the outputs it is asked for.
TEST(Spline, PackedEqualsSixTensorApiWithGradients) {
  torch::manual_seed(21);
  const int64_t K = 5;
  auto in = random_inputs({3, 2}, K, torch::kFloat64);
  Tensor tau = torch::rand({3, 2, 7}, torch::kFloat64);
  Tensor packed = torch::cat({in.wl, in.hl, in.dl, in.a.unsqueeze(-1), in.b.unsqueeze(-1)}, -1)
                      .detach()
                      .requires_grad_();
  for (auto* t : {&in.wl, &in.hl, &in.dl, &in.a, &in.b}) t->requires_grad_(true);
  tau.requires_grad_(true);
  Tensor tau2 = tau.detach().clone().requires_grad_();
  const sd::SplineQuery all{true, 0.3};
  auto six = sd::spline_quantiles(in.wl, in.hl, in.dl, in.a, in.b, tau, {}, all);
  auto one = sd::spline_quantiles_packed(packed, tau2, {}, all);
  for (auto [a, b] : {std::pair{six.quantiles, one.quantiles},
                      {six.slopes, one.slopes},
                      {six.mean, one.mean},
                      {six.cvar, one.cvar},
                      {six.x, one.x},
                      {six.y, one.y},
                      {six.d, one.d}}) {
    EXPECT_TRUE(torch::equal(bit_patterns(a), bit_patterns(b)));
  }
  Tensor wq = torch::randn({3, 2, 7}, torch::kFloat64),
         wk = torch::randn({3, 2, K + 1}, torch::kFloat64);
  auto objective = [&](const sd::SplineQuantiles& r) {
    return (r.quantiles * wq).sum() + r.mean.sum() * 0.7 - r.cvar.sum() * 0.2 + (r.y * wk).sum() +
           (r.d * wk).sum() - (r.x * wk).sum();
  };
  objective(six).backward();
  objective(one).backward();
  Tensor cat = torch::cat({in.wl.grad(), in.hl.grad(), in.dl.grad(), in.a.grad().unsqueeze(-1),
                           in.b.grad().unsqueeze(-1)},
                          -1);
  EXPECT_LT((packed.grad() - cat).abs().max().item<double>(), 1e-13);
  EXPECT_LT((tau2.grad() - tau.grad()).abs().max().item<double>(), 1e-13);
  // The graph has one spline node whose first input is params itself: no slicing nodes.
  ASSERT_TRUE(one.quantiles.grad_fn());
  EXPECT_EQ(one.quantiles.grad_fn()->name(), "SplineFunctionBackward");
  EXPECT_EQ(one.quantiles.grad_fn()->next_edges()[0].function.get(),
            torch::autograd::impl::gradient_edge(packed).function.get());

  // Asked for the quantiles alone: nothing else is computed.
  sd::SplineQuery bare;
  bare.mean = false;
  bare.slopes = false;
  bare.knots = false;
  auto q = sd::spline_quantiles_packed(packed, tau2, {}, bare);
  EXPECT_TRUE(torch::equal(bit_patterns(q.quantiles), bit_patterns(one.quantiles)));
  EXPECT_FALSE(q.slopes.defined());
  EXPECT_FALSE(q.mean.defined());
  EXPECT_FALSE(q.cvar.defined());
  EXPECT_FALSE(q.x.defined() || q.y.defined() || q.d.defined());
  // A gradient that reaches one row only leaves every other row's gradient exactly 0.
  packed.mutable_grad().reset();
  q.quantiles.index({1, 0}).sum().backward();
  Tensor g = packed.grad();
  EXPECT_GT(g[1][0].abs().sum().item<double>(), 0.0);
  EXPECT_EQ(g.abs().sum().item<double>(), g[1][0].abs().sum().item<double>());
}

// Without a gradient (target and acting passes) the same numbers come out, with no graph.
TEST(Spline, NoGradPathGivesTheSameValues) {
  torch::manual_seed(22);
  auto in = random_inputs({4, 2}, 8, torch::kFloat32);
  Tensor p = torch::cat({in.wl, in.hl, in.dl, in.a.unsqueeze(-1), in.b.unsqueeze(-1)}, -1);
  Tensor tau = (torch::arange(8, torch::kFloat32) + 0.5) / 8;
  auto with = sd::spline_quantiles_packed(p.clone().requires_grad_(), tau, {}, {true, 0.2});
  torch::NoGradGuard ng;
  auto without = sd::spline_quantiles_packed(p, tau, {}, {true, 0.2});
  EXPECT_FALSE(without.quantiles.requires_grad());
  EXPECT_TRUE(with.quantiles.requires_grad());
  EXPECT_TRUE(torch::equal(bit_patterns(with.quantiles), bit_patterns(without.quantiles)));
  EXPECT_TRUE(torch::equal(bit_patterns(with.mean), bit_patterns(without.mean)));
  EXPECT_TRUE(torch::equal(bit_patterns(with.cvar), bit_patterns(without.cvar)));
  // Unsorted shared fractions (no merge walk) give the same values, permuted.
  Tensor perm = torch::tensor({5, 0, 7, 2, 3, 6, 1, 4}, torch::kLong);
  auto shuffled = sd::spline_quantiles_packed(p, tau.index_select(0, perm), {}, {false, {}});
  EXPECT_TRUE(torch::equal(bit_patterns(shuffled.quantiles), bit_patterns(without.quantiles.index_select(-1, perm))));
}

// The mean's closed form switches to a series for |c / g| < 1e-2 (c = d_k + d_{k+1} - 2 g).
// Equal bins (g = 1) with d around 1 put both bins on either side of the switch; the mean
// must match a fine midpoint rule to 1e-10 on both sides, and its gradient must match
// finite differences there too.
TEST(Spline, MeanSeriesAndClosedFormAgreeAroundTheSwitch) {
  const int64_t n = 200000;
  Tensor mid = (torch::arange(n, torch::kFloat64) + 0.5) / n;
  int series = 0, closed = 0;
  for (double dz : {0.0, 1e-9, 0.004, -0.004, 0.00999, 0.01001, -0.00999, -0.01001, 0.05, -0.3}) {
    // K = 2, equal widths and heights: g = 1 in both bins; d_0 = d_2 = 1 and d_1 = 1 + dz
    // (min_derivative 0): c = dz in both bins.
    sd::SplineOptions o;
    o.min_derivative = 0.0;
    o.boundary_derivative = 1.0;
    const double v = std::log(std::expm1(1.0 + dz));  // softplus(v) = 1 + dz
    Tensor p = torch::tensor({0.0, 0.0, 0.0, 0.0, v, 0.3, -1.0}, torch::kFloat64).requires_grad_();
    auto r = sd::spline_quantiles_packed(p, mid, o, {true, {}});
    const double riemann = r.quantiles.mean().item<double>();
    EXPECT_NEAR(r.mean.item<double>(), riemann, 1e-10) << "dz " << dz;
    (std::abs(dz) < 1e-2 ? series : closed) += 1;
    r.mean.backward();
    Tensor analytic = p.grad().clone();
    torch::NoGradGuard ng;
    Tensor flat = p.detach().clone();
    auto f = [&] {
      return sd::spline_quantiles_packed(flat, mid.narrow(0, 0, 0), o, {true, {}})
          .mean.item<double>();
    };
    Tensor numeric = finite_difference(f, flat, 1e-6);
    EXPECT_LT((analytic - numeric).abs().max().item<double>(), 1e-7)
        << "dz " << dz << "\nanalytic " << analytic << "\nnumeric " << numeric;
  }
  EXPECT_GT(series, 2);
  EXPECT_GT(closed, 2);
}

TEST(Spline, PackedInvalidInputsRaiseNamingTheArgument) {
  auto d = torch::kFloat64;
  Tensor tau = torch::rand({5}, d);
  auto expect_error = [](const std::function<void()>& f, const std::string& want) {
    try {
      f();
      ADD_FAILURE() << "no error, expected '" << want << "'";
    } catch (const c10::Error& e) {
      EXPECT_NE(std::string(e.what()).find(want), std::string::npos) << e.what_without_backtrace();
    }
  };
  expect_error([&] { sd::spline_quantiles_packed(torch::zeros({2, 5}, d), tau); }, "params");
  expect_error([&] { sd::spline_quantiles_packed(torch::zeros({2, 1}, d), tau); }, "3K+1");
  expect_error([&] { sd::spline_quantiles_packed(torch::zeros({}, d), tau); }, "params");
  expect_error(
      [&] {
        sd::spline_quantiles_packed(torch::zeros({2, 7}, torch::kInt64), tau);
      },
      "float32 or float64");
  expect_error(
      [&] {
        sd::spline_quantiles_packed(torch::zeros({2, 7}, d), tau.to(torch::kFloat32));
      },
      "tau");
  expect_error(
      [&] {
        sd::spline_quantiles_packed(torch::zeros({2, 7}, d), torch::tensor({1.5}, d));
      },
      "tau must lie in [0, 1]");
  for (int64_t col = 0; col < 7; ++col) {
    Tensor p = torch::zeros({3, 7}, d);
    p[2][col] = std::nan("");
    const char* what[] = {"width logit 0",      "width logit 1", "height logit 0", "height logit 1",
                          "derivative logit 0", "log_scale",     "shift"};
    expect_error([&] { sd::spline_quantiles_packed(p, tau); },
                 std::string("params must be finite, found nan at flat index ") +
                     std::to_string(14 + col) + " (" + what[col] + " of row 2)");
  }
  Tensor inf = torch::zeros({2, 7}, d);
  inf[0][3] = INFINITY;
  expect_error([&] { sd::spline_quantiles_packed(inf.requires_grad_(), tau); },
               "params must be finite");
}
// The bounded map: the range q(1) - q(0) is R / (1 + (R - 1) exp(-alpha)), so it is 1 at
// alpha = 0 (as exp's), exp(alpha) R / (R - 1) to within 2 % while exp(alpha) is below R / 100, in (0, R)
// for every alpha however large (where exp(alpha) overflows), and the spline is the exp-map
// spline at log of that range.
TEST(Spline, BoundedScaleStaysWithinItsMaximumForAnyLogits) {
  torch::manual_seed(13);
  const int64_t K = 6;
  const double R = 100.0;
  sd::SplineOptions bounded;
  bounded.scale_map = sd::ScaleMap::Bounded;
  bounded.max_range = R;
  auto in = random_inputs({7}, K, torch::kFloat64);
  in.a = torch::tensor({-800.0, -4.0, -0.5, 0.0, 2.0, 30.0, 800.0}, torch::kFloat64);
  Tensor tau = torch::rand({7, 9}, torch::kFloat64);
  auto r = eval(in, tau, bounded, 0.3);
  const Tensor range = r.y.select(-1, K) - r.y.select(-1, 0);
  const Tensor want = R / (1.0 + (R - 1.0) * torch::exp(-in.a));
  EXPECT_TRUE(torch::allclose(range, want, 1e-12, 1e-12)) << range << want;
  EXPECT_NEAR(range[3].item<double>(), 1.0, 1e-12);
  EXPECT_NEAR(range[1].item<double>() / (std::exp(-4.0) * R / (R - 1)), 1.0, 2e-2);
  EXPECT_TRUE((range >= 0).all().item<bool>() && (range <= R).all().item<bool>()) << range;
  EXPECT_TRUE(torch::isfinite(r.quantiles).all().item<bool>() && torch::isfinite(r.mean).all().item<bool>());
  EXPECT_NEAR(range[6].item<double>(), R, 1e-9);
  // Away from the saturation, the same function as exp's at log(range).
  auto rows = [](const Tensor& t) { return t.narrow(0, 1, 5); };
  const Inputs ex{rows(in.wl), rows(in.hl), rows(in.dl), torch::log(rows(want)), rows(in.b)};
  const auto e = eval(ex, rows(tau), {}, 0.3);
  EXPECT_TRUE(torch::allclose(rows(r.quantiles), e.quantiles, 1e-12, 1e-10));
  EXPECT_TRUE(torch::allclose(rows(r.mean), e.mean, 1e-12, 1e-10));
  EXPECT_TRUE(torch::allclose(rows(r.cvar), e.cvar, 1e-12, 1e-10));
  // Random logits of every size: every quantile within [beta, beta + R], in float32 too.
  for (auto dt : {torch::kFloat64, torch::kFloat32}) {
    Tensor params = torch::randn({256, 3 * K + 1}, dt) * 30.0;
    auto q = sd::spline_quantiles_packed(params, torch::rand({256, 5}, dt), bounded);
    const Tensor beta = params.select(-1, 3 * K).unsqueeze(-1).to(torch::kFloat64);
    const Tensor spread = q.quantiles.to(torch::kFloat64) - beta;
    const double slack = dt == torch::kFloat32 ? 1e-4 * R + 1e-3 : 1e-9;
    EXPECT_GE(spread.min().item<double>(), -slack);
    EXPECT_LE(spread.max().item<double>(), R + slack);
  }
  // The range's gradient with respect to alpha is range (1 - range / R): 0 at saturation,
  // finite everywhere.
  Inputs big = in;
  big.a = in.a.clone().requires_grad_(true);
  auto b = eval(big, tau, bounded);
  (b.y.select(-1, K) - b.y.select(-1, 0)).sum().backward();
  const Tensor g = big.a.grad();
  EXPECT_TRUE(torch::isfinite(g).all().item<bool>()) << g;
  EXPECT_TRUE(torch::allclose(g, want * (1.0 - want / R), 1e-9, 1e-12)) << g;
  // Invalid maxima are refused by name.
  for (double bad : std::vector<double>{0.0, 1.0, -5.0, std::nan(""), INFINITY}) {
    sd::SplineOptions o = bounded;
    o.max_range = bad;
    try {
      eval(in, tau, o);
      ADD_FAILURE() << "max_range " << bad << " accepted";
    } catch (const c10::Error& e) {
      EXPECT_NE(std::string(e.what()).find("max_range"), std::string::npos) << e.what();
    }
  }
}

// The forward kernel runs rows in groups of four (sd::detail::set_spline_lanes). Every
// output and gradient must have the bits of the kernel that runs one row at a time: both
// dtypes; fractions shared and ascending, shared in any order, per row, and on the knots
// themselves (and 0 and 1); with and without the mean; the other option settings; K from 1
// up; row counts that leave rows outside the groups; upstream gradients with zeros; and
// rows on both sides of the mean's series switch (the switch test's construction).
TEST(Spline, FourRowGroupsGiveTheBitsOfOneRowAtATime) {
  struct Out {
    Tensor q, mean, gp, gt;
  };
  auto run = [](const Tensor& params, const Tensor& tau, const sd::SplineOptions& o, bool mean, bool lanes) {
    sd::detail::set_spline_lanes(lanes);
    Tensor p = params.detach().clone().requires_grad_();
    Tensor t = tau.detach().clone().requires_grad_();
    sd::SplineQuery query;
    query.mean = mean;
    query.slopes = false;
    query.knots = false;
    auto r = sd::spline_quantiles_packed(p, t, o, query);
    // Upstream gradients with zeros in them (the backward skips those queries and rows).
    torch::manual_seed(3);
    Tensor w = torch::randn(r.quantiles.sizes(), r.quantiles.options()) * (torch::rand(r.quantiles.sizes()) > 0.3);
    Tensor loss = (r.quantiles * w).sum();
    if (mean) {
      Tensor wm = torch::randn(r.mean.sizes(), r.mean.options()) * (torch::rand(r.mean.sizes()) > 0.3);
      loss = loss + (r.mean * wm).sum();
    }
    loss.backward();
    sd::detail::set_spline_lanes(true);
    return Out{r.quantiles.detach(), mean ? r.mean.detach() : Tensor(), p.grad(), t.grad()};
  };
  auto bits = bit_patterns;  // bit for bit
  auto same = [&](const Out& a, const Out& b) {
    return torch::equal(bits(a.q), bits(b.q)) && (!a.mean.defined() || torch::equal(bits(a.mean), bits(b.mean))) &&
           torch::equal(bits(a.gp), bits(b.gp)) && torch::equal(bits(a.gt), bits(b.gt));
  };
  std::vector<sd::SplineOptions> options(4);
  options[1].scale_map = sd::ScaleMap::Softplus;
  options[1].derivative_scale = sd::DerivativeScale::Absolute;
  options[2].min_derivative = 0.0;
  options[2].boundary_derivative = 1.0;
  options[3].scale_map = sd::ScaleMap::Bounded;
  options[3].max_range = 7.0;
  int cases = 0;
  torch::manual_seed(21);
  for (int64_t K : {1, 2, 3, 4, 5, 8, 9, 16, 33}) {
    for (auto dt : {torch::kFloat32, torch::kFloat64}) {
      for (int tk = 0; tk < 4; ++tk) {
        for (size_t oi = 0; oi < options.size(); ++oi) {
          const int64_t M = (K + tk) % 3 == 0 ? 4 : 13, N = std::vector<int64_t>{1, 8, 13}[(K + oi) % 3];
          Tensor params = torch::randn({M, 3 * K + 1}, dt) * 2.5;
          Tensor tau;
          if (tk == 0) tau = (torch::arange(N, dt) + 0.5) / static_cast<double>(N);
          if (tk == 1) tau = torch::rand({N}, dt);
          if (tk == 2) tau = torch::rand({M, N}, dt);
          if (tk == 3) {  // row 0's knots (from the one-row kernel, which gives them) and the ends
            sd::SplineQuery kq;
            kq.knots = true;
            tau = torch::cat({sd::spline_quantiles_packed(params, torch::rand({1}, dt), options[oi], kq).x[0],
                              torch::tensor({0.0, 1.0, 1.0}, dt)});
          }
          for (bool mean : {false, true}) {
            const Out on = run(params, tau, options[oi], mean, true), off = run(params, tau, options[oi], mean, false);
            EXPECT_TRUE(same(on, off)) << "K " << K << " dtype " << dt << " tau kind " << tk << " options " << oi
                                       << " mean " << mean;
            ++cases;
          }
        }
      }
    }
  }
  // Rows near the mean's series switch, with bin slopes g_k != 1: K = 3 bins of slopes g_k
  // (read off the knots at alpha = beta = 0), the boundary derivative b = g_0 + g_2 - g_1 and
  // the inner derivatives d_1 = 2 g_0 - b + dz_1, d_2 = 2 g_2 - b + dz_2 (min_derivative 0),
  // so that c_k = d_k + d_{k+1} - 2 g_k is dz_1, dz_1 + dz_2 and dz_2.
  const std::vector<double> wl = {0.0, 0.1, -0.1}, hl = {0.05, -0.05, 0.1};
  sd::SplineQuery kq;
  kq.knots = true;
  sd::SplineOptions so = options[2];
  Tensor shape = torch::tensor({wl[0], wl[1], wl[2], hl[0], hl[1], hl[2], 0.0, 0.0, 0.0, 0.0}, torch::kFloat64);
  const auto knots = sd::spline_quantiles_packed(shape, torch::rand({1}, torch::kFloat64), so, kq);
  std::vector<double> g(3);
  for (int k = 0; k < 3; ++k) {
    g[k] = (knots.y[k + 1] - knots.y[k]).item<double>() / (knots.x[k + 1] - knots.x[k]).item<double>();
  }
  so.boundary_derivative = g[0] + g[2] - g[1];
  ASSERT_GT(so.boundary_derivative, 0.0);
  std::vector<Tensor> rows;
  int series = 0;
  const std::vector<double> dzs = {0.0, 1e-9, 0.004, -0.004, 0.00999, 0.01001, -0.00999, -0.01001, 0.05, -0.3, 0.2};
  for (size_t i = 0; i < dzs.size(); ++i) {
    const double dz1 = dzs[i], dz2 = dzs[(i + 3) % dzs.size()];
    const double d1 = 2 * g[0] - so.boundary_derivative + dz1, d2 = 2 * g[2] - so.boundary_derivative + dz2;
    ASSERT_GT(d1, 0.0);
    ASSERT_GT(d2, 0.0);
    series += (std::abs(dz1) < 1e-2 * g[0]) + (std::abs(dz2) < 1e-2 * g[2]);
    rows.push_back(torch::tensor({wl[0], wl[1], wl[2], hl[0], hl[1], hl[2], std::log(std::expm1(d1)),
                                  std::log(std::expm1(d2)), 0.3, -1.0},
                                 torch::kFloat64));
  }
  EXPECT_GT(series, 6);
  const Tensor series_rows = torch::stack(rows);
  const Tensor mid = (torch::arange(7, torch::kFloat64) + 0.5) / 7.0;
  EXPECT_TRUE(same(run(series_rows, mid, so, true, true), run(series_rows, mid, so, true, false)));
  EXPECT_EQ(cases, 9 * 2 * 4 * 4 * 2);
}

// The reference (LibTorch operations, autograd) and the fast kernel compute the same spline:
// every output and every input's gradient agree to float64 rounding (relative 1e-9 of the
// largest entry) for random logits of every size, K from 1 up, fractions shared, per row and
// on the knots, every option, the mean, the CVaR (a level inside a bin, on a knot, and 1),
// and in float32 to float32 rounding.
TEST(Spline, ReferenceAgreesWithTheFastKernel) {
  using splinerl::Kernels;
  auto run = [](Kernels k, const Tensor& params, const Tensor& tau, const sd::SplineOptions& o, double cvar) {
    splinerl::KernelsScope scope(k);
    Tensor p = params.detach().clone().requires_grad_();
    Tensor t = tau.detach().clone().requires_grad_();
    sd::SplineQuery q;
    q.cvar_alpha = cvar;
    auto r = sd::spline_quantiles_packed(p, t, o, q);
    torch::manual_seed(5);
    Tensor loss = (r.quantiles * torch::randn(r.quantiles.sizes(), r.quantiles.options())).sum() + 1.7 * r.mean.sum() +
                  0.3 * r.cvar.sum() + (r.y * torch::randn(r.y.sizes(), r.y.options())).sum() +
                  (r.d * torch::randn(r.d.sizes(), r.d.options())).sum() +
                  (r.x * torch::randn(r.x.sizes(), r.x.options())).sum();
    loss.backward();
    return std::vector<Tensor>{r.quantiles.detach(), r.slopes, r.mean.detach(), r.cvar.detach(), r.x.detach(),
                               r.y.detach(), r.d.detach(), p.grad(), t.grad()};
  };
  const char* names[] = {"quantiles", "slopes", "mean", "cvar", "x", "y", "d", "grad params", "grad tau"};
  std::vector<sd::SplineOptions> options(5);
  options[1].scale_map = sd::ScaleMap::Softplus;
  options[2].scale_map = sd::ScaleMap::Bounded;
  options[2].max_range = 30.0;
  options[3].derivative_scale = sd::DerivativeScale::Absolute;
  options[4].min_derivative = 0.0;
  options[4].boundary_derivative = 1.0;
  torch::manual_seed(31);
  int cases = 0;
  for (int64_t K : {1, 2, 3, 8, 17}) {
    for (size_t oi = 0; oi < options.size(); ++oi) {
      for (int tk = 0; tk < 3; ++tk) {
        for (auto dt : {torch::kFloat64, torch::kFloat32}) {
          const int64_t M = 6, N = 7;  // a batch of [2, 3] rows
          Tensor params = torch::randn({2, 3, 3 * K + 1}, torch::kFloat64) * 2.5;
          Tensor tau = tk == 0 ? torch::rand({N}, torch::kFloat64) : torch::rand({2, 3, N}, torch::kFloat64);
          if (tk == 2) tau = torch::cat({torch::tensor({0.0, 1.0}, torch::kFloat64), tau.reshape({M, N}).select(0, 0)});
          params = params.to(dt);
          tau = tau.to(dt);
          for (double cvar : {0.37, 1.0}) {
            const auto fast = run(Kernels::Fast, params, tau, options[oi], cvar);
            const auto ref = run(Kernels::Reference, params, tau, options[oi], cvar);
            const double tol = dt == torch::kFloat64 ? 1e-9 : 2e-5;
            for (size_t i = 0; i < fast.size(); ++i) {
              const Tensor a = fast[i].to(torch::kFloat64), b = ref[i].to(torch::kFloat64);
              ASSERT_EQ(a.sizes(), b.sizes()) << names[i];
              const double scale = std::max(1.0, a.abs().max().item<double>());
              EXPECT_LT((a - b).abs().max().item<double>(), tol * scale)
                  << names[i] << ": K " << K << " options " << oi << " tau kind " << tk << " dtype " << dt << " cvar "
                  << cvar;
            }
            ++cases;
          }
        }
      }
    }
  }
  EXPECT_EQ(cases, 5 * 5 * 3 * 2 * 2);
  // Non-finite inputs are refused by the reference as by the kernel, naming the entry.
  splinerl::KernelsScope scope(Kernels::Reference);
  Tensor bad = torch::zeros({2, 7}, torch::kFloat64);
  bad[1][5] = std::nan("");
  try {
    sd::spline_quantiles_packed(bad, torch::tensor({0.5}, torch::kFloat64));
    ADD_FAILURE() << "a NaN parameter was accepted";
  } catch (const c10::Error& e) {
    EXPECT_NE(std::string(e.what()).find("log_scale of row 1"), std::string::npos) << e.what();
  }
}
