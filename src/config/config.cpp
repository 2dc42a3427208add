#include "splinerl/config/config.h"
#include "splinerl/common/strings.h"
#include "splinerl/heads/risk.h"

#include "splinerl/nets/activation.h"

#include <toml++/toml.h>

#include <algorithm>
#include <cmath>
#include <variant>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>

namespace splinerl::config {

namespace {

[[noreturn]] void fail(const std::string& msg) { throw ConfigError(msg); }


std::string type_name(const toml::node& n) {
  switch (n.type()) {
    case toml::node_type::string: return "a string";
    case toml::node_type::integer: return "an integer";
    case toml::node_type::floating_point: return "a float";
    case toml::node_type::boolean: return "a boolean";
    case toml::node_type::array: return "an array";
    case toml::node_type::table: return "a table";
    default: return "a date/time";
  }
}

// Reads typed keys from one table and remembers which were read, so leftovers can be
// reported as unknown.
class Section {
 public:
  Section(const toml::table* t, std::string name) : t_(t), name_(std::move(name)) {}

  const toml::node* get(const std::string& key) {
    seen_.insert(key);
    return t_ ? t_->get(key) : nullptr;
  }
  std::string key(const std::string& k) const { return name_ + "." + k; }
  bool present(const std::string& k) const { return t_ && t_->contains(k); }

