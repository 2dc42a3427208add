#include "splinerl/nets/actor.h"
#include "splinerl/common/kernels.h"

#include <torch/csrc/autograd/function.h>
#include <torch/csrc/autograd/functions/utils.h>

#include "actor_kernels.h"
#include "../common/nan_scan.h"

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

namespace {

using torch::Tensor;

bool has_nan(const Tensor& t) {
  const Tensor c = t.contiguous();
  return splinerl::has_nan(c.data_ptr<float>(), c.numel());
}

// The backward of sample_reference's graph after the two linear layers (about fifteen
// nodes), with the same roundings (actor_kernels.cpp); softplus's and tanh's backward stay
// ATen's calls on the same operands. In the reference, u's gradient arrives from three
// nodes: the log-probability's two (through log 2 - u and through -2 u, in either order)
// and then tanh's, whose node is older than every node of the log-probability, so that
// autograd's engine, which runs the newest ready node first, runs it last. So u's gradient
// is (the first two) + tanh's. Log sigma's two (the exp's and log N's -ls) add in either
// order.
struct SquashedGaussianBackward : public torch::autograd::Node {
  Tensor raw, std, eps, w, action;  // log sigma before the clamp, sigma, the noise, -2 u, tanh(u)
  int64_t action_version = 0;
  std::string name() const override { return "SquashedGaussianBackward"; }
  void release_variables() override {
    raw.reset();
    std.reset();
    eps.reset();
    w.reset();
    action.reset();
  }
  torch::autograd::variable_list apply(torch::autograd::variable_list&& grads) override {
    TORCH_CHECK(std.defined(), "GaussianActor: backward through the graph a second time; use retain_graph=true");
    TORCH_CHECK(static_cast<int64_t>(action._version()) == action_version,
                "GaussianActor: the sampled action was modified in place after the sample; its gradient needs it");
    const Tensor& ga = grads[0];
    const Tensor& glp = grads[1];
    if (!ga.defined() && !glp.defined()) return {Tensor(), Tensor()};
    const int64_t B = raw.size(0), A = raw.size(1), n = B * A;
    Tensor gu, lpg;
    if (glp.defined()) {
      gu = torch::empty({B, A}, raw.options());
      lpg = glp.contiguous();
      Tensor gsp = torch::empty({B, A}, raw.options());
      kernels::squashed_gaussian_log_prob_grads(lpg.data_ptr<float>(), B, A, gsp.data_ptr<float>(),
                                                gu.data_ptr<float>());
      const Tensor gw = at::softplus_backward(gsp, w, 1.0, 20.0);
      kernels::add_times_minus_two(gu.data_ptr<float>(), gw.data_ptr<float>(), n);
    }
    if (ga.defined()) {
      const Tensor gt = at::tanh_backward(ga, action).contiguous();
      if (gu.defined()) {
        kernels::add_in_place(gu.data_ptr<float>(), gt.data_ptr<float>(), n);
      } else {
        gu = gt;
      }
    }
    Tensor graw = torch::empty({B, A}, raw.options());
    kernels::squashed_gaussian_raw_grad(gu.data_ptr<float>(), eps.data_ptr<float>(), std.data_ptr<float>(),
                                        glp.defined() ? lpg.data_ptr<float>() : nullptr, raw.data_ptr<float>(), B, A,
                                        graw.data_ptr<float>());
    return {gu, graw};  // AddBackward0 hands mu u's gradient as it is
  }
};

}  // namespace

