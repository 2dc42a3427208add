// SPL-DQN (Section 3.2, Figure 1): the Knots Logit Network maps features to
// |A| x (3K - 1) logits (K widths, K heights, K - 1 inner derivatives), the Bin Scale
// Network to |A| x 2 values (alpha, beta); Eq. 12-13 and Eq. 11 make them a monotonic
// spline quantile function. Trained at uniformly fixed fractions (Eq. 14-17), or random
// ones (SPL-rnd, Appendix C); the mean used for acting is the exact integral, or with
// head.mean = "quantiles" the average at the N uniform midpoints (Eq. 14's Z_q).
//
// Both networks are linear maps of the same features, so they are one nn::Linear here
// ("out", F -> |A| (3K + 1)) whose output, viewed as [B, |A|, 3K + 1], is exactly the packed
// layout spline_quantiles_packed takes: one matrix product, one graph node for the spline,
// one gradient tensor. It is initialized with the values the two separate layers would
// have had (the knots layer drawn first, then the scale layer), so a seed gives the same
// initial network and the same RNG stream as the two-layer form.
#include <ATen/CPUGeneratorImpl.h>

#include <algorithm>
#include <cmath>
#include <mutex>
#include <optional>
#include <sstream>
#include <stdexcept>

#include "splinerl/heads/spl.h"
#include "splinerl/losses/losses.h"

