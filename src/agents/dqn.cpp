#include "splinerl/agents/dqn.h"
#include "splinerl/common/kernels.h"

#include "splinerl/config/config.h"
#include "splinerl/losses/losses.h"
#include "splinerl/nets/grouped.h"

#include <torch/csrc/autograd/function.h>
#include <torch/csrc/autograd/functions/utils.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace splinerl::agents {

using torch::Tensor;

namespace {

// take_actions's gradient: zeros but the taken action's row, which is 0 + the incoming
// gradient, as GatherBackward0's scatter_add_ into zeros adds it.
struct TakeActionsBackward : public torch::autograd::Node {
  Tensor actions;
  int64_t A = 0;
  std::string name() const override { return "TakeActionsBackward"; }
  void release_variables() override { actions.reset(); }
  torch::autograd::variable_list apply(torch::autograd::variable_list&& grads) override {
    const Tensor g = grads[0].contiguous();
    const int64_t B = g.size(0), N = g.size(1);
    Tensor out = torch::zeros({B, A, N}, g.options());
    const float* gp = g.data_ptr<float>();
    const int64_t* ap = actions.data_ptr<int64_t>();
    float* op = out.data_ptr<float>();
    for (int64_t b = 0; b < B; ++b) {
      float* row = op + (b * A + ap[b]) * N;
      for (int64_t n = 0; n < N; ++n) row[n] = row[n] + gp[b * N + n];
    }
    return {out};
  }
};

// The [agent] keys' declared ranges (config::check_agent_config), as invalid_argument.
const DqnConfig& check_config(const DqnConfig& c) {
  try {
    config::check_agent_config(c);
  } catch (const config::ConfigError& e) {
    throw std::invalid_argument(e.what());
  }
  return c;
}
}  // namespace

// One copy and one autograd node (issue 19) where the gather would take three operations
// forward and four nodes' work backward; anything but contiguous float32 CPU values takes
// the gather itself.
Tensor take_actions(const Tensor& values, const Tensor& actions) {
  const int64_t B = values.size(0), A = values.size(1), N = values.size(2);
  if (!fast_kernels() || values.scalar_type() != torch::kFloat32 || !values.is_contiguous() || !values.device().is_cpu() ||
      actions.scalar_type() != torch::kLong || !actions.is_contiguous() || actions.dim() != 1) {
    return values.gather(1, actions.view({B, 1, 1}).expand({B, 1, N})).squeeze(1);
  }
  const int64_t* ap = actions.data_ptr<int64_t>();
  for (int64_t b = 0; b < B; ++b) {
    TORCH_CHECK(ap[b] >= 0 && ap[b] < A, "DqnAgent: action ", ap[b], " out of range [0, ", A, ")");
  }
  Tensor out = torch::empty({B, N}, values.options().requires_grad(false));
  const float* vp = values.data_ptr<float>();
  float* op = out.data_ptr<float>();
  for (int64_t b = 0; b < B; ++b) std::copy_n(vp + (b * A + ap[b]) * N, N, op + b * N);
  if (torch::autograd::compute_requires_grad(values)) {
    auto node = std::shared_ptr<TakeActionsBackward>(new TakeActionsBackward(), torch::autograd::deleteNode);
    node->set_next_edges(torch::autograd::collect_next_edges(values));
    node->actions = actions;
    node->A = A;
    torch::autograd::set_history(out, node);
  }
  return out;
}

