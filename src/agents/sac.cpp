#include "splinerl/agents/sac.h"

#include <sstream>
#include <stdexcept>

#include "splinerl/agents/targets.h"
#include "splinerl/config/config.h"

namespace splinerl::agents {

using torch::Tensor;

ValueNetworkImpl::ValueNetworkImpl(int64_t obs_dim, const std::vector<int64_t>& hidden, const std::string& activation) {
  body_ = register_module("body", nets::Mlp(obs_dim, hidden, activation));
  out_ = register_module("out", torch::nn::Linear(body_->output_dim(), 1));
}

Tensor ValueNetworkImpl::forward(const Tensor& obs) { return out_->forward(body_->forward(obs)).squeeze(-1); }

namespace {
const SacConfig& check_config(const SacConfig& c) {
  try {
    config::check_agent_config(c);  // the [agent] keys' declared ranges
  } catch (const config::ConfigError& e) {
    throw std::invalid_argument(e.what());
  }
  return c;
}
// The settings ContinuousAgent takes, from a configuration already checked.
ContinuousAgent::Shared shared_settings(const SacConfig& c) {
  return {"sac", c.replay_capacity, c.learning_starts, c.batch_size, c.train_every, c.random_steps, c.risk};
}
}  // namespace

SacAgent::SacAgent(const SacConfig& config, const heads::HeadConfig& head, int64_t obs_dim,
                   const envs::ActionSpace& space, uint64_t seed)
    : ContinuousAgent(shared_settings(check_config(config)), obs_dim, space, seed),
      config_(config),
      paper_(config.variant == "paper"),
      target_entropy_(-config.target_entropy_scale * static_cast<double>(space.n)) {
  nets::DrawFrom draw(gen_);  // the networks' initial weights from the agent's own stream
  actor_ = nets::GaussianActor(obs_dim, action_dim_, config.actor_hidden, config.activation);
  actor_->set_generator(gen_);
  actor_optimizer_ = std::make_unique<nets::Adam>(actor_->parameters(), adam_options(config.actor_lr, config.adam_eps));
  const CriticOptions co = critic_options(config.critic_hidden, config.activation, config.critic_lr, config.adam_eps,
                                          config.max_grad_norm, config.layer_norm);
  for (auto& c : critics_) c = std::make_unique<Critic>(co, head);
  if (paper_) {
    value_ = ValueNetwork(obs_dim, config.critic_hidden, config.activation);
    target_value_ = ValueNetwork(obs_dim, config.critic_hidden, config.activation);
    nets::hard_update(*target_value_, *value_);
    for (auto& p : target_value_->parameters()) p.set_requires_grad(false);
    value_optimizer_ = std::make_unique<nets::Adam>(value_->parameters(), adam_options(config.critic_lr, config.adam_eps));
  }
  log_alpha_ = torch::full({1}, std::log(config.initial_alpha), torch::kFloat32).requires_grad_(true);
  alpha_optimizer_ = std::make_unique<nets::Adam>(std::vector<Tensor>{log_alpha_}, adam_options(config.alpha_lr, config.adam_eps));
  stat_specs_ = {{"loss", Reduce::Mean, "the two critics' losses, averaged"},
                 {"grad_norm", Reduce::MeanAndMax, "L2 norm of critic 1's gradient before any clip"}};
  if (critics_[0]->has_auxiliary()) stat_specs_.push_back({"aux_loss", Reduce::Mean, "critic 1's auxiliary network loss"});
  if (paper_) stat_specs_.push_back({"value_loss", Reduce::Mean, "the value network's loss"});
  stat_specs_.push_back({"actor_loss", Reduce::Mean, "alpha log pi - min_i E[Z_i] (or min_i of agent.risk), over the batch"});
  stat_specs_.push_back({"alpha", Reduce::Mean, "the temperature"});
  stat_specs_.push_back({"entropy", Reduce::Mean, "-log pi(a|s) of the batch's policy samples"});
  declare_value_watch();
}

double SacAgent::exploration() const { return warming_up() ? 1.0 : alpha(); }

envs::Action SacAgent::act(const envs::Observation& obs, ActMode mode) {
  const Tensor o = obs_tensor(obs);
  if (auto warm = warm_up_action(mode)) return *warm;
  torch::NoGradGuard ng;
  const Tensor a =
      (mode == ActMode::Explore ? actor_->sample(o).action : actor_->mean_action(o)).to(torch::kDouble).contiguous();
  return box_.to_task(std::vector<double>(a.data_ptr<double>(), a.data_ptr<double>() + action_dim_));
}

Tensor SacAgent::min_value(const Tensor& obs, const Tensor& a, const heads::RiskMeasure& risk) {
  const Tensor in = critic_input(obs, a);
  Tensor m[2];
  for (int i = 0; i < 2; ++i) {
    QNetwork& net = critics_[i]->online();
    const Tensor f = net->features(in);
    m[i] = (risk.is_mean() ? net->head->forward(f, heads::Pass::Act).mean : net->head->risk_value(f, risk)).select(1, 0);
  }
  return torch::min(m[0], m[1]);
}

Tensor SacAgent::critic_target(const replay::Batch& b) {
  torch::NoGradGuard ng;
  if (paper_) return value_bootstrap_target(b.rewards, b.terminated, config_.gamma, target_value_->forward(b.next_obs));
  const auto next = actor_->sample(b.next_obs);
  const Tensor in = critic_input(b.next_obs, next.action);
  heads::ReturnSamples z[2];
  for (int i = 0; i < 2; ++i) {
    QNetwork& tgt = critics_[i]->target();
    z[i] = tgt->head->forward(tgt->features(in), heads::Pass::Target);
  }
  // Per row, the target critic with the smaller mean (clipped double Q on distributions).
  const Tensor pick = (z[1].mean.select(1, 0) < z[0].mean.select(1, 0)).unsqueeze(1);
  const Tensor samples = torch::where(pick, z[1].values.select(1, 0), z[0].values.select(1, 0));
  const double alpha = log_alpha_.exp().item<double>();
  return soft_bellman_target(b.rewards, b.terminated, config_.gamma, samples, next.log_prob, alpha);
}

Tensor SacAgent::value_target(const Tensor& obs) {
  torch::NoGradGuard ng;
  const double alpha = log_alpha_.exp().item<double>();
  const auto s = actor_->sample(obs);
  return soft_value_target(min_value(obs, s.action, heads::RiskMeasure{}), s.log_prob, alpha);
}

UpdateStats SacAgent::update() { return update(replay_.sample(config_.batch_size)); }

UpdateStats SacAgent::update(const replay::Batch& b) {
  const double alpha = log_alpha_.exp().item<double>();
  UpdateStats stats;
  double value_loss = 0.0;
  // Algorithm 4 line 10: the value network, towards min_i E[Z_i(s, a)] - alpha log pi(a|s).
  if (paper_) {
    const Tensor v_target = value_target(b.obs);
    const Tensor loss = 0.5 * (value_->forward(b.obs) - v_target).pow(2).mean();
    value_optimizer_->zero_grad();
    loss.backward();
    value_optimizer_->step();
    value_loss = loss.item<double>();
  }
  // Line 11: each critic's head loss towards the target samples.
  const Tensor target = critic_target(b);
  const Tensor zeros = torch::zeros({b.obs.size(0)}, torch::kLong);
  const Tensor in = critic_input(b.obs, b.actions);
  heads::ReturnSamples first;
  double loss_sum = 0.0;
  for (int i = 0; i < 2; ++i) {
    QNetwork& net = critics_[i]->online();
    const Tensor features = net->features(in);
    heads::ReturnSamples train = net->head->forward(features, heads::Pass::Train);
    const Tensor loss = net->head->loss(train.values.select(1, 0), train.taus, target).mean();
    const double norm = critics_[i]->step(loss, i == 0);  // only critic 1's norm is logged
    const double aux = critics_[i]->auxiliary_step(features, zeros, train);
    loss_sum += loss.item<double>();
    if (i == 0) {
      stats.grad_norm = norm;
      stats.auxiliary_loss = aux;
      first = train;
    }
  }
  stats.loss = 0.5 * loss_sum;
  // Line 12: the policy, reparameterized through the (just updated) critics; with
  // agent.risk it maximizes the critics' risk measure instead of their mean (the value
  // network's target and the twin variant's choice of target critic keep the mean).
  const auto s = actor_->sample(b.obs);
  const Tensor actor_loss = (alpha * s.log_prob - min_value(b.obs, s.action, risk_)).mean();
  actor_optimizer_->zero_grad();
  // The policy's gradients only: through the critics to the action, not into their weights.
  torch::autograd::backward({actor_loss}, {}, c10::nullopt, false, actor_->parameters());
  actor_optimizer_->step();
  // The temperature (Haarnoja et al. 2018b, Eq. 18), towards the target entropy.
  const Tensor log_prob = s.log_prob.detach();
  const Tensor alpha_loss = -(log_alpha_ * (log_prob + target_entropy_)).mean();
  alpha_optimizer_->zero_grad();
  alpha_loss.backward();
  alpha_optimizer_->step();
  // Line 13: soft target updates.
  if (paper_) {
    nets::soft_update(*target_value_, *value_, config_.tau);
  } else {
    for (auto& c : critics_) c->soft_update(config_.tau);
  }
  ++updates_;

  StatRow row(stat_specs_);
  row.set("loss", stats.loss).set("grad_norm", stats.grad_norm);
  if (critics_[0]->has_auxiliary()) row.set("aux_loss", stats.auxiliary_loss);
  if (paper_) row.set("value_loss", value_loss);
  row.set("actor_loss", actor_loss.item<double>()).set("alpha", alpha).set("entropy", -log_prob.mean().item<double>());
  set_value_watch(row, first.values, first.diagnostics);
  stats.values = row.values();
  return stats;
}

void SacAgent::save(torch::serialize::OutputArchive& ar) const {
  torch::serialize::OutputArchive actor, actor_opt, alpha_opt, rep;
  actor_->save(actor);
  ar.write("actor", actor);
  actor_optimizer_->save(actor_opt);
  ar.write("actor_optimizer", actor_opt);
  for (int i = 0; i < 2; ++i) {
    torch::serialize::OutputArchive c;
    critics_[i]->save(c);
    ar.write("critic" + std::to_string(i + 1), c);
  }
  if (paper_) {
    torch::serialize::OutputArchive v, tv, vo;
    value_->save(v);
    ar.write("value", v);
    target_value_->save(tv);
    ar.write("target_value", tv);
    value_optimizer_->save(vo);
    ar.write("value_optimizer", vo);
  }
  ar.write("log_alpha", log_alpha_.detach().clone());
  alpha_optimizer_->save(alpha_opt);
  ar.write("alpha_optimizer", alpha_opt);
  replay_.save(rep);
  ar.write("replay", rep);
  save_rng(ar, "explore_rng", explore_rng_);
  ar.write("counters", torch::tensor({updates_, steps_}, torch::kLong));
}

void SacAgent::load(torch::serialize::InputArchive& ar) {
  torch::serialize::InputArchive actor, actor_opt, alpha_opt, rep;
  ar.read("actor", actor);
  actor_->load(actor);
  ar.read("actor_optimizer", actor_opt);
  actor_optimizer_->load(actor_opt);
  for (int i = 0; i < 2; ++i) {
    torch::serialize::InputArchive c;
    ar.read("critic" + std::to_string(i + 1), c);
    critics_[i]->load(c);
  }
  if (paper_) {
    torch::serialize::InputArchive v, tv, vo;
    ar.read("value", v);
    value_->load(v);
    ar.read("target_value", tv);
    target_value_->load(tv);
    ar.read("value_optimizer", vo);
    value_optimizer_->load(vo);
  }
  Tensor la;
  ar.read("log_alpha", la);
  {
    torch::NoGradGuard ng;
    log_alpha_.copy_(la);
  }
  ar.read("alpha_optimizer", alpha_opt);
  alpha_optimizer_->load(alpha_opt);
  ar.read("replay", rep);
  replay_.load(rep);
  load_rng(ar, "explore_rng", explore_rng_);
  Tensor c;
  ar.read("counters", c);
  updates_ = c[0].item<int64_t>();
  steps_ = c[1].item<int64_t>();
}

}  // namespace splinerl::agents
