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

}  // namespace splinerl::nets