DqnAgent::DqnAgent(const DqnConfig& config, const heads::HeadConfig& head, int64_t obs_dim,
                   int64_t num_actions, uint64_t seed, const config::ExplorationSection& exploration)
    : config_(check_config(config)),
      exploration_(exploration),
      obs_dim_(obs_dim),
      num_actions_(num_actions),
      replay_(config.replay_capacity, obs_dim, 1, derive_seed(seed, 1)),
      explore_rng_(derive_seed(seed, 2)),
      eval_rng_(derive_seed(seed, 2)),
      risk_(heads::parse_risk(config.risk)) {
  space_.kind = envs::ActionSpace::Kind::Discrete;
  space_.n = static_cast<int>(num_actions);
  gen_ = nets::make_generator(derive_seed(seed, 3));
  nets::DrawFrom draw(gen_);  // the networks' initial weights from the agent's own stream
  CriticOptions co;
  co.input_dim = obs_dim;
  co.num_actions = num_actions;
  co.hidden = config.hidden;
  co.activation = config.activation;
  co.lr = config.lr;
  co.adam_eps = config.adam_eps;
  co.max_grad_norm = config.max_grad_norm;
  co.layer_norm = config.layer_norm;
  co.generator = gen_;
  critic_ = std::make_unique<Critic>(co, head);
  stat_specs_ = {{"loss", Reduce::Mean, "the head's loss, mean over the batch"},
                 {"grad_norm", Reduce::MeanAndMax, "L2 norm of the main gradient before any clip"}};
  if (critic_->has_auxiliary()) stat_specs_.push_back({"aux_loss", Reduce::Mean, "loss of the head's auxiliary network"});
  stat_specs_.push_back({"q_mean", Reduce::Mean, "mean predicted value (all states, actions, quantiles of the batch)"});
  stat_specs_.push_back({"q_min", Reduce::Min, "smallest predicted value"});
  stat_specs_.push_back({"q_max", Reduce::Max, "largest predicted value"});
  stat_specs_.push_back({"q_absmax", Reduce::Max, "largest absolute predicted value"});
  for (auto& d : online()->head->diagnostic_specs()) stat_specs_.push_back(d);
}

Tensor DqnAgent::obs_tensor(const std::vector<double>& obs) const {
  TORCH_CHECK(static_cast<int64_t>(obs.size()) == obs_dim_, "observation has ", obs.size(),
              " elements, the agent expects ", obs_dim_);
  Tensor t = torch::empty({1, obs_dim_}, torch::kFloat32);
  float* p = t.data_ptr<float>();
  for (int64_t i = 0; i < obs_dim_; ++i) p[i] = static_cast<float>(obs[i]);
  return t;
}

int64_t DqnAgent::greedy(const std::vector<double>& obs) { return greedy(obs, risk_); }

int64_t DqnAgent::greedy(const std::vector<double>& obs, const heads::RiskMeasure& risk) {
  torch::NoGradGuard ng;
  Tensor f = online()->features(obs_tensor(obs));
  if (!risk.is_mean()) return online()->head->risk_value(f, risk).argmax(1).item<int64_t>();
  return online()->head->forward(f, heads::Pass::Act).mean.argmax(1).item<int64_t>();
}

// agent.risk_after: the mean until that many env steps, then agent.risk (training only).
const heads::RiskMeasure& DqnAgent::training_risk() const {
  static const heads::RiskMeasure mean{};
  return steps_ < config_.risk_after ? mean : risk_;
}

int64_t DqnAgent::act(const std::vector<double>& obs, double epsilon) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  if (u(explore_rng_) < epsilon) {
    std::uniform_int_distribution<int64_t> pick(0, num_actions_ - 1);
    return pick(explore_rng_);
  }
  return greedy(obs, training_risk());
}

envs::Action DqnAgent::act(const envs::Observation& obs, ActMode mode) {
  if (mode == ActMode::Explore) return {static_cast<double>(act(obs, exploration()))};
  // Evaluation: greedy, or epsilon-greedy at eval_epsilon from the evaluation RNG (which
  // draws nothing when the epsilon is 0).
  const double eps = exploration_.eval_epsilon;
  std::uniform_real_distribution<double> u(0.0, 1.0);
  if (eps > 0 && u(eval_rng_) < eps) {
    std::uniform_int_distribution<int64_t> pick(0, num_actions_ - 1);
    return {static_cast<double>(pick(eval_rng_))};
  }
  return {static_cast<double>(greedy(obs))};
}

double DqnAgent::exploration() const { return config::epsilon_at(exploration_, steps_, episodes_); }

void DqnAgent::observe(const envs::Observation& obs, const envs::Action& action, double reward,
                       const envs::Observation& next_obs, bool terminated) {
  TORCH_CHECK(action.size() == 1, "DqnAgent: an action is one index, got ", action.size(), " numbers");
  replay_.add(obs, action, reward, next_obs, terminated);
  ++steps_;
}

bool DqnAgent::ready() const {
  return replay_.size() >= std::max(config_.learning_starts, config_.batch_size) && steps_ % config_.train_every == 0;
}

