// Return-distribution heads: modules from features to a return distribution for every
// action, independent of the agent that uses them (DESIGN.md). An agent asks a head for
// samples at its training fractions, for its mean, and for its loss; it never asks which
// head it has. For a continuous-control critic, features embed (state, action) and the
// head is built with num_actions = 1.
#pragma once

#include <torch/torch.h>

#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <variant>
#include <vector>

#include "splinerl/common/stats.h"
#include "splinerl/distributions/spline.h"
#include "splinerl/heads/risk.h"

namespace splinerl::heads {

// How a head chooses the fractions at which it is trained (Appendix B, Appendix C).
enum class Fractions {
  Uniform,   // fixed midpoints tau_hat_i = (i + 0.5) / N                 (QR, NC-QR, SPL)
  Random,    // tau ~ U[0, 1], drawn anew for every row and pass          (IQN, NDQFN, SPL-rnd)
  Proposed,  // proposed by a fraction network trained by its own loss    (FQF)
};

// A head's own settings beyond the common ones of HeadConfig: each head that has any
// defines a struct deriving from this one beside its code (heads/spl.h, ...), declares its
// [head] keys in its HeadKind, and reads it with HeadConfig::options_of.
struct HeadOptions {
  virtual ~HeadOptions() = default;
  virtual std::shared_ptr<HeadOptions> clone() const = 0;
};

// What every head is configured by ([head]), and the kind's own options.
struct HeadConfig {
  std::string kind = "spl";         // a registered head (head_kinds(): expected, qr, iqn, ...)
  int num_quantiles = 8;            // N: quantiles (or samples, MM) per action in the loss
  int num_bins = 8;                 // K: spline bins (spl) or linear pieces (ndqfn)
  std::string fractions = "default";  // uniform | random | default (the head's own, above)
  // The mean used for acting and for choosing the target action: "exact" is the integral of
  // the head's quantile function over [0, 1] (spl, ndqfn); "quantiles" the average of the
  // values at the N uniform midpoints (2i + 1) / 2N, i.e. the mean of Eq. 14's projected
  // distribution Z_q (what qr and ncqr use); "default" is the head's own (exact for spl and
  // ndqfn).
  std::string mean = "default";
  double huber_kappa = 1.0;         // eta of Eq. 7
  int embedding_dim = 64;           // cosine embedding size (iqn, fqf)

  // The kind's own options (its HeadOptions struct); empty: its defaults.
  std::shared_ptr<const HeadOptions> options;
  // The options as T, the kind's struct: the stored ones, or T's defaults when none are
  // stored. Raises std::logic_error when another kind's options are stored.
  template <class T>
  const T& options_of() const {
    static const T defaults{};
    if (!options) return defaults;
    const T* t = dynamic_cast<const T*>(options.get());
    if (!t) throw std::logic_error("head \"" + kind + "\": its options are another head's");
    return *t;
  }
  // The options as T to change: a copy of the stored ones (or T's defaults) that this
  // config then holds alone (other configs that shared them keep theirs).
  template <class T>
  T& edit_options() {
    std::shared_ptr<HeadOptions> copy = options ? options->clone() : std::make_shared<T>();
    T* t = dynamic_cast<T*>(copy.get());
    if (!t) throw std::logic_error("head \"" + kind + "\": its options are another head's");
    options = copy;
    return *t;
  }
};

// A batch of return distributions for every action, as quantile values (or samples).
struct ReturnSamples {
  torch::Tensor values;     // [B, A, N]
  torch::Tensor taus;       // [B, N] or [1, N]: fractions of `values` (undefined for mm, expected)
  torch::Tensor mean;       // [B, A] expected return; defined when asked for
  torch::Tensor fractions;  // fqf only: [B, N+1] proposed fractions, with gradient
  // Train passes only: the head's own statistics of this batch, in the order of
  // HeadImpl::diagnostic_specs() (e.g. SPL's mean log-range alpha); empty for heads without.
  std::vector<double> diagnostics;
};

enum class Pass {
  Train,   // samples at training fractions, with gradient; no mean
  Target,  // samples at training fractions and the mean (for choosing a*)
  Act,     // the mean only
};

class HeadImpl : public torch::nn::Module {
 public:
  HeadImpl(const HeadConfig& config, int64_t feature_dim, int64_t num_actions)
      : config_(config), feature_dim_(feature_dim), num_actions_(num_actions) {}
  ~HeadImpl() override = default;