  void str(const std::string& k, std::string& out, const std::vector<std::string>& allowed = {}) {
    const toml::node* n = get(k);
    if (!n) return;
    if (!n->is_string()) fail(key(k) + " must be a string, got " + type_name(*n));
    std::string v = n->value<std::string>().value();
    if (!allowed.empty() && std::find(allowed.begin(), allowed.end(), v) == allowed.end()) {
      fail(key(k) + " = \"" + v + "\" is not one of: " + join(allowed));
    }
    out = v;
  }
  void integer(const std::string& k, int64_t& out, int64_t lo, int64_t hi) {
    const toml::node* n = get(k);
    if (!n) return;
    if (!n->is_integer()) fail(key(k) + " must be an integer, got " + type_name(*n));
    int64_t v = n->value<int64_t>().value();
    if (v < lo || v > hi) fail(key(k) + " = " + std::to_string(v) + " is out of range [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
    out = v;
  }
  void integer(const std::string& k, int& out, int64_t lo, int64_t hi) {
    int64_t v = out;
    integer(k, v, lo, hi);
    out = static_cast<int>(v);
  }
  void unsigned_int(const std::string& k, uint64_t& out) {
    int64_t v = static_cast<int64_t>(out);
    integer(k, v, 0, std::numeric_limits<int64_t>::max());
    out = static_cast<uint64_t>(v);
  }
  void boolean(const std::string& k, bool& out) {
    const toml::node* n = get(k);
    if (!n) return;
    if (!n->is_boolean()) fail(key(k) + " must be true or false, got " + type_name(*n));
    out = n->value<bool>().value();
  }
  // lo_open / hi_open make the bound exclusive.
  void number(const std::string& k, double& out, double lo, double hi, bool lo_open = false, bool hi_open = false) {
    const toml::node* n = get(k);
    if (!n) return;
    if (!n->is_number()) fail(key(k) + " must be a number, got " + type_name(*n));
    double v = n->is_integer() ? static_cast<double>(n->value<int64_t>().value()) : n->value<double>().value();
    const bool ok = std::isfinite(v) && (lo_open ? v > lo : v >= lo) && (hi_open ? v < hi : v <= hi);
    if (!ok) {
      std::ostringstream m;
      m << key(k) << " = " << v << " is out of range " << (lo_open ? "(" : "[") << lo << ", " << hi << (hi_open ? ")" : "]");
      fail(m.str());
    }
    out = v;
  }
  void int_list(const std::string& k, std::vector<int64_t>& out, int64_t lo, int64_t hi) {
    const toml::node* n = get(k);
    if (!n) return;
    const toml::array* a = n->as_array();
    if (!a || a->empty()) fail(key(k) + " must be a non-empty array of integers");
    std::vector<int64_t> v;
    for (const auto& e : *a) {
      if (!e.is_integer()) fail(key(k) + " must contain integers only, found " + type_name(e));
      int64_t x = e.value<int64_t>().value();
      if (x < lo || x > hi) fail(key(k) + " entries must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " + std::to_string(x));
      v.push_back(x);
    }
    out = v;
  }
  void finish() const {
    if (!t_) return;
    for (const auto& [k, v] : *t_) {
      const std::string s(k.str());
      if (!seen_.count(s)) fail("unknown key " + key(s) + " in section [" + name_ + "]");
    }
  }

 private:
  const toml::table* t_;
  std::string name_;
  std::set<std::string> seen_;
};

// One key of an agent's [agent] section, declared once: the parser, to_toml and
// agent_keys() (the listing) all read this table, and check_agent_config validates a
// struct built in code against the same ranges.
template <class S>
struct Key {
  const char* name;
  const char* doc;
  std::variant<double S::*, int64_t S::*, bool S::*, std::string S::*, std::vector<int64_t> S::*> member;
  double lo = 0.0, hi = 0.0;   // numbers and integers; list entries
  bool lo_open = false, hi_open = false;
  std::vector<std::string> choices = {};  // strings; empty: any
  // strings: a check of the value beyond its choices; raises ConfigError naming the key
  void (*validate)(const std::string& key, const std::string& value) = nullptr;
};

// agent.risk's text (heads/risk.h).
void validate_risk(const std::string& key, const std::string& value) {
  try {
    heads::parse_risk(value);
  } catch (const std::invalid_argument& e) {
    fail(key + ": " + e.what());
  }
}
constexpr const char* kRiskDoc =
    "what the policy maximizes: mean, cvar:A (the mean of the worst A of returns, A in (0, 1]) or wang:ETA "
    "(Wang's distorted mean, ETA < 0 risk-averse)";

constexpr double kIntMax = 9.2e18;

template <class S>
void read_keys(Section& sec, S& out, const std::vector<Key<S>>& keys) {
  for (const auto& k : keys) {
    if (auto m = std::get_if<double S::*>(&k.member)) {
      sec.number(k.name, out.*(*m), k.lo, k.hi, k.lo_open, k.hi_open);
    } else if (auto m = std::get_if<int64_t S::*>(&k.member)) {
      sec.integer(k.name, out.*(*m), static_cast<int64_t>(k.lo),
                  k.hi >= kIntMax ? std::numeric_limits<int64_t>::max() : static_cast<int64_t>(k.hi));
    } else if (auto m = std::get_if<bool S::*>(&k.member)) {
      sec.boolean(k.name, out.*(*m));
    } else if (auto m = std::get_if<std::string S::*>(&k.member)) {
      sec.str(k.name, out.*(*m), k.choices);
      if (k.validate) k.validate(std::string("agent.") + k.name, out.*(*m));
    } else if (auto m = std::get_if<std::vector<int64_t> S::*>(&k.member)) {
      sec.int_list(k.name, out.*(*m), static_cast<int64_t>(k.lo), static_cast<int64_t>(k.hi));
    }
  }
}

template <class S>
toml::table write_keys(const S& in, const std::vector<Key<S>>& keys) {
  toml::table t;
  for (const auto& k : keys) {
    if (auto m = std::get_if<double S::*>(&k.member)) {
      t.insert(k.name, in.*(*m));
    } else if (auto m = std::get_if<int64_t S::*>(&k.member)) {
      t.insert(k.name, in.*(*m));
    } else if (auto m = std::get_if<bool S::*>(&k.member)) {
      t.insert(k.name, in.*(*m));
    } else if (auto m = std::get_if<std::string S::*>(&k.member)) {
      t.insert(k.name, in.*(*m));
    } else if (auto m = std::get_if<std::vector<int64_t> S::*>(&k.member)) {
      toml::array a;
      for (auto v : in.*(*m)) a.push_back(v);
      t.insert(k.name, a);
    }
  }
  return t;
}

// Validates a struct against its key table: the same messages as the parser's.
template <class S>
void check_keys(const S& in, const std::vector<Key<S>>& keys) {
  toml::table t = write_keys(in, keys);
  Section sec(&t, "agent");
  S copy = in;
  read_keys(sec, copy, keys);
}

template <class S>
std::vector<KeyDoc> docs_of(const std::vector<Key<S>>& keys, const S& defaults) {
  std::vector<KeyDoc> out;
  for (const auto& k : keys) {
    std::ostringstream v;
    if (auto m = std::get_if<double S::*>(&k.member)) v << defaults.*(*m);
    if (auto m = std::get_if<int64_t S::*>(&k.member)) v << defaults.*(*m);
    if (auto m = std::get_if<bool S::*>(&k.member)) v << (defaults.*(*m) ? "true" : "false");
    if (auto m = std::get_if<std::string S::*>(&k.member)) v << '"' << defaults.*(*m) << '"';
    if (auto m = std::get_if<std::vector<int64_t> S::*>(&k.member)) {
      v << '[';
      for (size_t i = 0; i < (defaults.*(*m)).size(); ++i) v << (i ? ", " : "") << (defaults.*(*m))[i];
      v << ']';
    }
    std::string range;
    if (std::holds_alternative<double S::*>(k.member) || std::holds_alternative<int64_t S::*>(k.member) ||
        std::holds_alternative<std::vector<int64_t> S::*>(k.member)) {
      std::ostringstream r;
      r << (k.lo_open ? "(" : "[") << k.lo << ", ";
      if (k.hi >= kIntMax) {
        r << "inf";
      } else {
        r << k.hi;
      }
      r << (k.hi_open ? ")" : "]");
      range = r.str();
    } else if (!k.choices.empty()) {
      range = join(k.choices);
    } else if (std::holds_alternative<bool S::*>(k.member)) {
      range = "true, false";
    }
    out.push_back({k.name, v.str(), range, k.doc});
  }
  return out;
}

const std::vector<Key<DqnConfig>>& dqn_keys() {
  using C = DqnConfig;
  static const std::vector<Key<C>> keys = {
      {"gamma", "discount factor (Table 2)", &C::gamma, 0, 1},
      {"lr", "Adam learning rate (Table 2)", &C::lr, 0, 1, true},
      {"adam_eps", "Adam epsilon", &C::adam_eps, 0, 1, true},
      {"batch_size", "minibatch size (Table 2)", &C::batch_size, 1, 1 << 20},
      {"replay_capacity", "transitions kept", &C::replay_capacity, 1, 4294967296.0},
      {"learning_starts", "env steps before the first update", &C::learning_starts, 1, kIntMax},
      {"train_every", "env steps per update", &C::train_every, 1, kIntMax},
      {"target_update_interval", "updates between hard target copies (when target_update_tau = 0)",
       &C::target_update_interval, 1, kIntMax},
      {"target_update_tau", "soft target update after every update, target <- tau online + (1 - tau) target; 0: hard copies",
       &C::target_update_tau, 0, 1},
      {"max_grad_norm", "gradient-norm clip; 0 = off", &C::max_grad_norm, 0, 1e12},
      {"double_q", "Double DQN target: the online net picks a*, the target net evaluates it", &C::double_q},
      {"risk", kRiskDoc, &C::risk, 0, 0, false, false, {}, &validate_risk},
      {"risk_after",
       "env steps of training during which the mean stands in for agent.risk (the exploring greedy choice and a*; "
       "evaluation always uses agent.risk); 0: agent.risk from the start",
       &C::risk_after, 0, kIntMax},
      {"activation", "feature extractor activation", &C::activation, 0, 0, false, false, nets::activation_names()},
      {"hidden", "feature extractor layer sizes (Table 2)", &C::hidden, 1, 1 << 16},
      {"layer_norm", "LayerNorm after each layer of the feature extractor, before its activation (not in the paper)",
       &C::layer_norm},
  };
  return keys;
}

const std::vector<Key<DdpgConfig>>& ddpg_keys() {
  using C = DdpgConfig;
  static const std::vector<Key<C>> keys = {
      {"gamma", "discount factor (Table 4)", &C::gamma, 0, 1},
      {"actor_lr", "Adam learning rate of the actor (Table 4)", &C::actor_lr, 0, 1, true},
      {"critic_lr", "Adam learning rate of the critic (Table 4)", &C::critic_lr, 0, 1, true},
      {"critic_weight_decay", "L2 weight decay of the critic (A.3)", &C::critic_weight_decay, 0, 1},
      {"adam_eps", "Adam epsilon (both networks)", &C::adam_eps, 0, 1, true},
      {"tau", "soft target update sigma (A.3)", &C::tau, 0, 1, true},
      {"batch_size", "minibatch size (Table 4)", &C::batch_size, 1, 1 << 20},
      {"replay_capacity", "transitions kept", &C::replay_capacity, 1, 4294967296.0},
      {"learning_starts", "env steps before the first update", &C::learning_starts, 1, kIntMax},
      {"random_steps", "uniformly random actions for the first env steps", &C::random_steps, 0, kIntMax},
      {"train_every", "env steps per update", &C::train_every, 1, kIntMax},
      {"actor_hidden", "actor layer sizes (Table 4)", &C::actor_hidden, 1, 1 << 16},
      {"critic_hidden", "critic feature extractor layer sizes (Table 4)", &C::critic_hidden, 1, 1 << 16},
      {"activation", "activation of both networks", &C::activation, 0, 0, false, false, nets::activation_names()},
      {"ou_theta", "Ornstein-Uhlenbeck mean reversion", &C::ou_theta, 0, 1},
      {"ou_sigma", "Ornstein-Uhlenbeck scale, in the actor's [-1, 1] units (A.3)", &C::ou_sigma, 0, 10},
      {"risk", kRiskDoc, &C::risk, 0, 0, false, false, {}, &validate_risk},
      {"max_grad_norm", "critic gradient-norm clip; 0 = off", &C::max_grad_norm, 0, 1e12},
      {"layer_norm", "LayerNorm after each layer of the critic's feature extractor, before its activation (not in the paper)",
       &C::layer_norm},
  };
  return keys;
}

const std::vector<Key<SacConfig>>& sac_keys() {
  using C = SacConfig;
  static const std::vector<Key<C>> keys = {
      {"gamma", "discount factor (Table 5)", &C::gamma, 0, 1},
      {"actor_lr", "Adam learning rate of the policy (Table 5)", &C::actor_lr, 0, 1, true},
      {"critic_lr", "Adam learning rate of the critics and the value network (Table 5)", &C::critic_lr, 0, 1, true},
      {"alpha_lr", "Adam learning rate of the temperature (Table 5's entropy learning rate)", &C::alpha_lr, 0, 1, true},
      {"initial_alpha", "the temperature at the start", &C::initial_alpha, 0, 1e6, true},
      {"target_entropy_scale", "target entropy = -scale x action dimension", &C::target_entropy_scale, -1e3, 1e3},
      {"adam_eps", "Adam epsilon (every network)", &C::adam_eps, 0, 1, true},
      {"tau", "soft target update sigma (A.3)", &C::tau, 0, 1, true},
      {"batch_size", "minibatch size (Table 5)", &C::batch_size, 1, 1 << 20},
      {"replay_capacity", "transitions kept", &C::replay_capacity, 1, 4294967296.0},
      {"learning_starts", "env steps before the first update", &C::learning_starts, 1, kIntMax},
      {"random_steps", "uniformly random actions for the first env steps", &C::random_steps, 0, kIntMax},
      {"train_every", "env steps per update", &C::train_every, 1, kIntMax},
      {"actor_hidden", "policy layer sizes (Table 5)", &C::actor_hidden, 1, 1 << 16},
      {"critic_hidden", "critics' and value network's layer sizes (Table 5)", &C::critic_hidden, 1, 1 << 16},
      {"activation", "activation of every network", &C::activation, 0, 0, false, false, nets::activation_names()},
      {"variant", "paper: Algorithms 4-6 with a value network; twin: target critics, no value network",
       &C::variant, 0, 0, false, false, {"paper", "twin"}},
      {"risk", kRiskDoc, &C::risk, 0, 0, false, false, {}, &validate_risk},
      {"max_grad_norm", "critics' gradient-norm clip; 0 = off", &C::max_grad_norm, 0, 1e12},
      {"layer_norm", "LayerNorm after each layer of the critics' feature extractors, before the activation (not in the paper)",
       &C::layer_norm},
  };
  return keys;
}

const toml::table* section(const toml::table& root, const char* name) {
  const toml::node* n = root.get(name);
  if (!n) return nullptr;
  if (!n->is_table()) fail(std::string("[") + name + "] must be a table");
  return n->as_table();
}

// Reads a head's own keys (heads::OptionKey) from [head] into its options struct.
void read_option_keys(Section& s, heads::HeadOptions& options, const std::vector<heads::OptionKey>& keys) {
  using T = heads::OptionKey::Type;
  for (const auto& k : keys) {
    if (!s.present(k.name)) {
      s.get(k.name);  // seen
      continue;
    }
    switch (k.type) {
      case T::Number: {
        double v = std::get<double>(k.get(options));
        s.number(k.name, v, k.lo, k.hi, k.lo_open, k.hi_open);
        k.set(options, v);
        break;
      }
      case T::Integer: {
        int64_t v = std::get<int64_t>(k.get(options));
        s.integer(k.name, v, static_cast<int64_t>(k.lo), static_cast<int64_t>(k.hi));
        k.set(options, v);
        break;
      }
      case T::Boolean: {
        bool v = std::get<bool>(k.get(options));
        s.boolean(k.name, v);
        k.set(options, v);
        break;
      }
      case T::String: {
        std::string v = std::get<std::string>(k.get(options));
        s.str(k.name, v, k.choices);
        k.set(options, v);
        break;
      }
    }
  }
}

// The registered heads for which `has` holds, as "a, b and c".
std::string kinds_with(bool (*has)(const heads::HeadKind&)) {
  std::vector<std::string> names;
  for (const heads::HeadKind* k : heads::head_registry()) {
    if (has(*k)) names.push_back(k->name);
  }
  std::string out;
  for (size_t i = 0; i < names.size(); ++i) out += (i == 0 ? "" : i + 1 == names.size() ? " and " : ", ") + names[i];
  return out;
}

void apply_override(toml::table& root, const std::string& ov) {
  const auto eq = ov.find('=');
  const auto dot = ov.find('.');
  if (eq == std::string::npos || dot == std::string::npos || dot > eq) {
    fail("--set " + ov + ": expected section.key=value");
  }
  const std::string sec = ov.substr(0, dot), key = ov.substr(dot + 1, eq - dot - 1), val = ov.substr(eq + 1);
  if (sec.empty() || key.empty()) fail("--set " + ov + ": expected section.key=value");
  toml::table parsed;
  try {
    parsed = toml::parse("v = " + val);
  } catch (const toml::parse_error&) {
    parsed = toml::table{{"v", val}};  // a bare word is a string
  }
  if (!root.contains(sec)) root.insert(sec, toml::table{});
  toml::table* t = root.get(sec)->as_table();
  if (!t) fail("--set " + ov + ": [" + sec + "] is not a table");
  t->insert_or_assign(key, *parsed.get("v"));
}

}  // namespace

RunConfig parse_config(const std::string& text, const std::vector<std::string>& overrides, const std::string& source) {
  toml::table root;
  try {
    root = toml::parse(text, source);
  } catch (const toml::parse_error& e) {
    std::ostringstream m;
    m << source << ":" << e.source().begin.line << ":" << e.source().begin.column << ": " << e.description();
    fail(m.str());
  }
  for (const auto& ov : overrides) apply_override(root, ov);
  static const std::set<std::string> sections = {"run", "env", "agent", "exploration", "head"};
  for (const auto& [k, v] : root) {
    if (!sections.count(std::string(k.str()))) {
      fail("unknown section [" + std::string(k.str()) + "] (known: run, env, agent, exploration, head)");
    }
  }
  RunConfig c;
  constexpr int64_t kMax = std::numeric_limits<int64_t>::max();
  {
    Section s(section(root, "run"), "run");
    s.str("env", c.run.env);
    s.str("agent", c.run.agent, {"dqn", "ddpg", "sac"});
    s.unsigned_int("seed", c.run.seed);
    s.integer("episodes", c.run.episodes, 0, kMax);
    s.integer("steps", c.run.steps, 0, kMax);
    s.integer("checkpoint_interval", c.run.checkpoint_interval, 1, kMax);
    s.integer("log_interval", c.run.log_interval, 1, kMax);
    s.number("running_score_decay", c.run.running_score_decay, 0, 1, false, true);
    s.integer("eval_interval", c.run.eval_interval, 0, kMax);
    s.integer("eval_episodes", c.run.eval_episodes, 1, kMax);
    s.str("interval_unit", c.run.interval_unit, {"episodes", "steps"});
    s.boolean("stop_on_nonfinite", c.run.stop_on_nonfinite);
    s.number("max_abs_value", c.run.max_abs_value, 0, 1e300);
    s.str("kernels", c.run.kernels, {"fast", "reference"});
    s.finish();
    if (c.run.episodes == 0 && c.run.steps == 0) fail("run.episodes and run.steps are both 0: set one of them");
  }
  if (const toml::table* env = section(root, "env")) {
    for (const auto& [k, v] : *env) {
      const std::string key = "env." + std::string(k.str());
      if (v.is_boolean()) {
        c.env[std::string(k.str())] = v.value<bool>().value() ? 1.0 : 0.0;
      } else if (v.is_number()) {
        c.env[std::string(k.str())] = v.is_integer() ? static_cast<double>(v.value<int64_t>().value()) : v.value<double>().value();
      } else {
        fail(key + " must be a number or a boolean, got " + type_name(v));
      }
    }
  }
  {
    // [agent]: the keys of the agent run.agent names (declared once, above).
    Section s(section(root, "agent"), "agent");
    if (c.run.agent == "ddpg") {
      read_keys(s, c.ddpg, ddpg_keys());
    } else if (c.run.agent == "sac") {
      read_keys(s, c.sac, sac_keys());
    } else {
      read_keys(s, c.agent, dqn_keys());
    }
    s.finish();
  }
  {
    Section s(section(root, "exploration"), "exploration");
    auto& e = c.exploration;
    s.str("schedule", e.schedule, {"linear", "halving"});
    s.number("epsilon_start", e.epsilon_start, 0, 1);
    s.number("epsilon_min", e.epsilon_min, 0, 1);
    s.number("decay", e.decay, 0, 1);
    s.integer("halve_every_episodes", e.halve_every_episodes, 1, kMax);
    s.integer("random_steps", e.random_steps, 0, kMax);
    s.number("eval_epsilon", e.eval_epsilon, 0, 1);
    s.finish();
    if (e.epsilon_min > e.epsilon_start) fail("exploration.epsilon_min must be <= exploration.epsilon_start");
  }
  {
    // [head]: the keys every head has, then those of head.kind's own options (declared by
    // the head, heads/head.h HeadKind). Another head's key is accepted only at its default
    // (config.toml files once listed every head's keys).
    Section s(section(root, "head"), "head");
    auto& h = c.head;
    s.str("kind", h.kind, heads::head_kinds());
    s.integer("num_quantiles", h.num_quantiles, 1, 4096);
    s.integer("num_bins", h.num_bins, 1, 1024);
    s.str("fractions", h.fractions, {"default", "uniform", "random"});
    s.str("mean", h.mean, {"default", "exact", "quantiles"});
    s.number("huber_kappa", h.huber_kappa, 0, 1e12, true);
    s.integer("embedding_dim", h.embedding_dim, 1, 1 << 16);
    const heads::HeadKind& kind = heads::head_kind(h.kind);
    if (kind.defaults) {
      std::shared_ptr<heads::HeadOptions> options = kind.defaults();
      read_option_keys(s, *options, kind.keys);
      h.options = options;
    }
    for (const heads::HeadKind* other : heads::head_registry()) {
      if (other == &kind || !other->defaults) continue;
      std::shared_ptr<heads::HeadOptions> theirs = other->defaults();
      const std::shared_ptr<heads::HeadOptions> defaults = other->defaults();
      for (const auto& k : other->keys) {
        bool ours = false;
        for (const auto& mine : kind.keys) ours |= mine.name == k.name;
        if (ours || !s.present(k.name)) continue;
        read_option_keys(s, *theirs, {k});
        if (k.get(*theirs) != k.get(*defaults)) {
          std::string owners;
          for (const heads::HeadKind* o : heads::head_registry()) {
            for (const auto& ok : o->keys) {
              if (ok.name == k.name) owners += (owners.empty() ? "" : " and ") + o->name;
            }
          }
          fail("head." + k.name + " is available for " + owners + " only (head.kind = \"" + h.kind + "\")");
        }
      }
    }
    s.finish();
    if (h.mean == "exact" && !kind.exact_mean) {
      fail("head.mean = \"exact\" is available for " + kinds_with([](const heads::HeadKind& k) { return k.exact_mean; }) +
           " only (head.kind = \"" + h.kind + "\")");
    }
    if (h.mean == "quantiles" && !kind.midpoint_mean) {
      fail("head.mean = \"quantiles\" is available for " +
           kinds_with([](const heads::HeadKind& k) { return k.midpoint_mean; }) + " only (head.kind = \"" + h.kind + "\")");
    }
    const std::string& risk = c.run.agent == "ddpg" ? c.ddpg.risk : c.run.agent == "sac" ? c.sac.risk : c.agent.risk;
    if (risk != "mean" && !kind.distribution) {
      fail("agent.risk = \"" + risk + "\" needs a return distribution; head.kind = \"" + h.kind + "\" has only a mean");
    }
    try {
      if (kind.validate) kind.validate(h);
      heads::resolve_fractions(h);
    } catch (const std::invalid_argument& e) {
      fail(e.what());
    }
  }
  return c;
}

RunConfig load_config(const std::string& path, const std::vector<std::string>& overrides) {
  std::ifstream in(path);
  if (!in) fail("cannot read config file " + path);
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_config(ss.str(), overrides, path);
}

std::pair<std::vector<std::string>, std::vector<std::string>> differing_lines(const RunConfig& a, const RunConfig& b) {
  const auto lines = [](const std::string& text) {
    std::vector<std::string> out;
    std::string section, line;
    std::istringstream in(text);
    while (std::getline(in, line)) {
      if (line.empty() || line[0] == '#') continue;
      if (line[0] == '[') {
        section = line.substr(1, line.find(']') - 1) + ".";
      } else {
        out.push_back(section + line);
      }
    }
    return out;
  };
  const auto la = lines(to_toml(a)), lb = lines(to_toml(b));
  std::pair<std::vector<std::string>, std::vector<std::string>> d;
  for (const auto& x : la) {
    if (std::find(lb.begin(), lb.end(), x) == lb.end()) d.first.push_back(x);
  }
  for (const auto& x : lb) {
    if (std::find(la.begin(), la.end(), x) == la.end()) d.second.push_back(x);
  }
  return d;
}

std::string to_toml(const RunConfig& c) {
  toml::table root;
  root.insert("run", toml::table{{"env", c.run.env}, {"agent", c.run.agent}, {"seed", static_cast<int64_t>(c.run.seed)},
                                  {"episodes", c.run.episodes}, {"steps", c.run.steps},
                                  {"checkpoint_interval", c.run.checkpoint_interval},
                                  {"log_interval", c.run.log_interval},
                                  {"running_score_decay", c.run.running_score_decay},
                                  {"eval_interval", c.run.eval_interval},
                                  {"eval_episodes", c.run.eval_episodes},
                                  {"interval_unit", c.run.interval_unit},
                                  {"stop_on_nonfinite", c.run.stop_on_nonfinite},
                                  {"max_abs_value", c.run.max_abs_value}, {"kernels", c.run.kernels}});
  toml::table env;
  for (const auto& [k, v] : c.env) env.insert(k, v);
  root.insert("env", env);
  root.insert("agent", c.run.agent == "ddpg"  ? write_keys(c.ddpg, ddpg_keys())
                       : c.run.agent == "sac" ? write_keys(c.sac, sac_keys())
                                              : write_keys(c.agent, dqn_keys()));
  const auto& e = c.exploration;
  if (c.run.agent == "dqn") root.insert("exploration", toml::table{{"schedule", e.schedule}, {"epsilon_start", e.epsilon_start},
                                          {"epsilon_min", e.epsilon_min}, {"decay", e.decay},
                                          {"halve_every_episodes", e.halve_every_episodes},
                                          {"random_steps", e.random_steps},
                                          {"eval_epsilon", e.eval_epsilon}});
  const auto& h = c.head;
  toml::table head{{"kind", h.kind}, {"num_quantiles", h.num_quantiles}, {"num_bins", h.num_bins},
                   {"fractions", h.fractions}, {"mean", h.mean}, {"huber_kappa", h.huber_kappa},
                   {"embedding_dim", h.embedding_dim}};
  const heads::HeadKind& kind = heads::head_kind(h.kind);
  if (kind.defaults) {
    const std::shared_ptr<heads::HeadOptions> defaults = kind.defaults();
    const heads::HeadOptions& o = h.options ? *h.options : *defaults;
    for (const auto& k : kind.keys) {
      std::visit([&](const auto& v) { head.insert(k.name, v); }, k.get(o));
    }
  }
  root.insert("head", head);
  std::ostringstream out;
  out << "# Resolved configuration written by splinerl train.\n" << root << "\n";
  return out.str();
}

double discount(const RunConfig& c) {
  if (c.run.agent == "ddpg") return c.ddpg.gamma;
  if (c.run.agent == "sac") return c.sac.gamma;
  return c.agent.gamma;
}

std::vector<KeyDoc> agent_keys(const std::string& agent) {
  if (agent == "dqn") return docs_of(dqn_keys(), DqnConfig{});
  if (agent == "ddpg") return docs_of(ddpg_keys(), DdpgConfig{});
  if (agent == "sac") return docs_of(sac_keys(), SacConfig{});
  fail("no agent \"" + agent + "\" (known: dqn, ddpg, sac)");
}

void check_agent_config(const DqnConfig& c) { check_keys(c, dqn_keys()); }
void check_agent_config(const DdpgConfig& c) { check_keys(c, ddpg_keys()); }
void check_agent_config(const SacConfig& c) { check_keys(c, sac_keys()); }

double epsilon_at(const ExplorationSection& e, int64_t steps, int64_t episodes) {
  if (steps < e.random_steps) return 1.0;
  if (e.schedule == "halving") {
    return std::max(e.epsilon_min, e.epsilon_start * std::pow(0.5, static_cast<double>(episodes / e.halve_every_episodes)));
  }
  return std::max(e.epsilon_min, e.epsilon_start - e.decay * static_cast<double>(steps));
}

}  // namespace splinerl::config