Tensor DqnAgent::td_target(const replay::Batch& b) {
  // a* = argmax of the target head's mean (of the online head's with agent.double_q, van
  // Hasselt et al. 2016), or of its agent.risk measure, so that the target is the return
  // distribution of the risk-sensitive greedy policy (as IQN's risk-sensitive agents do);
  // no bootstrap from terminal states (truncated transitions do bootstrap).
  torch::NoGradGuard ng;
  const Tensor next_features = target()->features(b.next_obs);
  heads::ReturnSamples next = target()->head->forward(next_features, heads::Pass::Target);
  Tensor chooser;
  const heads::RiskMeasure& risk = training_risk();
  if (risk.is_mean()) {
    chooser = config_.double_q ? online()->head->forward(online()->features(b.next_obs), heads::Pass::Act).mean
                               : next.mean;
  } else {
    chooser = config_.double_q ? online()->head->risk_value(online()->features(b.next_obs), risk)
                               : target()->head->risk_value(next_features, risk);
  }
  return bellman_target(b.rewards, b.terminated, config_.gamma, next.values, chooser);
}

UpdateStats DqnAgent::update() { return update(replay_.sample(config_.batch_size)); }

UpdateStats DqnAgent::update(const replay::Batch& b) {
  Tensor actions = b.actions.squeeze(1).to(torch::kLong);

  // Online distribution of the taken actions at the head's training fractions.
  QNetwork& net = online();
  Tensor features = net->features(b.obs);
  heads::ReturnSamples train = net->head->forward(features, heads::Pass::Train);
  Tensor pred = take_actions(train.values, actions);
  const Tensor target = td_target(b);

  Tensor loss = losses::batch_mean(net->head->loss(pred, train.taus, target));
  const double grad_norm = critic_->step(loss);
  const double loss_value = loss.item<double>();
  const double aux = critic_->auxiliary_step(features, actions, train);
  return finish_update(loss_value, grad_norm, aux, train.values, std::move(train.diagnostics));
}

UpdateStats DqnAgent::finish_update(double loss, double grad_norm, double aux_loss, const Tensor& values,
                                    std::vector<double> diagnostics) {
  UpdateStats stats;
  stats.grad_norm = grad_norm;
  stats.loss = loss;
  stats.auxiliary_loss = aux_loss;
  StatRow row(stat_specs_);
  row.set("loss", stats.loss).set("grad_norm", stats.grad_norm);
  if (critic_->has_auxiliary()) row.set("aux_loss", stats.auxiliary_loss);
  const std::vector<double> v = value_summary(values);  // mean, min, max, largest |value|
  row.set("q_mean", v[0]).set("q_min", v[1]).set("q_max", v[2]).set("q_absmax", v[3]);
  row.set_all(online()->head->diagnostic_specs(), diagnostics);
  stats.values = row.values();
  ++updates_;
  if (config_.target_update_tau > 0) {
    critic_->soft_update(config_.target_update_tau);
  } else if (updates_ % config_.target_update_interval == 0) {
    critic_->hard_update();
  }
  return stats;
}

bool DqnAgent::batchable() const {
  auto& self = const_cast<DqnAgent&>(*this);
  return fast_kernels() && nets::grouped_activation(self.online()->body->activation()) &&
         !self.online()->body->layer_norm() &&
         !self.online()->head->output_layers().empty() &&
         !critic_->has_auxiliary() && risk_.is_mean();
}