GaussianActorImpl::Sample GaussianActorImpl::sample(const torch::Tensor& obs) {
  const Tensor h = body_->forward(obs);
  const Tensor mu = mu_->forward(h);
  const Tensor raw = log_std_->forward(h);
  // NaN goes to the reference, whose vectorized clamp and sums give a NaN's bits their own way.
  if (!fast_kernels() || mu.scalar_type() != torch::kFloat32 || raw.scalar_type() != torch::kFloat32 || !mu.device().is_cpu() ||
      mu.dim() != 2 || mu.sizes() != raw.sizes() || has_nan(mu) || has_nan(raw)) {
    return sample_reference_from(mu, raw);
  }
  const bool need_grad = torch::autograd::compute_requires_grad(mu, raw);
  const int64_t B = mu.size(0), A = mu.size(1), n = B * A;
  Tensor m_c, r_c, sigma, eps, w, action, log_prob;
  {
    torch::NoGradGuard ng;
    m_c = mu.contiguous();
    r_c = raw.contiguous();
    const auto opts = mu.options();
    Tensor ls = torch::empty({B, A}, opts);
    kernels::log_std_clamp(r_c.data_ptr<float>(), n, ls.data_ptr<float>());
    sigma = at::exp(ls);
    eps = standard_normal_like(m_c);
    Tensor u = torch::empty({B, A}, opts), normal_terms = torch::empty({B, A}, opts);
    w = torch::empty({B, A}, opts);
    kernels::squashed_gaussian_terms(m_c.data_ptr<float>(), sigma.data_ptr<float>(), eps.data_ptr<float>(),
                                     ls.data_ptr<float>(), n, u.data_ptr<float>(), w.data_ptr<float>(),
                                     normal_terms.data_ptr<float>());
    action = at::tanh(u);
    const Tensor soft = at::softplus(w);
    Tensor correction_terms = torch::empty({B, A}, opts);
    kernels::squashed_gaussian_correction(u.data_ptr<float>(), soft.data_ptr<float>(), n,
                                          correction_terms.data_ptr<float>());
    log_prob = normal_terms.sum(-1) - correction_terms.sum(-1);
  }
  if (need_grad) {
    auto node = std::shared_ptr<SquashedGaussianBackward>(new SquashedGaussianBackward(), torch::autograd::deleteNode);
    node->set_next_edges(torch::autograd::collect_next_edges(mu, raw));
    node->raw = r_c.detach();
    node->std = sigma;
    node->eps = eps;
    node->w = w;
    node->action = action.detach();  // an alias without this node as history (no cycle)
    node->action_version = static_cast<int64_t>(action._version());
    torch::autograd::set_history(action, node);
    torch::autograd::set_history(log_prob, node);
  }
  return {action, log_prob};
}

GaussianActorImpl::Sample GaussianActorImpl::sample_reference(const torch::Tensor& obs) {
  const torch::Tensor h = body_->forward(obs);
  return sample_reference_from(mu_->forward(h), log_std_->forward(h));
}

GaussianActorImpl::Sample GaussianActorImpl::sample_reference_from(const torch::Tensor& mu, const torch::Tensor& raw) {
  // log sigma clamped to [-20, 2], as in Haarnoja et al.'s implementation.
  const torch::Tensor log_std = raw.clamp(-20.0, 2.0);
  const torch::Tensor std = log_std.exp();
  const torch::Tensor eps = standard_normal_like(mu);
  const torch::Tensor u = mu + std * eps;
  const torch::Tensor a = torch::tanh(u);
  // log N(u; mu, std) - sum log(1 - tanh(u)^2), the latter as 2 (log 2 - u - softplus(-2u)).
  const double half_log_2pi = 0.9189385332046727;
  const torch::Tensor log_normal = (-0.5 * eps.pow(2) - log_std - half_log_2pi).sum(-1);
  const torch::Tensor correction = (2.0 * (0.6931471805599453 - u - torch::softplus(-2.0 * u))).sum(-1);
  return {a, log_normal - correction};
}

torch::Tensor GaussianActorImpl::standard_normal_like(const torch::Tensor& t) {
  // randn_like is randn on the default generator: the same kernel, the same bits from the
  // same state.
  return generator_.defined() ? torch::randn(t.sizes(), generator_, t.options()) : torch::randn_like(t);
}

torch::Tensor GaussianActorImpl::mean_action(const torch::Tensor& obs) {
  return torch::tanh(mu_->forward(body_->forward(obs)));
}

}  // namespace splinerl::nets
