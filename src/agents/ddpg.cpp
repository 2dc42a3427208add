#include "splinerl/agents/ddpg.h"

#include <algorithm>
#include <sstream>
#include <stdexcept>

#include "splinerl/agents/targets.h"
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
// The settings ContinuousAgent takes, from a configuration already checked.
ContinuousAgent::Shared shared_settings(const DdpgConfig& c) {
  return {"ddpg", c.replay_capacity, c.learning_starts, c.batch_size, c.train_every, c.random_steps, c.risk};
}
}  // namespace

DdpgAgent::DdpgAgent(const DdpgConfig& config, const heads::HeadConfig& head, int64_t obs_dim,
                     const envs::ActionSpace& space, uint64_t seed)
    : ContinuousAgent(shared_settings(check_config(config)), obs_dim, space, seed),
      config_(config),
      noise_(space.n, 0.0, config.ou_theta, config.ou_sigma, derive_seed(seed, 4)) {
  nets::DrawFrom draw(gen_);  // the networks' initial weights from the agent's own stream
  actor_ = nets::DeterministicActor(obs_dim, action_dim_, config.actor_hidden, config.activation);
  target_actor_ = nets::DeterministicActor(obs_dim, action_dim_, config.actor_hidden, config.activation);
  nets::hard_update(*target_actor_, *actor_);
  for (auto& p : target_actor_->parameters()) p.set_requires_grad(false);
  actor_optimizer_ = std::make_unique<nets::Adam>(actor_->parameters(), adam_options(config.actor_lr, config.adam_eps));
  CriticOptions co = critic_options(config.critic_hidden, config.activation, config.critic_lr, config.adam_eps,
                                    config.max_grad_norm, config.layer_norm);
  co.weight_decay = config.critic_weight_decay;
  critic_ = std::make_unique<Critic>(co, head);
  stat_specs_ = {{"loss", Reduce::Mean, "the critic's loss, mean over the batch"},
                 {"grad_norm", Reduce::MeanAndMax, "L2 norm of the critic's gradient before any clip"}};
  if (critic_->has_auxiliary()) stat_specs_.push_back({"aux_loss", Reduce::Mean, "loss of the head's auxiliary network"});
  stat_specs_.push_back({"actor_loss", Reduce::Mean, "minus the critic's mean (or agent.risk measure) at (s, mu(s)), over the batch"});
  declare_value_watch();
}

envs::Action DdpgAgent::act(const envs::Observation& obs, ActMode mode) {
  const Tensor o = obs_tensor(obs);
  if (auto warm = warm_up_action(mode)) return *warm;
  std::vector<double> u(action_dim_);
  {
    torch::NoGradGuard ng;
    const Tensor a = actor_->forward(o).to(torch::kDouble).contiguous();
    for (int64_t i = 0; i < action_dim_; ++i) u[i] = a.data_ptr<double>()[i];
  }
  if (mode == ActMode::Explore) {
    const auto& n = noise_.sample();
    for (int64_t i = 0; i < action_dim_; ++i) u[i] += n[i];
  }
  return box_.to_task(u);
}

void DdpgAgent::end_episode() { noise_.reset(); }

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
  StatRow row(stat_specs_);
  UpdateStats stats = critic_step(b, &row);
  row.set("actor_loss", actor_step(b));
  // Soft target updates (A.3: sigma = 0.001).
  critic_->soft_update(config_.tau);
  nets::soft_update(*target_actor_, *actor_, config_.tau);
  ++updates_;
  stats.values = row.values();
  return stats;
}

UpdateStats DdpgAgent::critic_step(const replay::Batch& b, StatRow* row) {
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
  if (row) {
    row->set("loss", stats.loss).set("grad_norm", stats.grad_norm);
    if (critic_->has_auxiliary()) row->set("aux_loss", stats.auxiliary_loss);
    set_value_watch(*row, train.values, train.diagnostics);
  }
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
