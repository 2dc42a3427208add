// What DDPG and SAC share: see include/splinerl/agents/continuous.h.
#include "splinerl/agents/continuous.h"

#include <algorithm>

namespace splinerl::agents {

using torch::Tensor;

ContinuousAgent::ContinuousAgent(const Shared& shared, int64_t obs_dim, const envs::ActionSpace& space, uint64_t seed)
    : shared_(shared),
      obs_dim_(obs_dim),
      box_(space, shared.name),
      action_dim_(space.n),
      space_(space),
      replay_(shared.replay_capacity, obs_dim, space.n, derive_seed(seed, 1)),
      explore_rng_(derive_seed(seed, 2)),
      risk_(heads::parse_risk(shared.risk)),
      gen_(nets::make_generator(derive_seed(seed, 3))) {}

void ContinuousAgent::observe(const envs::Observation& obs, const envs::Action& action, double reward,
                              const envs::Observation& next_obs, bool terminated) {
  TORCH_CHECK(static_cast<int64_t>(action.size()) == action_dim_, shared_.name, ": the action has ", action.size(),
              " numbers, the task's have ", action_dim_);
  replay_.add(obs, box_.to_unit(action), reward, next_obs, terminated);
  ++steps_;
}

bool ContinuousAgent::ready() const {
  return replay_.size() >= std::max(shared_.learning_starts, shared_.batch_size) && steps_ % shared_.train_every == 0;
}

Tensor ContinuousAgent::quantile_function(const Tensor& obs, const Tensor& actions, const Tensor& taus) {
  torch::NoGradGuard ng;
  const Tensor o = obs.to(torch::kFloat32);
  const Tensor a = actions.defined() ? box_.to_unit(actions.to(torch::kFloat32)) : policy_actions(o);
  QNetwork& net = first_critic().online();
  return net->head->quantile_function(net->features(critic_input(o, a)), taus.to(torch::kFloat32));
}

Tensor ContinuousAgent::values(const Tensor& obs, const Tensor& actions) {
  torch::NoGradGuard ng;
  const Tensor o = obs.to(torch::kFloat32);
  const Tensor a = actions.defined() ? box_.to_unit(actions.to(torch::kFloat32)) : policy_actions(o);
  QNetwork& net = first_critic().online();
  return net->head->forward(net->features(critic_input(o, a)), heads::Pass::Act).mean;
}

Agent::CriticView ContinuousAgent::critic_view(const Tensor& obs, const Tensor& unit_actions) {
  const Tensor o = obs.to(torch::kFloat32);
  Tensor a;
  {
    torch::NoGradGuard ng;
    a = unit_actions.defined() ? unit_actions.to(torch::kFloat32) : policy_actions(o);
  }
  QNetwork& net = first_critic().online();
  return {net->features(critic_input(o, a)), net->head};
}

void ContinuousAgent::save_policy(torch::serialize::OutputArchive& ar) const {
  torch::serialize::OutputArchive actor, critic;
  policy().save(actor);
  ar.write("actor", actor);
  first_critic().save_online(critic);
  ar.write("critic", critic);
}

void ContinuousAgent::load_policy(torch::serialize::InputArchive& ar) {
  torch::serialize::InputArchive actor, critic;
  ar.read("actor", actor);
  policy().load(actor);
  // best.pt (save_policy) names the critic "critic"; SAC's full checkpoint (save, latest.pt)
  // "critic1". Both hold its online network under "online".
  if (!ar.try_read("critic", critic)) ar.read("critic1", critic);
  first_critic().load_online(critic);
}

CriticOptions ContinuousAgent::critic_options(const std::vector<int64_t>& hidden, const std::string& activation,
                                              double lr, double adam_eps, double max_grad_norm, bool layer_norm) const {
  CriticOptions co;
  co.input_dim = obs_dim_ + action_dim_;
  co.num_actions = 1;
  co.hidden = hidden;
  co.activation = activation;
  co.lr = lr;
  co.adam_eps = adam_eps;
  co.max_grad_norm = max_grad_norm;
  co.layer_norm = layer_norm;
  co.generator = gen_;
  return co;
}

Tensor ContinuousAgent::obs_tensor(const envs::Observation& obs) const {
  TORCH_CHECK(static_cast<int64_t>(obs.size()) == obs_dim_, "observation has ", obs.size(),
              " elements, the agent expects ", obs_dim_);
  Tensor o = torch::empty({1, obs_dim_}, torch::kFloat32);
  for (int64_t i = 0; i < obs_dim_; ++i) o[0][i] = static_cast<float>(obs[i]);
  return o;
}

std::optional<envs::Action> ContinuousAgent::warm_up_action(ActMode mode) {
  if (mode == ActMode::Explore && warming_up()) return box_.to_task(box_.random_unit(explore_rng_));
  return std::nullopt;
}

void ContinuousAgent::declare_value_watch() {
  stat_specs_.push_back({"q_mean", Reduce::Mean, "mean predicted value (the first critic's Train pass: all states and quantiles)"});
  stat_specs_.push_back({"q_min", Reduce::Min, "smallest predicted value"});
  stat_specs_.push_back({"q_max", Reduce::Max, "largest predicted value"});
  stat_specs_.push_back({"q_absmax", Reduce::Max, "largest absolute predicted value"});
  for (auto& d : first_critic().online()->head->diagnostic_specs()) stat_specs_.push_back(d);
}

void ContinuousAgent::set_value_watch(StatRow& row, const Tensor& train_values, const std::vector<double>& diagnostics) const {
  const std::vector<double> v = value_summary(train_values);  // mean, min, max, largest |value|
  row.set("q_mean", v[0]).set("q_min", v[1]).set("q_max", v[2]).set("q_absmax", v[3]);
  row.set_all(const_cast<ContinuousAgent*>(this)->first_critic().online()->head->diagnostic_specs(), diagnostics);
}

}  // namespace splinerl::agents
