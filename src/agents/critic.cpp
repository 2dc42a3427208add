#include "splinerl/agents/critic.h"

#include <algorithm>
#include <cmath>

namespace splinerl::agents {

using torch::Tensor;

QNetworkImpl::QNetworkImpl(int64_t input_dim, int64_t num_actions, const std::vector<int64_t>& hidden,
                           const heads::HeadConfig& head_config, const std::string& activation, bool layer_norm) {
  body = register_module("body", nets::Mlp(input_dim, hidden, activation, layer_norm));
  head = register_module("head", heads::make_head(head_config, body->output_dim(), num_actions));
}

Critic::Critic(const CriticOptions& o, const heads::HeadConfig& head) : options_(o) {
  online_ = QNetwork(o.input_dim, o.num_actions, o.hidden, head, o.activation, o.layer_norm);
  target_ = QNetwork(o.input_dim, o.num_actions, o.hidden, head, o.activation, o.layer_norm);
  nets::hard_update(*target_, *online_);
  for (auto& p : target_->parameters()) p.set_requires_grad(false);
  if (o.generator.defined()) {
    online_->head->set_generator(o.generator);
    target_->head->set_generator(o.generator);
  }
  // The body and the head's main parameters go to Adam; an auxiliary network (FQF's
  // fraction proposal) gets its own RMSProp (Appendix A.2).
  std::vector<Tensor> main = online_->body->parameters();
  for (auto& p : online_->head->main_parameters()) main.push_back(p);
  nets::FusedAdamOptions adam;
  adam.lr = o.lr;
  adam.eps = o.adam_eps;
  adam.weight_decay = o.weight_decay;
  optimizer_ = std::make_unique<nets::Adam>(main, adam);
  auto aux = online_->head->auxiliary_parameters();
  if (!aux.empty()) {
    nets::FusedRmspropOptions rms;
    rms.lr = online_->head->auxiliary_lr();
    aux_optimizer_ = std::make_unique<nets::Rmsprop>(aux, rms);
  }
}

double Critic::step(const Tensor& loss, bool want_norm) {
  optimizer_->zero_grad();
  loss.backward();
  return apply_gradients(want_norm);
}

double Critic::apply_gradients(bool want_norm) {
  if (auto* fused = optimizer_->fused()) fused->flat().bind();  // the gradients into their slots (zero_grad released them)
  const std::vector<Tensor>& params = optimizer_->params();
  double norm = 0.0;
  if (options_.max_grad_norm > 0) {
    norm = torch::nn::utils::clip_grad_norm_(params, options_.max_grad_norm);  // the norm before clipping
  } else if (want_norm) {
    return optimizer_->step_with_grad_norm();
  }
  optimizer_->step();
  return norm;
}

double Critic::auxiliary_step(const Tensor& features, const Tensor& actions, const heads::ReturnSamples& train) {
  if (!aux_optimizer_) return 0.0;
  Tensor aux = online_->head->auxiliary_loss(features.detach(), actions, train).mean();
  aux_optimizer_->zero_grad();
  aux.backward();
  aux_optimizer_->step();
  return aux.item<double>();
}

void Critic::hard_update() { nets::hard_update(*target_, *online_); }
void Critic::soft_update(double tau) { nets::soft_update(*target_, *online_, tau); }

void Critic::save_online(torch::serialize::OutputArchive& ar) const {
  torch::serialize::OutputArchive net;
  online_->save(net);
  ar.write("online", net);
}

void Critic::load_online(torch::serialize::InputArchive& ar) {
  torch::serialize::InputArchive net;
  ar.read("online", net);
  online_->load(net);
}

void Critic::save(torch::serialize::OutputArchive& ar) const {
  save_online(ar);
  torch::serialize::OutputArchive tgt, opt;
  target_->save(tgt);
  ar.write("target", tgt);
  optimizer_->save(opt);
  ar.write("optimizer", opt);
  if (aux_optimizer_) {
    torch::serialize::OutputArchive aux;
    aux_optimizer_->save(aux);
    ar.write("aux_optimizer", aux);
  }
}

void Critic::load(torch::serialize::InputArchive& ar) {
  load_online(ar);
  torch::serialize::InputArchive tgt, opt;
  ar.read("target", tgt);
  target_->load(tgt);
  ar.read("optimizer", opt);
  optimizer_->load(opt);
  if (aux_optimizer_) {
    torch::serialize::InputArchive aux;
    ar.read("aux_optimizer", aux);
    aux_optimizer_->load(aux);
  }
}

namespace {

template <typename T>
std::vector<double> summary_of(const T* p, int64_t n) {
  double sum = 0.0, lo = INFINITY, hi = -INFINITY;
  for (int64_t i = 0; i < n; ++i) {
    const double v = static_cast<double>(p[i]);
    sum += v;
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  return {sum / static_cast<double>(n), lo, hi, std::max(std::abs(lo), std::abs(hi))};
}

}  // namespace

std::vector<double> value_summary(const Tensor& values) {
  // In double, element by element; a float32 tensor is read as it is (each element widened
  // exactly), without the copy a conversion to double would make.
  const Tensor v = values.detach();
  if (v.scalar_type() == torch::kFloat32 && v.device().is_cpu()) {
    const Tensor c = v.contiguous();
    return summary_of(c.data_ptr<float>(), c.numel());
  }
  const Tensor c = v.to(torch::kDouble).contiguous();
  return summary_of(c.data_ptr<double>(), c.numel());
}

}  // namespace splinerl::agents
