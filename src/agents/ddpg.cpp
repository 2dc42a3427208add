#include "splinerl/agents/ddpg.h"

#include <algorithm>
#include <sstream>
#include <stdexcept>

#include "splinerl/agents/dqn.h"  // bellman_target
#include "splinerl/config/config.h"

namespace splinerl::agents {

using torch::Tensor;

namespace {
const DdpgConfig& check_config(const DdpgConfig& c) {
  auto fail = [](const std::string& m) { throw std::invalid_argument(m); };
  try {
    config::check_agent_config(c);  // the [agent] keys' declared ranges
  } catch (const config::ConfigError& e) {
    fail(e.what());
  }
  return c;
}
}  // namespace

DdpgAgent::DdpgAgent(const DdpgConfig& config, const heads::HeadConfig& head, int64_t obs_dim,
                     const envs::ActionSpace& space, uint64_t seed)
    : config_(check_config(config)),
      obs_dim_(obs_dim),
      box_(space, "ddpg"),
      action_dim_(space.n),
      space_(space),
      replay_(config.replay_capacity, obs_dim, space.n, derive_seed(seed, 1)),
      noise_(space.n, 0.0, config.ou_theta, config.ou_sigma, derive_seed(seed, 4)),
      explore_rng_(derive_seed(seed, 2)),
      risk_(heads::parse_risk(config_.risk)) {
  torch::manual_seed(derive_seed(seed, 3));
  actor_ = nets::DeterministicActor(obs_dim, action_dim_, config.actor_hidden, config.activation);
  target_actor_ = nets::DeterministicActor(obs_dim, action_dim_, config.actor_hidden, config.activation);
  nets::hard_update(*target_actor_, *actor_);
  for (auto& p : target_actor_->parameters()) p.set_requires_grad(false);
  actor_optimizer_ = std::make_unique<nets::FusedAdam>(actor_->parameters(), adam_options(config.actor_lr, config.adam_eps));
  CriticOptions co;
  co.input_dim = obs_dim + action_dim_;
  co.num_actions = 1;
  co.hidden = config.critic_hidden;
  co.activation = config.activation;
  co.lr = config.critic_lr;
  co.adam_eps = config.adam_eps;
  co.weight_decay = config.critic_weight_decay;
  co.max_grad_norm = config.max_grad_norm;
  co.layer_norm = config.layer_norm;
  critic_ = std::make_unique<Critic>(co, head);
  stat_specs_ = {{"loss", Reduce::Mean, "the critic's loss, mean over the batch"},
                 {"grad_norm", Reduce::MeanAndMax, "L2 norm of the critic's gradient before any clip"}};
  if (critic_->has_auxiliary()) stat_specs_.push_back({"aux_loss", Reduce::Mean, "loss of the head's auxiliary network"});
  stat_specs_.push_back({"actor_loss", Reduce::Mean, "minus the critic's mean (or agent.risk measure) at (s, mu(s)), over the batch"});
  stat_specs_.push_back({"q_mean", Reduce::Mean, "mean predicted value (all states and quantiles of the batch)"});
  stat_specs_.push_back({"q_min", Reduce::Min, "smallest predicted value"});
  stat_specs_.push_back({"q_max", Reduce::Max, "largest predicted value"});
  stat_specs_.push_back({"q_absmax", Reduce::Max, "largest absolute predicted value"});
  for (auto& d : critic_->online()->head->diagnostic_specs()) stat_specs_.push_back(d);
}

Tensor DdpgAgent::critic_input(const Tensor& obs, const Tensor& unit_actions) const {
  return torch::cat({obs, unit_actions}, 1);
}

envs::Action DdpgAgent::act(const envs::Observation& obs, ActMode mode) {
  TORCH_CHECK(static_cast<int64_t>(obs.size()) == obs_dim_, "observation has ", obs.size(),
              " elements, the agent expects ", obs_dim_);
  std::vector<double> u(action_dim_);
  if (mode == ActMode::Explore && steps_ < config_.random_steps) return box_.to_task(box_.random_unit(explore_rng_));
  {
    torch::NoGradGuard ng;
    Tensor o = torch::empty({1, obs_dim_}, torch::kFloat32);
    for (int64_t i = 0; i < obs_dim_; ++i) o[0][i] = static_cast<float>(obs[i]);
    const Tensor a = actor_->forward(o).to(torch::kDouble).contiguous();
    for (int64_t i = 0; i < action_dim_; ++i) u[i] = a.data_ptr<double>()[i];
  }
  if (mode == ActMode::Explore) {
    const auto& n = noise_.sample();
    for (int64_t i = 0; i < action_dim_; ++i) u[i] += n[i];
  }
  return box_.to_task(u);
}

void DdpgAgent::observe(const envs::Observation& obs, const envs::Action& action, double reward,
                        const envs::Observation& next_obs, bool terminated) {
  TORCH_CHECK(static_cast<int64_t>(action.size()) == action_dim_, "DdpgAgent: action has ", action.size(),
              " numbers, the task's have ", action_dim_);
  replay_.add(obs, box_.to_unit(action), reward, next_obs, terminated);
  ++steps_;
}

void DdpgAgent::end_episode() { noise_.reset(); }

bool DdpgAgent::ready() const {
  return replay_.size() >= std::max(config_.learning_starts, config_.batch_size) && steps_ % config_.train_every == 0;
}

Tensor DdpgAgent::critic_target(const replay::Batch& b) {
  torch::NoGradGuard ng;
  QNetwork& tgt = critic_->target();
  const Tensor next_a = target_actor_->forward(b.next_obs);
  heads::ReturnSamples next = tgt->head->forward(tgt->features(critic_input(b.next_obs, next_a)), heads::Pass::Target);
  // One action: a* is it (the chooser is a constant column).
  const Tensor chooser = torch::zeros({next.values.size(0), 1}, next.values.options());
  return bellman_target(b.rewards, b.terminated, config_.gamma, next.values, chooser);
}

UpdateStats DdpgAgent::update() { return update(replay_.sample(config_.batch_size)); }

UpdateStats DdpgAgent::update(const replay::Batch& b) {
  UpdateStats stats = critic_step(b);
  const double actor_loss = actor_step(b);
  // Soft target updates (A.3: sigma = 0.001).
  critic_->soft_update(config_.tau);
  nets::soft_update(*target_actor_, *actor_, config_.tau);
  ++updates_;
  // critic_step left loss, grad_norm, (aux_loss) and the value watch in place of the
  // actor's loss; put it after them.
  const size_t at = critic_->has_auxiliary() ? 3 : 2;
  stats.values.insert(stats.values.begin() + static_cast<std::ptrdiff_t>(at), actor_loss);
  TORCH_CHECK(stats.values.size() == stat_specs_.size(), "DdpgAgent: the update has ", stats.values.size(),
              " statistics but declares ", stat_specs_.size());
  return stats;
}

UpdateStats DdpgAgent::critic_step(const replay::Batch& b) {
  // Algorithms 1-3: the head's loss between Z(s, a) at its training fractions and
  // r + gamma (1 - terminated) Z'(s', mu'(s')).
  QNetwork& net = critic_->online();
  const Tensor features = net->features(critic_input(b.obs, b.actions));
  heads::ReturnSamples train = net->head->forward(features, heads::Pass::Train);
  const Tensor pred = train.values.select(1, 0);
  const Tensor target = critic_target(b);
  const Tensor loss = net->head->loss(pred, train.taus, target).mean();
  UpdateStats stats;
  stats.grad_norm = critic_->step(loss);
  stats.loss = loss.item<double>();
  const Tensor zeros = torch::zeros({b.obs.size(0)}, torch::kLong);
  stats.auxiliary_loss = critic_->auxiliary_step(features, zeros, train);
  stats.values = {stats.loss, stats.grad_norm};
  if (critic_->has_auxiliary()) stats.values.push_back(stats.auxiliary_loss);
  for (double v : value_summary(train.values)) stats.values.push_back(v);
  for (double v : train.diagnostics) stats.values.push_back(v);
  return stats;
}

double DdpgAgent::actor_step(const replay::Batch& b) {
  // Maximize the critic's mean at (s, mu(s)) (Algorithm 1 lines 16-18), or its agent.risk
  // measure. Only the actor steps, and only its gradients are computed: the backward pass
  // goes through the critic to the action but skips the critic's own weight gradients
  // (three of the update's 31 matrix products, bench/bench_agents.cpp).
  QNetwork& net = critic_->online();
  const Tensor f = net->features(critic_input(b.obs, actor_->forward(b.obs)));
  const Tensor q = risk_.is_mean() ? net->head->forward(f, heads::Pass::Act).mean : net->head->risk_value(f, risk_);
  const Tensor actor_loss = -q.mean();
  actor_optimizer_->zero_grad();
  torch::autograd::backward({actor_loss}, {}, c10::nullopt, false, actor_->parameters());
  actor_optimizer_->step();
  return actor_loss.item<double>();
}

Tensor DdpgAgent::quantile_function(const Tensor& obs, const Tensor& actions, const Tensor& taus) {
  torch::NoGradGuard ng;
  const Tensor o = obs.to(torch::kFloat32);
  const Tensor a = actions.defined() ? box_.to_unit(actions.to(torch::kFloat32)) : actor_->forward(o);
  QNetwork& net = critic_->online();
  return net->head->quantile_function(net->features(critic_input(o, a)), taus.to(torch::kFloat32));
}

Tensor DdpgAgent::values(const Tensor& obs, const Tensor& actions) {
  torch::NoGradGuard ng;
  const Tensor o = obs.to(torch::kFloat32);
  const Tensor a = actions.defined() ? box_.to_unit(actions.to(torch::kFloat32)) : actor_->forward(o);
  QNetwork& net = critic_->online();
  return net->head->forward(net->features(critic_input(o, a)), heads::Pass::Act).mean;
}

Agent::CriticView DdpgAgent::critic_view(const Tensor& obs, const Tensor& unit_actions) {
  const Tensor o = obs.to(torch::kFloat32);
  Tensor a;
  {
    torch::NoGradGuard ng;
    a = unit_actions.defined() ? unit_actions.to(torch::kFloat32) : actor_->forward(o);
  }
  QNetwork& net = critic_->online();
  return {net->features(critic_input(o, a)), net->head};
}

void DdpgAgent::save_policy(torch::serialize::OutputArchive& ar) const {
  torch::serialize::OutputArchive actor, critic;
  actor_->save(actor);
  ar.write("actor", actor);
  critic_->save_online(critic);
  ar.write("critic", critic);
}

void DdpgAgent::load_policy(torch::serialize::InputArchive& ar) {
  torch::serialize::InputArchive actor, critic;
  ar.read("actor", actor);
  actor_->load(actor);
  ar.read("critic", critic);
  critic_->load_online(critic);
}

void DdpgAgent::save(torch::serialize::OutputArchive& ar) const {
  torch::serialize::OutputArchive actor, target_actor, actor_opt, critic, rep;
  actor_->save(actor);
  ar.write("actor", actor);
  target_actor_->save(target_actor);
  ar.write("target_actor", target_actor);
  actor_optimizer_->save(actor_opt);
  ar.write("actor_optimizer", actor_opt);
  critic_->save(critic);
  ar.write("critic", critic);
  replay_.save(rep);
  ar.write("replay", rep);
  ar.write("noise", c10::IValue(noise_.save()));
  save_rng(ar, "explore_rng", explore_rng_);
  ar.write("counters", torch::tensor({updates_, steps_}, torch::kLong));
}

void DdpgAgent::load(torch::serialize::InputArchive& ar) {
  torch::serialize::InputArchive actor, target_actor, actor_opt, critic, rep;
  ar.read("actor", actor);
  actor_->load(actor);
  ar.read("target_actor", target_actor);
  target_actor_->load(target_actor);
  ar.read("actor_optimizer", actor_opt);
  actor_optimizer_->load(actor_opt);
  ar.read("critic", critic);
  critic_->load(critic);
  ar.read("replay", rep);
  replay_.load(rep);
  c10::IValue noise;
  ar.read("noise", noise);
  noise_.load(noise.toStringRef());
  load_rng(ar, "explore_rng", explore_rng_);
  Tensor c;
  ar.read("counters", c);
  updates_ = c[0].item<int64_t>();
  steps_ = c[1].item<int64_t>();
}

}  // namespace splinerl::agents