  // features [B, F] -> the head's distribution for every action.
  virtual ReturnSamples forward(const torch::Tensor& features, Pass pass) = 0;
  // Per-sample loss [B] between the taken action's samples `pred` [B, N] (taken from a
  // Train pass, with that pass's `taus`) and target samples [B, M] (constants).
  virtual torch::Tensor loss(const torch::Tensor& pred, const torch::Tensor& taus,
                             const torch::Tensor& target) const;
  // Quantile function of every action at fractions `taus` [T] -> [B, A, T], for studies
  // and plots. Heads with a discrete set of quantiles return their step function.
  virtual torch::Tensor quantile_function(const torch::Tensor& features, const torch::Tensor& taus) = 0;
  // The risk measure (agent.risk) of every action's return distribution, [B, A], with
  // gradient to the features: for "mean" the Act pass's mean; otherwise, by default, the
  // midpoint rule with kRiskFractions points on quantile_function (risk_fractions). Heads
  // with a step quantile function (qr, ncqr, mm) compute it exactly from their N values,
  // spl its CVaR exactly from the spline; expected has no distribution and raises.
  virtual torch::Tensor risk_value(const torch::Tensor& features, const RiskMeasure& risk);
  static constexpr int kRiskFractions = 64;

  // What this head reports of its own parameterization in every Train pass
  // (ReturnSamples::diagnostics), such as SPL's alpha and beta; none by default. The agent
  // passes them on to the trainer's logs without knowing what they are.
  virtual std::vector<StatSpec> diagnostic_specs() const { return {}; }

  // Row-wise heads (expected, qr, ncqr, mm, and spl at uniform fractions): the
  // distribution is a function of each row of a few linear maps of the features alone, with
  // no other parameters and no random draws in any pass. output_layers() names those maps
  // (empty for every other head) and from_outputs() is the function: forward(x, pass) is
  // from_outputs({layer(x) for each layer}, pass, 1). A population of agents
  // (agents/population.h) computes the maps of all its members at once, each on its own
  // rows, and calls from_outputs on the stacked rows in `groups` equal groups (one per
  // member): every row is computed as alone, and the diagnostics are each group's in turn.
  virtual std::vector<torch::nn::Linear> output_layers() const { return {}; }
  virtual ReturnSamples from_outputs(const std::vector<torch::Tensor>& outputs, Pass pass, int64_t groups);


  // A second network with its own optimizer (FQF's fraction proposal). Heads without
  // one return no parameters and a zero loss.
  virtual std::vector<torch::Tensor> auxiliary_parameters() { return {}; }
  virtual double auxiliary_lr() const { return 0.0; }
  // Loss of the auxiliary network for the taken actions [B], given the Train pass.
  virtual torch::Tensor auxiliary_loss(const torch::Tensor& features, const torch::Tensor& actions,
                                       const ReturnSamples& train_pass);
  // Parameters trained by the main optimizer (all but the auxiliary ones).
  std::vector<torch::Tensor> main_parameters();

  // The generator the head draws its random fractions from (IQN, NDQFN, SPL-rnd; the
  // agent's own, nets/generator.h); undefined, the default: LibTorch's global one.
  void set_generator(at::Generator g) { generator_ = std::move(g); }

  const HeadConfig& config() const { return config_; }
  int64_t num_actions() const { return num_actions_; }
  int64_t feature_dim() const { return feature_dim_; }

 protected:
  // The measure of N equally weighted values [B, A, N] taken as a step quantile function
  // in their given order (step_risk_weights) -> [B, A].
  torch::Tensor step_risk_value(const torch::Tensor& values, const RiskMeasure& risk);

  HeadConfig config_;
  int64_t feature_dim_;
  int64_t num_actions_;
  at::Generator generator_;

