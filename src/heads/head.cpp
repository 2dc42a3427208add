#include "splinerl/heads/head.h"

#include <map>
#include <stdexcept>
#include <utility>

#include "splinerl/losses/losses.h"

namespace splinerl::heads {

using torch::Tensor;

Tensor HeadImpl::loss(const Tensor& pred, const Tensor& taus, const Tensor& target) const {
  return losses::quantile_huber(pred, taus, target, config_.huber_kappa);
}

Tensor HeadImpl::auxiliary_loss(const Tensor& features, const Tensor&, const ReturnSamples&) {
  return torch::zeros({features.size(0)}, features.options());
}

ReturnSamples HeadImpl::from_outputs(const std::vector<Tensor>&, Pass, int64_t) {
  throw std::logic_error("head \"" + config_.kind + "\" is not row-wise (HeadImpl::output_layers is empty)");
}

std::vector<double> grouped_diagnostics(const Tensor& rows, int64_t groups,
                                        const std::function<std::vector<double>(const Tensor&)>& fn) {
  if (groups == 1) return fn(rows);
  TORCH_CHECK(groups > 1 && rows.size(0) % groups == 0, "grouped_diagnostics: ", rows.size(0),
              " rows do not make ", groups, " equal groups");
  const int64_t per = rows.size(0) / groups;
  std::vector<double> out;
  for (int64_t g = 0; g < groups; ++g) {
    for (double v : fn(rows.narrow(0, g * per, per))) out.push_back(v);
  }
  return out;
}

std::vector<Tensor> HeadImpl::main_parameters() {
  std::vector<Tensor> aux = auxiliary_parameters(), out;
  for (const auto& p : parameters()) {
    bool is_aux = false;
    for (const auto& a : aux) is_aux |= a.is_same(p);
    if (!is_aux) out.push_back(p);
  }
  return out;
}

const Tensor& HeadImpl::risk_tensor(const RiskMeasure& risk, bool step, int n, torch::TensorOptions options) {
  const std::string key = risk.str() + (step ? "/step/" : "/mid/") + std::to_string(n) + "/" +
                          std::string(c10::toString(options.dtype().toScalarType()));
  if (key != risk_cache_key_) {
    const std::vector<double> v = step ? step_risk_weights(risk, n) : risk_fractions(risk, n);
    risk_cache_ = torch::tensor(v, torch::TensorOptions().dtype(torch::kDouble)).to(options.dtype());
    risk_cache_key_ = key;
  }
  return risk_cache_;
}

Tensor HeadImpl::risk_value(const Tensor& features, const RiskMeasure& risk) {
  if (risk.is_mean()) return forward(features, Pass::Act).mean;
  return losses::mean_last_dim(quantile_function(features, risk_tensor(risk, false, kRiskFractions, features.options())));
}

Tensor HeadImpl::step_risk_value(const Tensor& values, const RiskMeasure& risk) {
  const Tensor& w = risk_tensor(risk, true, static_cast<int>(values.size(-1)), values.options());
  return (values * w).sum(-1);
}

Tensor uniform_taus(int64_t n, torch::TensorOptions options) {
  // Every forward pass asks for the same few; three tensor operations each time were a
  // measurable part of a small update (issue 19), so each thread keeps the ones it made.
  // Callers only read them (none writes into a head's taus).
  if (options.device().is_cpu() && !options.requires_grad()) {
    thread_local std::map<std::pair<int64_t, c10::ScalarType>, Tensor> cache;
    Tensor& t = cache[{n, c10::typeMetaToScalarType(options.dtype())}];
    if (!t.defined()) t = (torch::arange(n, options) + 0.5) / static_cast<double>(n);
    return t;
  }
  return (torch::arange(n, options) + 0.5) / static_cast<double>(n);
}

Tensor training_taus(Fractions regime, int64_t batch, int64_t n, torch::TensorOptions options, const at::Generator& gen) {
  if (regime == Fractions::Random) {
    return gen.defined() ? torch::rand({batch, n}, gen, options) : torch::rand({batch, n}, options);
  }
  return uniform_taus(n, options).unsqueeze(0);
}

Tensor step_quantile_function(const Tensor& values, const Tensor& q) {
  const int64_t N = values.size(-1);
  Tensor idx = (q * N).floor().clamp(0, N - 1).to(torch::kLong);
  return values.index_select(-1, idx);
}

Fractions resolve_fractions(const HeadConfig& c) {
  const HeadKind& k = head_kind(c.kind);
  if (c.fractions == "default") return k.own_fractions;
  if (c.fractions == "uniform" || c.fractions == "random") {
    const Fractions f = c.fractions == "uniform" ? Fractions::Uniform : Fractions::Random;
    if (!k.any_fractions && f != k.own_fractions) {
      throw std::invalid_argument("head.fractions = \"" + c.fractions + "\" is not available for head '" + c.kind +
                                  "' (it outputs a fixed set of quantiles; use \"default\")");
    }
    return f;
  }
  throw std::invalid_argument("head.fractions must be one of default, uniform, random; got \"" + c.fractions + "\"");
}

const HeadKind& head_kind(const std::string& name) {
  for (const HeadKind* k : head_registry()) {
    if (k->name == name) return *k;
  }
  std::string known;
  for (const auto& k : head_kinds()) known += (known.empty() ? "" : ", ") + k;
  throw std::invalid_argument("head.kind \"" + name + "\" is unknown (known: " + known + ")");
}

const std::vector<std::string>& head_kinds() {
  static std::vector<std::string> names;
  names.clear();
  for (const HeadKind* k : head_registry()) names.push_back(k->name);
  return names;
}

Head make_head(const HeadConfig& c, int64_t feature_dim, int64_t num_actions) {
  if (c.num_quantiles < 1 || c.num_quantiles > 4096) {
    throw std::invalid_argument("head.num_quantiles must be in [1, 4096], got " + std::to_string(c.num_quantiles));
  }
  if (c.num_bins < 1 || c.num_bins > 1024) {
    throw std::invalid_argument("head.num_bins must be in [1, 1024], got " + std::to_string(c.num_bins));
  }
  if (!(c.huber_kappa > 0)) throw std::invalid_argument("head.huber_kappa must be > 0");
  if (c.embedding_dim < 1) throw std::invalid_argument("head.embedding_dim must be >= 1");
  const HeadKind& k = head_kind(c.kind);
  if (k.validate) k.validate(c);
  resolve_fractions(c);
  return k.make(c, feature_dim, num_actions);
}

}  // namespace splinerl::heads
