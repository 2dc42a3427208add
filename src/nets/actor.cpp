#include "splinerl/nets/actor.h"

namespace splinerl::nets {

DeterministicActorImpl::DeterministicActorImpl(int64_t obs_dim, int64_t action_dim, const std::vector<int64_t>& hidden,
                                               const std::string& activation) {
  body_ = register_module("body", Mlp(obs_dim, hidden, activation));
  out_ = register_module("out", torch::nn::Linear(body_->output_dim(), action_dim));
  // The last layer starts small (Lillicrap et al. 2016, Section 7: U(-3e-3, 3e-3)), so the
  // first actions are near 0 rather than saturated.
  torch::NoGradGuard ng;
  out_->weight.uniform_(-3e-3, 3e-3);
  out_->bias.uniform_(-3e-3, 3e-3);
}

torch::Tensor DeterministicActorImpl::forward(const torch::Tensor& obs) { return torch::tanh(out_->forward(body_->forward(obs))); }

GaussianActorImpl::GaussianActorImpl(int64_t obs_dim, int64_t action_dim, const std::vector<int64_t>& hidden,
                                     const std::string& activation) {
  body_ = register_module("body", Mlp(obs_dim, hidden, activation));
  mu_ = register_module("mu", torch::nn::Linear(body_->output_dim(), action_dim));
  log_std_ = register_module("log_std", torch::nn::Linear(body_->output_dim(), action_dim));
}

GaussianActorImpl::Sample GaussianActorImpl::sample(const torch::Tensor& obs) {
  const torch::Tensor h = body_->forward(obs);
  const torch::Tensor mu = mu_->forward(h);
  // log sigma clamped to [-20, 2], as in Haarnoja et al.'s implementation.
  const torch::Tensor log_std = log_std_->forward(h).clamp(-20.0, 2.0);
  const torch::Tensor std = log_std.exp();
  const torch::Tensor eps = torch::randn_like(mu);
  const torch::Tensor u = mu + std * eps;
  const torch::Tensor a = torch::tanh(u);
  // log N(u; mu, std) - sum log(1 - tanh(u)^2), the latter as 2 (log 2 - u - softplus(-2u)).
  const double half_log_2pi = 0.9189385332046727;
  const torch::Tensor log_normal = (-0.5 * eps.pow(2) - log_std - half_log_2pi).sum(-1);
  const torch::Tensor correction = (2.0 * (0.6931471805599453 - u - torch::softplus(-2.0 * u))).sum(-1);
  return {a, log_normal - correction};
}

torch::Tensor GaussianActorImpl::mean_action(const torch::Tensor& obs) {
  return torch::tanh(mu_->forward(body_->forward(obs)));
}

}  // namespace splinerl::nets