namespace splinerl::heads {
namespace {

namespace sd = splinerl::distributions;

class SplHead : public HeadImpl, public SplineView {
 public:
  SplHead(const HeadConfig& c, int64_t f, int64_t a) : HeadImpl(c, f, a), regime_(resolve_fractions(c)) {
    const int64_t K = c.num_bins, P = 3 * K + 1;
    at::Generator gen = at::detail::getDefaultCPUGenerator();  // a handle on the global one
    torch::Tensor rng_state;
    {
      std::lock_guard<std::mutex> lock(gen.mutex());
      rng_state = gen.get_state();
    }
    out_ = register_module("out", torch::nn::Linear(f, a * P));
    {
      std::lock_guard<std::mutex> lock(gen.mutex());
      gen.set_state(rng_state);
    }
    // Knots Logit Network, then Bin Scale Network, as they were drawn when separate.
    torch::nn::Linear knots(f, a * (3 * K - 1)), scale(f, a * 2);
    torch::NoGradGuard no_grad;
    torch::Tensor w = out_->weight.view({a, P, f}), b = out_->bias.view({a, P});
    w.narrow(1, 0, 3 * K - 1).copy_(knots->weight.view({a, 3 * K - 1, f}));
    w.narrow(1, 3 * K - 1, 2).copy_(scale->weight.view({a, 2, f}));
    b.narrow(1, 0, 3 * K - 1).copy_(knots->bias.view({a, 3 * K - 1}));
    b.narrow(1, 3 * K - 1, 2).copy_(scale->bias.view({a, 2}));
    if (c.options_of<SplOptions>().alpha_lr_scale != 1.0) {
      // head.alpha_lr_scale = g: the raw output a = alpha / g starts at the paper's alpha / g.
      const double g = c.options_of<SplOptions>().alpha_lr_scale;
      w.narrow(1, 3 * K - 1, 1).div_(g);
      b.narrow(1, 3 * K - 1, 1).div_(g);
      alpha_gain_ = torch::ones({P});
      alpha_gain_[P - 2] = g;
    }
    query_.mean = false;
    query_.slopes = false;
    query_.knots = false;
  }
  torch::Tensor spline_parameters(const torch::Tensor& x) override {
    const int64_t K = config_.num_bins;
    torch::Tensor v = out_->forward(x).view({x.size(0), num_actions_, 3 * K + 1});
    return alpha_gain_.defined() ? v * alpha_gain_.to(v.scalar_type()) : v;
  }
  const distributions::SplineOptions& spline_options() const override { return opts().spline; }
  // With `diagnostics`, also writes alpha_mean, alpha_max and beta_mean of the batch into it.
  // With `cvar`, also the lower-tail CVaR at that level (closed form, spline.h).
  sd::SplineQuantiles evaluate(const torch::Tensor& x, torch::Tensor tau, bool mean,
                               std::vector<double>* diagnostics = nullptr, std::optional<double> cvar = {}) {
    return evaluate_outputs(out_->forward(x), std::move(tau), mean, diagnostics, cvar, 1);
  }
  // The same from the packed parameters `out` [B, |A| (3K + 1)] (out_'s output).
  sd::SplineQuantiles evaluate_outputs(const torch::Tensor& out, torch::Tensor tau, bool mean,
                                       std::vector<double>* diagnostics, std::optional<double> cvar, int64_t groups) {
    const int64_t B = out.size(0), A = num_actions_, K = config_.num_bins;
    torch::Tensor v = out.view({B, A, 3 * K + 1});
    if (alpha_gain_.defined()) v = v * alpha_gain_.to(v.scalar_type());  // alpha = g a
    if (diagnostics) *diagnostics = grouped_diagnostics(v, groups, scale_and_shift);
    sd::SplineQuery q = query_;
    q.mean = mean;
    q.cvar_alpha = cvar;
    if (opts().float64) {
      v = v.to(torch::kDouble);
      tau = tau.to(torch::kDouble);
    }
    if (opts().shift != "mean") return sd::spline_quantiles_packed(v, tau, opts().spline, q);
    // head.shift = "mean": the spline with shift 0, then moved so that its mean is beta.
    const int64_t P = 3 * K + 1;
    torch::Tensor beta = v.narrow(-1, P - 1, 1);                                   // [B, A, 1]
    torch::Tensor v0 = torch::cat({v.narrow(-1, 0, P - 1), torch::zeros_like(beta)}, -1);
    q.mean = true;
    sd::SplineQuantiles s = sd::spline_quantiles_packed(v0, tau, opts().spline, q);
    torch::Tensor offset = beta - s.mean.unsqueeze(-1);                             // [B, A, 1]
    s.quantiles = s.quantiles + offset;
    s.mean = beta.squeeze(-1);
    if (s.cvar.defined()) s.cvar = s.cvar + offset.squeeze(-1);
    if (s.y.defined()) s.y = s.y + offset;
    return s;
  }
  std::vector<StatSpec> diagnostic_specs() const override {
    return {{"alpha_mean", Reduce::Mean, "mean log-range alpha (Eq. 13: the range is exp(alpha))"},
            {"alpha_max", Reduce::Max, "largest alpha of the batch"},
            {"beta_mean", Reduce::Mean, "mean shift beta: q(0) (Eq. 13), or the mean with head.shift = mean"}};
  }
  // alpha_mean, alpha_max, beta_mean over the rows of packed parameters v [B, A, 3K + 1].
  // In double; a contiguous float32 v is read as it is (each element widened exactly), without
  // the copy a conversion to double would make (issue 19).
  static std::vector<double> scale_and_shift(const torch::Tensor& v) {
    const torch::Tensor d = v.detach();
    if (d.scalar_type() == torch::kFloat32 && d.device().is_cpu() && d.is_contiguous()) {
      return scale_and_shift_of(d.data_ptr<float>(), d.numel() / d.size(-1), d.size(-1));
    }
    const torch::Tensor c = d.to(torch::kDouble).contiguous();
    return scale_and_shift_of(c.data_ptr<double>(), c.numel() / c.size(-1), c.size(-1));
  }
  template <typename T>
  static std::vector<double> scale_and_shift_of(const T* p, int64_t rows, int64_t P) {
    double a_sum = 0.0, a_max = -INFINITY, b_sum = 0.0;
    for (int64_t i = 0; i < rows; ++i) {
      const double a = static_cast<double>(p[i * P + P - 2]);
      a_sum += a;
      a_max = std::max(a_max, a);
      b_sum += static_cast<double>(p[i * P + P - 1]);
    }
    return {a_sum / rows, a_max, b_sum / rows};
  }
  // The fixed midpoints (2i + 1) / 2N, made once per dtype (read only: nobody writes
  // into them).
  void make_midpoints(const torch::Tensor& x) {
    if (!uniform_.defined() || uniform_.scalar_type() != x.scalar_type()) {
      uniform_ = training_taus(Fractions::Uniform, 1, config_.num_quantiles, x.options());
      uniform_query_ = uniform_.squeeze(0);
    }
  }
  ReturnSamples forward(const torch::Tensor& x, Pass pass) override {
    if (regime_ == Fractions::Uniform) return from_outputs({out_->forward(x)}, pass, 1);
    ReturnSamples r;
    torch::Tensor query;
    // head.mean = "quantiles": the mean of Eq. 14's Z_q, the average at the midpoints.
    const bool midpoint_mean = config_.mean == "quantiles";
    if (pass == Pass::Act) {
      if (midpoint_mean) make_midpoints(x);
      query = midpoint_mean ? uniform_query_ : torch::empty({0}, x.options());
    } else if (regime_ == Fractions::Uniform) {
      make_midpoints(x);
      r.taus = uniform_;
      query = uniform_query_;  // [N]
    } else {
      r.taus = training_taus(regime_, x.size(0), config_.num_quantiles, x.options(), generator_);
      query = r.taus.unsqueeze(1);  // [B, 1, N]
    }
    auto s = evaluate(x, query, pass != Pass::Train && !midpoint_mean,
                      pass == Pass::Train ? &r.diagnostics : nullptr);
    if (pass != Pass::Act) r.values = s.quantiles;
    if (pass != Pass::Train) {
      if (!midpoint_mean) {
        r.mean = s.mean;
      } else if (pass == Pass::Act || regime_ == Fractions::Uniform) {
        r.mean = losses::mean_last_dim(s.quantiles);
      } else {
        make_midpoints(x);  // random training fractions: the midpoints separately
        r.mean = losses::mean_last_dim(evaluate(x, uniform_query_, false).quantiles);
      }
    }
    return r;
  }
  // Row-wise at uniform fractions only: random ones are drawn per pass.
  std::vector<torch::nn::Linear> output_layers() const override {
    if (regime_ != Fractions::Uniform) return {};
    return {out_};
  }
  // forward's Uniform cases, from out_'s output.
  ReturnSamples from_outputs(const std::vector<torch::Tensor>& o, Pass pass, int64_t groups) override {
    TORCH_CHECK(regime_ == Fractions::Uniform, "spl: from_outputs needs uniform fractions");
    const torch::Tensor& out = o[0];
    ReturnSamples r;
    const bool midpoint_mean = config_.mean == "quantiles";
    torch::Tensor query;
    if (pass == Pass::Act) {
      if (midpoint_mean) make_midpoints(out);
      query = midpoint_mean ? uniform_query_ : torch::empty({0}, out.options());
    } else {
      make_midpoints(out);
      r.taus = uniform_;
      query = uniform_query_;  // [N]
    }
    auto s = evaluate_outputs(out, query, pass != Pass::Train && !midpoint_mean,
                              pass == Pass::Train ? &r.diagnostics : nullptr, {}, groups);
    if (pass != Pass::Act) r.values = s.quantiles;
    if (pass != Pass::Train) r.mean = midpoint_mean ? losses::mean_last_dim(s.quantiles) : s.mean;
    return r;
  }
  torch::Tensor quantile_function(const torch::Tensor& x, const torch::Tensor& taus) override {
    return evaluate(x, taus, false).quantiles;
  }
  // CVaR exactly from the spline (every whole bin in closed form, the cut bin by
  // Gauss-Legendre); Wang's measure by the default midpoint rule.
  torch::Tensor risk_value(const torch::Tensor& x, const RiskMeasure& risk) override {
    if (risk.kind != RiskMeasure::Kind::Cvar) return HeadImpl::risk_value(x, risk);
    return evaluate(x, torch::empty({0}, x.options()), false, nullptr, risk.level).cvar;
  }

