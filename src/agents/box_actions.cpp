#include "splinerl/agents/box_actions.h"

#include <stdexcept>

namespace splinerl::agents {

BoxActions::BoxActions(const envs::ActionSpace& space, const std::string& agent) {
  if (space.discrete()) {
    throw std::invalid_argument("run.agent = \"" + agent + "\" needs continuous actions (a Box), but the task has " +
                                std::to_string(space.n) + " discrete actions (use run.agent = \"dqn\")");
  }
  if (space.n < 1 || static_cast<int>(space.low.size()) != space.n || static_cast<int>(space.high.size()) != space.n) {
    throw std::invalid_argument(agent + ": the task's action box is malformed");
  }
  for (int i = 0; i < space.n; ++i) {
    if (!(space.high[i] > space.low[i])) throw std::invalid_argument(agent + ": the task's action bounds need low < high");
  }
  low_ = space.low;
  high_ = space.high;
  low_t_ = torch::tensor(low_, torch::kFloat32);
  high_t_ = torch::tensor(high_, torch::kFloat32);
}

torch::Tensor BoxActions::to_unit(const torch::Tensor& a) const { return (a - low_t_) / (high_t_ - low_t_) * 2.0 - 1.0; }

std::vector<double> BoxActions::to_task(const std::vector<double>& u) const {
  std::vector<double> a(u.size());
  for (size_t i = 0; i < u.size(); ++i) {
    const double c = std::clamp(u[i], -1.0, 1.0);
    a[i] = low_[i] + (c + 1.0) * 0.5 * (high_[i] - low_[i]);
  }
  return a;
}

std::vector<double> BoxActions::to_unit(const std::vector<double>& action) const {
  std::vector<double> u(action.size());
  for (size_t i = 0; i < action.size(); ++i) {
    const double a = std::clamp(action[i], low_[i], high_[i]);
    u[i] = (a - low_[i]) / (high_[i] - low_[i]) * 2.0 - 1.0;
  }
  return u;
}

std::vector<double> BoxActions::random_unit(std::mt19937_64& rng) const {
  std::vector<double> u(low_.size());
  for (auto& v : u) v = static_cast<double>(rng() >> 11) * 0x1.0p-53 * 2.0 - 1.0;
  return u;
}

}  // namespace splinerl::agents