std::vector<UpdateStats> DqnAgent::update_population(const std::vector<DqnAgent*>& members) {
  const int64_t S = static_cast<int64_t>(members.size());
  if (S == 0) return {};
  DqnAgent& lead = *members[0];
  const DqnConfig& c = lead.config_;
  for (const DqnAgent* m : members) {
    if (!m->batchable()) {
      throw std::invalid_argument("update_population: head \"" + m->critic_->online()->head->config().kind +
                                  "\" with this configuration cannot be batched (DqnAgent::batchable)");
    }
    const DqnConfig& o = m->config_;
    if (o.batch_size != c.batch_size || o.gamma != c.gamma || o.double_q != c.double_q || o.hidden != c.hidden ||
        m->num_actions_ != lead.num_actions_ || m->obs_dim_ != lead.obs_dim_) {
      throw std::invalid_argument("update_population: the members differ in their agent configuration");
    }
  }
  const int64_t B = c.batch_size;
  // Each member's batch from its own buffer (its own draws), stacked member after member.
  std::vector<Tensor> obs, next_obs, rewards, terminated, actions;
  for (DqnAgent* m : members) {
    replay::Batch b = m->replay_.sample(B);
    obs.push_back(b.obs);
    next_obs.push_back(b.next_obs);
    rewards.push_back(b.rewards);
    terminated.push_back(b.terminated);
    actions.push_back(b.actions);
  }
  const Tensor o = torch::cat(obs), no = torch::cat(next_obs), r = torch::cat(rewards), t = torch::cat(terminated);
  const Tensor a = torch::cat(actions).squeeze(1).to(torch::kLong);
  auto networks = [&](bool target) {
    std::vector<nets::GroupedMember> g;
    for (DqnAgent* m : members) {
      QNetwork& net = target ? m->target() : m->online();
      g.push_back({net->body->layers(), net->head->output_layers(), net->body->activation()});
    }
    return g;
  };
  const std::vector<nets::GroupedMember> online = networks(false);
  heads::HeadImpl& head = *lead.online()->head;
  // The Train pass, the target (as td_target makes it, mean risk) and the loss, on all rows.
  heads::ReturnSamples train = head.from_outputs(nets::grouped_forward(o, online, true), heads::Pass::Train, S);
  const Tensor pred = take_actions(train.values, a);
  Tensor target;
  {
    torch::NoGradGuard ng;
    heads::ReturnSamples next =
        head.from_outputs(nets::grouped_forward(no, networks(true), false), heads::Pass::Target, S);
    const Tensor chooser =
        c.double_q ? head.from_outputs(nets::grouped_forward(no, online, false), heads::Pass::Act, S).mean : next.mean;
    target = bellman_target(r, t, c.gamma, next.values, chooser);
  }
  // Each member's loss is the mean over its own rows; their sum's gradient is each member's
  // own loss's gradient on its own parameters.
  const Tensor losses = head.loss(pred, train.taus, target).view({S, B}).mean(1);
  for (DqnAgent* m : members) m->critic_->zero_grad_in_place();
  losses.sum().backward();
  const Tensor lv = losses.detach().to(torch::kDouble).contiguous();
  const size_t D = train.diagnostics.size() / static_cast<size_t>(S);
  std::vector<UpdateStats> out;
  for (int64_t s = 0; s < S; ++s) {
    DqnAgent& m = *members[s];
    const double norm = m.critic_->apply_gradients();
    std::vector<double> diag(train.diagnostics.begin() + s * D, train.diagnostics.begin() + (s + 1) * D);
    out.push_back(m.finish_update(lv.data_ptr<double>()[s], norm, 0.0, train.values.narrow(0, s * B, B), std::move(diag)));
  }
  return out;
}

Tensor DqnAgent::quantile_function(const Tensor& obs, const Tensor& taus) {
  torch::NoGradGuard ng;
  return online()->head->quantile_function(online()->features(obs.to(torch::kFloat32)), taus.to(torch::kFloat32));
}

Tensor DqnAgent::quantile_function(const Tensor& obs, const Tensor& actions, const Tensor& taus) {
  TORCH_CHECK(!actions.defined(), "DqnAgent: the critic covers every discrete action; pass no actions");
  return quantile_function(obs, taus);
}

Tensor DqnAgent::values(const Tensor& obs, const Tensor& actions) {
  TORCH_CHECK(!actions.defined(), "DqnAgent: the critic covers every discrete action; pass no actions");
  return q_values(obs);
}

Tensor DqnAgent::q_values(const Tensor& obs) {
  torch::NoGradGuard ng;
  return online()->head->forward(online()->features(obs.to(torch::kFloat32)), heads::Pass::Act).mean;
}

Agent::CriticView DqnAgent::critic_view(const Tensor& obs, const Tensor&) {
  QNetwork& net = critic_->online();
  return {net->features(obs.to(torch::kFloat32)), net->head};
}

void DqnAgent::save_policy(torch::serialize::OutputArchive& ar) const { critic_->save_online(ar); }

void DqnAgent::load_policy(torch::serialize::InputArchive& ar) { critic_->load_online(ar); }

void DqnAgent::save(torch::serialize::OutputArchive& ar) const {
  critic_->save(ar);  // online, target, optimizer (and aux_optimizer)
  torch::serialize::OutputArchive rep;
  replay_.save(rep);
  ar.write("replay", rep);
  save_rng(ar, "explore_rng", explore_rng_);
  ar.write("updates", torch::tensor({updates_}, torch::kLong));
}

void DqnAgent::load(torch::serialize::InputArchive& ar) {
  critic_->load(ar);
  torch::serialize::InputArchive rep;
  ar.read("replay", rep);
  replay_.load(rep);
  load_rng(ar, "explore_rng", explore_rng_);
  Tensor u;
  ar.read("updates", u);
  updates_ = u.item<int64_t>();
}

}  // namespace splinerl::agents