 private:
  const SplOptions& opts() const { return config_.options_of<SplOptions>(); }
  Fractions regime_;
  torch::nn::Linear out_{nullptr};
  torch::Tensor alpha_gain_;  // head.alpha_lr_scale != 1: [3K + 1] ones with g at alpha's place
  sd::SplineQuery query_;
  torch::Tensor uniform_, uniform_query_;
};

}  // namespace
static const char* scale_map_name(sd::ScaleMap m) {
  return m == sd::ScaleMap::Softplus ? "softplus" : m == sd::ScaleMap::Bounded ? "bounded" : "exp";
}

const HeadKind& spl_head_kind() {
  static const HeadKind k = [] {
    HeadKind h;
    h.name = "spl";
    h.summary = "SPL-DQN: a monotonic rational-quadratic spline quantile function, Eq. 10-13";
    h.any_fractions = true;
    h.row_wise = true;  // at uniform fractions
    h.exact_mean = true;
    h.midpoint_mean = true;
    using O = SplOptions;
    h.keys = {
        number_key<O>("min_bin_width", "smallest normalized bin width (widths m + (1 - K m) softmax)", 0, 1,
                      [](O& o) -> double& { return o.spline.min_bin_width; }, true, true),
        number_key<O>("min_bin_height", "smallest normalized bin height", 0, 1,
                      [](O& o) -> double& { return o.spline.min_bin_height; }, true, true),
        number_key<O>("min_derivative", "added to softplus of the inner derivative logits", 0, 1e6,
                      [](O& o) -> double& { return o.spline.min_derivative; }),
        number_key<O>("boundary_derivative", "the fixed end slopes d_0 = d_K (Section 3.1)", 0, 1e6,
                      [](O& o) -> double& { return o.spline.boundary_derivative; }, true),
        integer_key<O>("quadrature_order", "Gauss-Legendre nodes for the bin a CVaR level cuts", 1, 64,
                       [](O& o) -> int& { return o.spline.quadrature_order; }),
        string_key<O>(
            "scale_map", "alpha -> the range: exp (Eq. 13), softplus, or bounded (R sigmoid(alpha - log(R - 1)))",
            {"exp", "softplus", "bounded"}, [](const O& o) { return scale_map_name(o.spline.scale_map); },
            [](O& o, const std::string& v) {
              o.spline.scale_map = v == "softplus" ? sd::ScaleMap::Softplus : v == "bounded" ? sd::ScaleMap::Bounded
                                                                                              : sd::ScaleMap::Exp;
            }),
        number_key<O>("max_range", "the bounded map's largest range R; 0: the task's value bound", 0, 1e12,
                      [](O& o) -> double& { return o.spline.max_range; }),
        string_key<O>(
            "derivative_scale", "what the derivative logits are derivatives of: range (the unit square's) or absolute",
            {"range", "absolute"},
            [](const O& o) { return o.spline.derivative_scale == sd::DerivativeScale::Absolute ? "absolute" : "range"; },
            [](O& o, const std::string& v) {
              o.spline.derivative_scale = v == "absolute" ? sd::DerivativeScale::Absolute : sd::DerivativeScale::Range;
            }),
        boolean_key<O>("float64", "the spline's outputs and the loss in float64", [](O& o) -> bool& { return o.float64; }),
        string_key<O>("shift", "beta: start (q(0), Eq. 13) or mean", {"start", "mean"},
                      [](const O& o) { return o.shift; }, [](O& o, const std::string& v) { o.shift = v; }),
        number_key<O>("alpha_lr_scale", "alpha's learning rate relative to the network's (1: the paper's)", 0, 1,
                      [](O& o) -> double& { return o.alpha_lr_scale; }, true),
    };
    h.defaults = [] { return std::make_shared<SplOptions>(); };
    h.validate = [](const HeadConfig& c) {
      const SplOptions& o = c.options_of<SplOptions>();
      if (o.spline.min_bin_width * c.num_bins >= 1) {
        throw std::invalid_argument("head.min_bin_width * head.num_bins must be < 1");
      }
      if (o.spline.min_bin_height * c.num_bins >= 1) {
        throw std::invalid_argument("head.min_bin_height * head.num_bins must be < 1");
      }
      if (o.spline.max_range != 0 && o.spline.scale_map != sd::ScaleMap::Bounded) {
        throw std::invalid_argument(std::string("head.max_range is used only with head.scale_map = \"bounded\" "
                                                "(head.scale_map = \"") + scale_map_name(o.spline.scale_map) + "\")");
      }
      if (o.spline.scale_map == sd::ScaleMap::Bounded && o.spline.max_range != 0 && !(o.spline.max_range > 1)) {
        std::ostringstream m;
        m << "head.max_range must be > 1 (the largest range q(1) - q(0), in units of the return), or 0 to take it "
             "from the task's value bounds; got "
          << o.spline.max_range;
        throw std::invalid_argument(m.str());
      }
      if (o.spline.scale_map == sd::ScaleMap::Bounded && o.spline.max_range == 0) return;  // filled in for the task
      try {
        o.spline.validate(c.num_bins);
      } catch (const c10::Error& e) {
        throw std::invalid_argument(std::string("head.") + e.what_without_backtrace());
      }
    };
    h.resolve = [](HeadConfig& c, const TaskValues& t) {
      const SplOptions& o = c.options_of<SplOptions>();
      if (o.spline.scale_map != sd::ScaleMap::Bounded || o.spline.max_range != 0) return;
      if (!std::isfinite(t.range)) {
        throw std::invalid_argument("head.scale_map = \"bounded\" needs head.max_range on " + t.task + ": " +
                                    t.why_unbounded + ", so no bound can be taken from the task; set head.max_range "
                                    "to the largest spread of returns the task allows");
      }
      if (!(t.range > 1)) {
        std::ostringstream m;
        m << "head.scale_map = \"bounded\": " << t.task << "'s value bounds allow a range of " << t.range
          << ", and the bounded map needs more than 1; set head.max_range";
        throw std::invalid_argument(m.str());
      }
      c.edit_options<SplOptions>().spline.max_range = t.range;
    };
    h.make = [](const HeadConfig& c, int64_t f, int64_t a) -> Head { return std::make_shared<SplHead>(c, f, a); };
    return h;
  }();
  return k;
}
}  // namespace splinerl::heads