 private:
  // The last measure's fractions or weights as a tensor, kept between calls (acting asks
  // for the same measure every step).
  torch::Tensor risk_cache_;
  std::string risk_cache_key_;
  const torch::Tensor& risk_tensor(const RiskMeasure& risk, bool step, int n, torch::TensorOptions options);
};

using Head = std::shared_ptr<HeadImpl>;

// What a head whose return distribution is a spline (spl) shows of it, for studies of what
// it learned (`splinerl spline-stats`): the packed parameters the spline takes (Eq. 12-13's
// logits, alpha and beta; after head.alpha_lr_scale's gain) and the spline's options.
class SplineView {
 public:
  virtual ~SplineView() = default;
  // features [B, F] -> [B, A, 3K + 1], with gradient.
  virtual torch::Tensor spline_parameters(const torch::Tensor& features) = 0;
  virtual const distributions::SplineOptions& spline_options() const = 0;
};

// ---- What makes a head a head: its kind, registered once (heads/registry.cpp) ----------

// One [head] key of a head's own options: its name, type, range and one-line doc, and how it
// reads and writes the options struct. The config layer parses, writes and lists the keys of
// head.kind's HeadKind without knowing the head.
struct OptionKey {
  enum class Type { Number, Integer, Boolean, String };
  using Value = std::variant<double, int64_t, bool, std::string>;
  std::string name, doc;
  Type type = Type::Number;
  double lo = 0.0, hi = 0.0;          // numbers and integers
  bool lo_open = false, hi_open = false;
  std::vector<std::string> choices;   // strings; empty: any
  std::function<Value(const HeadOptions&)> get;
  std::function<void(HeadOptions&, const Value&)> set;
};

// What a task tells a head about the values it can produce: the width of its value bounds
// (max(r_hi, 0) - min(r_lo, 0)) / (1 - gamma), or NaN with the reason there is none.
struct TaskValues {
  std::string task;
  double range = 0.0;
  std::string why_unbounded;  // e.g. "HopperBullet's rewards have no fixed range"
};

struct HeadKind {
  std::string name;                       // head.kind
  std::string summary;                    // one line: what the head is
  Fractions own_fractions = Fractions::Uniform;  // what head.fractions = "default" means
  bool any_fractions = false;             // a quantile function at any fraction: uniform and random both
  bool row_wise = false;                  // output_layers() at uniform fractions: batches in a population
  bool exact_mean = false;                // head.mean = "exact" (the integral of its quantile function)
  bool midpoint_mean = false;             // head.mean = "quantiles" (the average at the N midpoints)
  bool distribution = true;               // false for expected: no risk measure but the mean
  std::vector<OptionKey> keys;            // its own [head] keys (HeadOptions), beyond HeadConfig's
  std::function<std::shared_ptr<HeadOptions>()> defaults;  // its options' defaults (none: no options)
  // Rules across keys; raises std::invalid_argument naming the key (head.KEY).
  std::function<void(const HeadConfig&)> validate;
  // Fills in what the options leave to the task (spl: head.max_range = 0 with the bounded
  // range); raises std::invalid_argument naming the key when the task cannot say.
  std::function<void(HeadConfig&, const TaskValues&)> resolve;
  std::function<Head(const HeadConfig&, int64_t feature_dim, int64_t num_actions)> make;
};

// Every registered head, in a stable order (heads/registry.cpp: one line a head; then those
// registered from outside the library, in the order they were).
const std::vector<const HeadKind*>& head_registry();
// Registers a head defined outside the library (`kind` must outlive its use: a static);
// from then on head.kind = its name configures, builds and checkpoints it like any head.
// Raises std::invalid_argument for a name that is taken. Not thread-safe: register at start.
void register_head(const HeadKind& kind);
// The kind named `name`; raises std::invalid_argument naming the known ones.
const HeadKind& head_kind(const std::string& name);
// Builds a head by config.kind, after validating the common fields and the kind's own
// rules; raises std::invalid_argument naming the bad field.
Head make_head(const HeadConfig& config, int64_t feature_dim, int64_t num_actions);
// The head kinds make_head knows, in a stable order.
const std::vector<std::string>& head_kinds();
// Resolves config.fractions ("default" -> the head's own regime); raises on a regime the
// head cannot use (qr and ncqr output a fixed set of quantiles, so only uniform).
Fractions resolve_fractions(const HeadConfig& config);

// Helpers for a head's OptionKey list: a key bound to a member of its options struct O,
// reached by `field` (a function from O& to the member's reference).
template <class O, class F>
OptionKey number_key(std::string name, std::string doc, double lo, double hi, F field, bool lo_open = false,
                     bool hi_open = false) {
  OptionKey k;
  k.name = std::move(name);
  k.doc = std::move(doc);
  k.type = OptionKey::Type::Number;
  k.lo = lo;
  k.hi = hi;
  k.lo_open = lo_open;
  k.hi_open = hi_open;
  k.get = [field](const HeadOptions& o) { return OptionKey::Value(static_cast<double>(field(const_cast<O&>(dynamic_cast<const O&>(o))))); };
  k.set = [field](HeadOptions& o, const OptionKey::Value& v) { field(dynamic_cast<O&>(o)) = std::get<double>(v); };
  return k;
}
template <class O, class F>
OptionKey integer_key(std::string name, std::string doc, int64_t lo, int64_t hi, F field) {
  OptionKey k;
  k.name = std::move(name);
  k.doc = std::move(doc);
  k.type = OptionKey::Type::Integer;
  k.lo = static_cast<double>(lo);
  k.hi = static_cast<double>(hi);
  k.get = [field](const HeadOptions& o) { return OptionKey::Value(static_cast<int64_t>(field(const_cast<O&>(dynamic_cast<const O&>(o))))); };
  k.set = [field](HeadOptions& o, const OptionKey::Value& v) {
    auto& m = field(dynamic_cast<O&>(o));
    m = static_cast<std::remove_reference_t<decltype(m)>>(std::get<int64_t>(v));
  };
  return k;
}
template <class O, class F>
OptionKey boolean_key(std::string name, std::string doc, F field) {
  OptionKey k;
  k.name = std::move(name);
  k.doc = std::move(doc);
  k.type = OptionKey::Type::Boolean;
  k.get = [field](const HeadOptions& o) { return OptionKey::Value(static_cast<bool>(field(const_cast<O&>(dynamic_cast<const O&>(o))))); };
  k.set = [field](HeadOptions& o, const OptionKey::Value& v) { field(dynamic_cast<O&>(o)) = std::get<bool>(v); };
  return k;
}
// A string key; `read` and `write` convert between the text and the member (an enum, say).
template <class O, class Read, class Write>
OptionKey string_key(std::string name, std::string doc, std::vector<std::string> choices, Read read, Write write) {
  OptionKey k;
  k.name = std::move(name);
  k.doc = std::move(doc);
  k.type = OptionKey::Type::String;
  k.choices = std::move(choices);
  k.get = [read](const HeadOptions& o) { return OptionKey::Value(std::string(read(dynamic_cast<const O&>(o)))); };
  k.set = [write](HeadOptions& o, const OptionKey::Value& v) { write(dynamic_cast<O&>(o), std::get<std::string>(v)); };
  return k;
}

// Helpers shared by heads.
torch::Tensor uniform_taus(int64_t n, torch::TensorOptions options);   // [n] midpoints
// Training fractions for a batch of B rows: [1, N] midpoints or [B, N] uniform draws.
// Random draws come from `gen` (undefined: LibTorch's global generator).
torch::Tensor training_taus(Fractions regime, int64_t batch, int64_t n, torch::TensorOptions options,
                            const at::Generator& gen = at::Generator());
// The quantile function of N equally weighted quantiles values [B, A, N] (QR, NC-QR, MM)
// at query fractions q [T]: value i on [i/N, (i+1)/N).
torch::Tensor step_quantile_function(const torch::Tensor& values, const torch::Tensor& q);
// A head's diagnostics of rows [R, ...] in `groups` equal groups along dim 0: fn of each
// group, one after another (fn of all rows when groups is 1).
std::vector<double> grouped_diagnostics(const torch::Tensor& rows, int64_t groups,
                                        const std::function<std::vector<double>(const torch::Tensor&)>& fn);

}  // namespace splinerl::heads
