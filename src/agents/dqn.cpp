#include "splinerl/agents/dqn.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace splinerl::agents {

using torch::Tensor;

uint64_t derive_seed(uint64_t seed, uint64_t stream) {
  uint64_t z = seed + 0x9E3779B97F4A7C15ULL * (stream + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

QNetworkImpl::QNetworkImpl(int64_t obs_dim, int64_t num_actions, const std::vector<int64_t>& hidden,
                           const heads::HeadConfig& head_config, const std::string& activation) {
  body = register_module("body", nets::Mlp(obs_dim, hidden, activation));
  head = register_module("head", heads::make_head(head_config, body->output_dim(), num_actions));
}

namespace {
void check_config(const DqnConfig& c) {
  auto fail = [](const std::string& m) { throw std::invalid_argument(m); };
  if (!(c.gamma >= 0 && c.gamma <= 1)) fail("agent.gamma must be in [0, 1]");
  if (!(c.lr > 0)) fail("agent.lr must be > 0");
  if (!(c.adam_eps > 0)) fail("agent.adam_eps must be > 0");
  if (c.batch_size < 1) fail("agent.batch_size must be >= 1");
  if (c.learning_starts < 1) fail("agent.learning_starts must be >= 1");
  if (c.train_every < 1) fail("agent.train_every must be >= 1");
  if (c.target_update_interval < 1) fail("agent.target_update_interval must be >= 1");
  if (!(c.max_grad_norm >= 0)) fail("agent.max_grad_norm must be >= 0");
}
}  // namespace

DqnAgent::DqnAgent(const DqnConfig& config, const heads::HeadConfig& head, int64_t obs_dim,
                   int64_t num_actions, uint64_t seed, const config::ExplorationSection& exploration)
    : config_((check_config(config), config)),
      exploration_(exploration),
      obs_dim_(obs_dim),
      num_actions_(num_actions),
      replay_(config.replay_capacity, obs_dim, 1, derive_seed(seed, 1)),
      explore_rng_(derive_seed(seed, 2)),
      eval_rng_(derive_seed(seed, 2)) {
  space_.kind = envs::ActionSpace::Kind::Discrete;
  space_.n = static_cast<int>(num_actions);
  torch::manual_seed(derive_seed(seed, 3));
  online_ = QNetwork(obs_dim, num_actions, config.hidden, head, config.activation);
  target_ = QNetwork(obs_dim, num_actions, config.hidden, head, config.activation);
  nets::hard_update(*target_, *online_);
  for (auto& p : target_->parameters()) p.set_requires_grad(false);
  // The body and the head's main parameters go to Adam; an auxiliary network (FQF's
  // fraction proposal) gets its own RMSProp (Appendix A.2).
  std::vector<Tensor> main = online_->body->parameters();
  for (auto& p : online_->head->main_parameters()) main.push_back(p);
  optimizer_ = std::make_unique<torch::optim::Adam>(main, torch::optim::AdamOptions(config.lr).eps(config.adam_eps));
  auto aux = online_->head->auxiliary_parameters();
  if (!aux.empty()) {
    aux_optimizer_ = std::make_unique<torch::optim::RMSprop>(aux, torch::optim::RMSpropOptions(online_->head->auxiliary_lr()));
  }
  stat_specs_ = {{"loss", Reduce::Mean, "the head's loss, mean over the batch"},
                 {"grad_norm", Reduce::MeanAndMax, "L2 norm of the main gradient before any clip"}};
  if (aux_optimizer_) stat_specs_.push_back({"aux_loss", Reduce::Mean, "loss of the head's auxiliary network"});
  stat_specs_.push_back({"q_mean", Reduce::Mean, "mean predicted value (all states, actions, quantiles of the batch)"});
  stat_specs_.push_back({"q_min", Reduce::Min, "smallest predicted value"});
  stat_specs_.push_back({"q_max", Reduce::Max, "largest predicted value"});
  stat_specs_.push_back({"q_absmax", Reduce::Max, "largest absolute predicted value"});
  for (auto& d : online_->head->diagnostic_specs()) stat_specs_.push_back(d);
}

namespace {
// Mean, min, max and largest absolute value of a tensor's elements.
std::array<double, 4> value_summary(const Tensor& values) {
  const Tensor c = values.detach().to(torch::kDouble).contiguous();
  const double* p = c.data_ptr<double>();
  const int64_t n = c.numel();
  double sum = 0.0, lo = INFINITY, hi = -INFINITY;
  for (int64_t i = 0; i < n; ++i) {
    sum += p[i];
    lo = std::min(lo, p[i]);
    hi = std::max(hi, p[i]);
  }
  return {sum / static_cast<double>(n), lo, hi, std::max(std::abs(lo), std::abs(hi))};
}
}  // namespace

Tensor DqnAgent::obs_tensor(const std::vector<double>& obs) const {
  TORCH_CHECK(static_cast<int64_t>(obs.size()) == obs_dim_, "observation has ", obs.size(),
              " elements, the agent expects ", obs_dim_);
  Tensor t = torch::empty({1, obs_dim_}, torch::kFloat32);
  float* p = t.data_ptr<float>();
  for (int64_t i = 0; i < obs_dim_; ++i) p[i] = static_cast<float>(obs[i]);
  return t;
}

int64_t DqnAgent::greedy(const std::vector<double>& obs) {
  torch::NoGradGuard ng;
  Tensor f = online_->features(obs_tensor(obs));
  return online_->head->forward(f, heads::Pass::Act).mean.argmax(1).item<int64_t>();
}

int64_t DqnAgent::act(const std::vector<double>& obs, double epsilon) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  if (u(explore_rng_) < epsilon) {
    std::uniform_int_distribution<int64_t> pick(0, num_actions_ - 1);
    return pick(explore_rng_);
  }
  return greedy(obs);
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

Tensor bellman_target(const Tensor& rewards, const Tensor& terminated, double gamma, const Tensor& next_values,
                      const Tensor& chooser) {
  TORCH_CHECK(next_values.dim() == 3, "bellman_target: next_values must be [B, A, M], got ", next_values.sizes());
  const int64_t B = next_values.size(0), A = next_values.size(1), M = next_values.size(2);
  TORCH_CHECK(chooser.dim() == 2 && chooser.size(0) == B && chooser.size(1) == A,
              "bellman_target: chooser must be [B, A] = [", B, ", ", A, "], got ", chooser.sizes());
  TORCH_CHECK(rewards.dim() == 1 && rewards.size(0) == B && terminated.dim() == 1 && terminated.size(0) == B,
              "bellman_target: rewards and terminated must be [B] = [", B, "], got ", rewards.sizes(), " and ",
              terminated.sizes());
  Tensor best = chooser.argmax(1).view({B, 1, 1}).expand({B, 1, M});
  Tensor z = next_values.gather(1, best).squeeze(1);
  return rewards.unsqueeze(1) + gamma * (1.0 - terminated).unsqueeze(1) * z;
}

Tensor DqnAgent::td_target(const replay::Batch& b) {
  // a* = argmax of the target head's mean (of the online head's with agent.double_q, van
  // Hasselt et al. 2016); no bootstrap from terminal states (truncated transitions do
  // bootstrap).
  torch::NoGradGuard ng;
  heads::ReturnSamples next = target_->head->forward(target_->features(b.next_obs), heads::Pass::Target);
  Tensor chooser = config_.double_q
                       ? online_->head->forward(online_->features(b.next_obs), heads::Pass::Act).mean
                       : next.mean;
  return bellman_target(b.rewards, b.terminated, config_.gamma, next.values, chooser);
}

UpdateStats DqnAgent::update() { return update(replay_.sample(config_.batch_size)); }

UpdateStats DqnAgent::update(const replay::Batch& b) {
  Tensor actions = b.actions.squeeze(1).to(torch::kLong);
  const int64_t B = actions.size(0);

  // Online distribution of the taken actions at the head's training fractions.
  Tensor features = online_->features(b.obs);
  heads::ReturnSamples online = online_->head->forward(features, heads::Pass::Train);
  const int64_t N = online.values.size(-1);
  Tensor pred = online.values.gather(1, actions.view({B, 1, 1}).expand({B, 1, N})).squeeze(1);
  const Tensor target = td_target(b);

  Tensor loss = online_->head->loss(pred, online.taus, target).mean();
  optimizer_->zero_grad();
  loss.backward();
  UpdateStats stats;
  const std::vector<Tensor>& params = optimizer_->param_groups()[0].params();
  if (config_.max_grad_norm > 0) {
    stats.grad_norm = torch::nn::utils::clip_grad_norm_(params, config_.max_grad_norm);  // the norm before clipping
  } else {
    stats.grad_norm = nets::grad_norm(params);
  }
  optimizer_->step();

  stats.loss = loss.item<double>();
  if (aux_optimizer_) {
    Tensor aux = online_->head->auxiliary_loss(features.detach(), actions, online).mean();
    aux_optimizer_->zero_grad();
    aux.backward();
    aux_optimizer_->step();
    stats.auxiliary_loss = aux.item<double>();
  }
  stats.values = {stats.loss, stats.grad_norm};
  if (aux_optimizer_) stats.values.push_back(stats.auxiliary_loss);
  for (double v : value_summary(online.values)) stats.values.push_back(v);
  for (double v : online.diagnostics) stats.values.push_back(v);
  TORCH_CHECK(stats.values.size() == stat_specs_.size(), "DqnAgent: the update has ", stats.values.size(),
              " statistics but declares ", stat_specs_.size(), " (the head's diagnostics do not match its specs)");
  if (++updates_ % config_.target_update_interval == 0) nets::hard_update(*target_, *online_);
  return stats;
}

Tensor DqnAgent::quantile_function(const Tensor& obs, const Tensor& taus) {
  torch::NoGradGuard ng;
  return online_->head->quantile_function(online_->features(obs.to(torch::kFloat32)), taus.to(torch::kFloat32));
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
  return online_->head->forward(online_->features(obs.to(torch::kFloat32)), heads::Pass::Act).mean;
}

void DqnAgent::save_policy(torch::serialize::OutputArchive& ar) const {
  torch::serialize::OutputArchive net;
  online_->save(net);
  ar.write("online", net);
}

void DqnAgent::load_policy(torch::serialize::InputArchive& ar) {
  torch::serialize::InputArchive net;
  ar.read("online", net);
  online_->load(net);
}

void DqnAgent::save(torch::serialize::OutputArchive& ar) const {
  save_policy(ar);
  torch::serialize::OutputArchive tgt, opt, rep;
  target_->save(tgt);
  ar.write("target", tgt);
  optimizer_->save(opt);
  ar.write("optimizer", opt);
  if (aux_optimizer_) {
    torch::serialize::OutputArchive aux;
    aux_optimizer_->save(aux);
    ar.write("aux_optimizer", aux);
  }
  replay_.save(rep);
  ar.write("replay", rep);
  std::ostringstream rng;
  rng << explore_rng_;
  ar.write("explore_rng", c10::IValue(rng.str()));
  ar.write("updates", torch::tensor({updates_}, torch::kLong));
}

void DqnAgent::load(torch::serialize::InputArchive& ar) {
  load_policy(ar);
  torch::serialize::InputArchive tgt, opt, rep;
  ar.read("target", tgt);
  target_->load(tgt);
  ar.read("optimizer", opt);
  optimizer_->load(opt);
  if (aux_optimizer_) {
    torch::serialize::InputArchive aux;
    ar.read("aux_optimizer", aux);
    aux_optimizer_->load(aux);
  }
  ar.read("replay", rep);
  replay_.load(rep);
  c10::IValue rng;
  ar.read("explore_rng", rng);
  std::istringstream in(rng.toStringRef());
  in >> explore_rng_;
  if (!in) throw std::runtime_error("checkpoint exploration RNG state is malformed");
  Tensor u;
  ar.read("updates", u);
  updates_ = u.item<int64_t>();
}

}  // namespace splinerl::agents
