// Flat-buffer optimizers (optim.h); their loops are in optim_kernels.cpp.
#include "splinerl/nets/optim.h"

#include "splinerl/common/kernels.h"
#include "splinerl/nets/mlp.h"
#include "splinerl/nets/mlp.h"

#include "optim_kernels.h"
#include "../common/probe_numbers.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <sstream>
#include <stdexcept>
#include <string>

namespace splinerl::nets {

using torch::Tensor;

namespace {

std::string tensor_key(const Tensor& t) { return c10::guts::to_string(t.unsafeGetTensorImpl()); }

}  // namespace

// ------------------------------------------------------------------------------------------
// FlatParameters
// ------------------------------------------------------------------------------------------

FlatParameters::FlatParameters(std::vector<Tensor> params) : params_(std::move(params)) {
  torch::NoGradGuard ng;
  for (size_t i = 0; i < params_.size(); ++i) {
    const Tensor& p = params_[i];
    if (!p.defined() || p.scalar_type() != torch::kFloat32 || !p.device().is_cpu()) {
      std::ostringstream msg;
      msg << "FlatParameters: parameter " << i << " is not a float32 CPU tensor ("
          << (p.defined() ? std::string(c10::toString(p.scalar_type())) : "undefined") << ")";
      throw std::invalid_argument(msg.str());
    }
    for (size_t j = 0; j < i; ++j) {
      if (params_[j].unsafeGetTensorImpl() == p.unsafeGetTensorImpl()) {
        throw std::invalid_argument("FlatParameters: parameter " + std::to_string(i) + " is listed twice");
      }
    }
    offsets_.push_back(numel_);
    numel_ += p.numel();
  }
  values_ = torch::empty({numel_}, torch::kFloat32);
  grads_ = torch::zeros({numel_}, torch::kFloat32);
  for (size_t i = 0; i < params_.size(); ++i) {
    Tensor& p = params_[i];
    Tensor view = slot(values_, i);
    view.copy_(p);
    p.set_data(view);
    Tensor g = grad_slot(i);
    if (p.grad().defined()) g.copy_(p.grad());
    p.mutable_grad() = g;
    grad_views_.push_back(g);
  }
}

Tensor FlatParameters::slot(const Tensor& flat, size_t i) const {
  return flat.narrow(0, offsets_[i], params_[i].numel()).view(params_[i].sizes());
}

// A gradient is memory of grads() but not an autograd view of it: LibTorch's own
// zero_grad (Optimizer's and Module's) detaches gradients in place, which views refuse.
Tensor FlatParameters::grad_slot(size_t i) const {
  const Tensor& p = params_[i];
  Tensor keep = grads_;
  return torch::from_blob(grads_.data_ptr<float>() + offsets_[i], p.sizes(), [keep](void*) {},
                          torch::TensorOptions().dtype(torch::kFloat32));
}

bool FlatParameters::bind() {
  bool tied = false;
  float* values = numel_ > 0 ? values_.data_ptr<float>() : nullptr;
  float* grads = numel_ > 0 ? grads_.data_ptr<float>() : nullptr;
  for (size_t i = 0; i < params_.size(); ++i) {
    Tensor& p = params_[i];
    if (p.numel() == 0) continue;
    if (p.data_ptr() != values + offsets_[i] || !p.is_contiguous()) {
      torch::NoGradGuard ng;
      Tensor view = slot(values_, i);
      view.copy_(p);
      p.set_data(view);
      tied = true;
    }
    const Tensor& g = p.grad();
    float* slot_data = grads + offsets_[i];
    if (!g.defined() || g.data_ptr() != slot_data || !g.is_contiguous()) {
      if (!g.defined()) {
        std::fill_n(slot_data, p.numel(), 0.0f);
      } else if (g.is_contiguous() && g.scalar_type() == torch::kFloat32 && g.device().is_cpu() &&
                 g.sizes() == p.sizes()) {
        std::memcpy(slot_data, g.data_ptr<float>(), sizeof(float) * static_cast<size_t>(p.numel()));
      } else {
        grad_views_[i].copy_(g);
      }
      p.mutable_grad() = grad_views_[i];
      tied = true;
    }
  }
  return tied;
}

void FlatParameters::zero_grad() {
  bind();  // ties the values (a Module::load may have replaced them) before they are used
  for (Tensor& p : params_) p.mutable_grad().reset();
}

void FlatParameters::zero_grad_in_place() {
  bind();
  if (numel_ > 0) std::fill_n(grads_.data_ptr<float>(), numel_, 0.0f);
}

// ------------------------------------------------------------------------------------------
// Does ATen fuse its multiply-adds?
// ------------------------------------------------------------------------------------------

bool aten_fuses_multiply_add() {
  static const bool fused = [] {
    // 256 fixed numbers with full mantissas (from an integer hash; ATen's vector path, no
    // tail), among which a + alpha b and a + (alpha b) c round differently fused and unfused.
    constexpr int n = 256;
    const float alpha = 0.1f;
    Tensor a = torch::empty({n}), b = torch::empty({n}), c = torch::empty({n});
    ProbeNumbers numbers(2463534242u);
    auto next = [&numbers](uint32_t exponent_bits) { return numbers.with_exponent(exponent_bits); };
    for (int i = 0; i < n; ++i) {
      a.data_ptr<float>()[i] = next(0x3f800000u);  // [1, 2)
      b.data_ptr<float>()[i] = next(0x3f000000u);  // [0.5, 1)
      c.data_ptr<float>()[i] = next(0x3f800000u);
    }
    torch::NoGradGuard ng;
    const Tensor add = a.clone().add_(b, alpha);
    const Tensor addcmul = a.clone().addcmul_(b, c, alpha);
    int add_fused = 0, add_plain = 0, mul_fused = 0, mul_plain = 0;
    for (int i = 0; i < n; ++i) {
      const float x = a.data_ptr<float>()[i], y = b.data_ptr<float>()[i], z = c.data_ptr<float>()[i];
      const float r = add.data_ptr<float>()[i], s = addcmul.data_ptr<float>()[i];
      add_fused += r == kernels::multiply_add(x, alpha, y, true);
      add_plain += r == kernels::multiply_add(x, alpha, y, false);
      mul_fused += s == kernels::multiply_multiply_add(x, alpha, y, z, true);
      mul_plain += s == kernels::multiply_multiply_add(x, alpha, y, z, false);
    }
    const bool add_is_fused = add_fused == n && add_plain < n;
    const bool add_is_plain = add_plain == n && add_fused < n;
    const bool mul_is_fused = mul_fused == n && mul_plain < n;
    const bool mul_is_plain = mul_plain == n && mul_fused < n;
    if (!(add_is_fused || add_is_plain) || !(mul_is_fused || mul_is_plain) || add_is_fused != mul_is_fused) {
      std::ostringstream msg;
      msg << "aten_fuses_multiply_add: ATen's add/addcmul match neither a fused nor an unfused multiply-add "
             "consistently (add: "
          << add_fused << " fused, " << add_plain << " unfused of " << n << "; addcmul: " << mul_fused
          << " fused, " << mul_plain << " unfused)";
      throw std::runtime_error(msg.str());
    }
    return add_is_fused;
  }();
  return fused;
}

namespace {

// Copies an optimizer state tensor saved for parameter `index` into its flat slot.
void take_state(const Tensor& saved, Tensor slot, size_t index, const char* what, const char* optimizer) {
  if (!saved.defined() || saved.sizes() != slot.sizes()) {
    std::ostringstream msg;
    msg << optimizer << ": the checkpoint's " << what << " for parameter " << index << " has shape "
        << (saved.defined() ? saved.sizes() : c10::IntArrayRef{}) << ", the network's parameter " << slot.sizes();
    throw std::runtime_error(msg.str());
  }
  slot.copy_(saved);
}

}  // namespace

// ------------------------------------------------------------------------------------------
// FusedAdam
// ------------------------------------------------------------------------------------------

FusedAdam::FusedAdam(std::vector<Tensor> params, const FusedAdamOptions& options)
    : options_(options), flat_(std::move(params)) {
  if (!(options.lr >= 0) || !(options.eps >= 0) || !(options.beta1 >= 0 && options.beta1 < 1) ||
      !(options.beta2 >= 0 && options.beta2 < 1) || !(options.weight_decay >= 0)) {
    throw std::invalid_argument("FusedAdam: lr, eps and weight_decay must be >= 0 and the betas in [0, 1)");
  }
  exp_avg_ = torch::zeros({flat_.numel()}, torch::kFloat32);
  exp_avg_sq_ = torch::zeros({flat_.numel()}, torch::kFloat32);
  aten_fuses_multiply_add();  // asks ATen now, so that a surprise shows at construction
}

void FusedAdam::zero_grad() { flat_.zero_grad(); }

void FusedAdam::step() {
  flat_.bind();
  if (flat_.numel() == 0) return;
  const kernels::AdamScalars s = next_scalars();
  kernels::adam(flat_.value_data(), flat_.grad_data(), exp_avg_.data_ptr<float>(), exp_avg_sq_.data_ptr<float>(),
                flat_.numel(), s, options_.weight_decay != 0, aten_fuses_multiply_add());
}

double FusedAdam::step_with_grad_norm() {
  flat_.bind();
  const std::vector<Tensor>& params = flat_.params();
  // The loops' norm is aten_avx2_norm's, as nets::grad_norm's: only where ATen runs that
  // kernel, and where ATen's Adam fuses its multiply-adds (the loop's Adam always does).
  if (flat_.numel() == 0 || !aten_fuses_multiply_add() || !norm_loop_matches_aten()) {
    const double norm = grad_norm(params);
    step();
    return norm;
  }
  const kernels::AdamScalars s = next_scalars();
  const bool decay = options_.weight_decay != 0;
  float* p = flat_.value_data();
  const float* g = flat_.grad_data();
  float* m = exp_avg_.data_ptr<float>();
  float* v = exp_avg_sq_.data_ptr<float>();
  c10::SmallVector<float, 16> norms;
  bool nan = false;
  for (size_t i = 0; i < params.size(); ++i) {  // bind() gave every parameter its slot
    const int64_t o = flat_.offset(i), n = params[i].numel();
    norms.push_back(kernels::adam_with_norm(p + o, g + o, m + o, v + o, n, s, decay));
    nan |= std::isnan(norms.back());
  }
  // A NaN's sign is ATen's to give (nets::grad_norm); the step left the gradients as they were.
  if (nan) return grad_norm(params);
  return norms.empty() ? 0.0 : static_cast<double>(kernels::aten_avx2_norm(norms.data(), norms.size()));
}

kernels::AdamScalars FusedAdam::next_scalars() {
  ++step_;
  // The scalars as torch::optim::Adam computes them (double), then as ATen's float
  // kernels receive them.
  const double bias_correction1 = 1 - std::pow(options_.beta1, static_cast<double>(step_));
  const double bias_correction2 = 1 - std::pow(options_.beta2, static_cast<double>(step_));
  kernels::AdamScalars s{};
  s.beta1 = static_cast<float>(options_.beta1);
  s.one_minus_beta1 = static_cast<float>(1 - options_.beta1);
  s.beta2 = static_cast<float>(options_.beta2);
  s.one_minus_beta2 = static_cast<float>(1 - options_.beta2);
  s.sqrt_bias_correction2 = static_cast<float>(std::sqrt(bias_correction2));
  s.eps = static_cast<float>(options_.eps);
  s.neg_step_size = static_cast<float>(-(options_.lr / bias_correction1));
  s.weight_decay = static_cast<float>(options_.weight_decay);
  return s;
}

torch::optim::AdamOptions FusedAdam::torch_options() const {
  return torch::optim::AdamOptions(options_.lr)
      .betas(std::make_tuple(options_.beta1, options_.beta2))
      .eps(options_.eps)
      .weight_decay(options_.weight_decay);
}

void FusedAdam::save(torch::serialize::OutputArchive& archive) const {
  const std::vector<Tensor>& params = flat_.params();
  torch::optim::Adam out(params, torch_options());
  if (step_ > 0) {
    for (size_t i = 0; i < params.size(); ++i) {
      auto state = std::make_unique<torch::optim::AdamParamState>();
      state->step(step_);
      state->exp_avg(flat_.slot(exp_avg_, i).clone());
      state->exp_avg_sq(flat_.slot(exp_avg_sq_, i).clone());
      out.state()[tensor_key(params[i])] = std::move(state);
    }
  }
  out.save(archive);
}

void FusedAdam::load(torch::serialize::InputArchive& archive) {
  flat_.bind();
  const std::vector<Tensor>& params = flat_.params();
  torch::optim::Adam in(params, torch_options());
  in.load(archive);  // refuses a different number of parameters
  torch::NoGradGuard ng;
  int64_t step = -1;
  for (size_t i = 0; i < params.size(); ++i) {
    Tensor m = flat_.slot(exp_avg_, i), v = flat_.slot(exp_avg_sq_, i);
    auto it = in.state().find(tensor_key(params[i]));
    int64_t s = 0;
    if (it == in.state().end()) {
      m.zero_();
      v.zero_();
    } else {
      const auto& state = static_cast<const torch::optim::AdamParamState&>(*it->second);
      take_state(state.exp_avg(), m, i, "exp_avg", "FusedAdam");
      take_state(state.exp_avg_sq(), v, i, "exp_avg_sq", "FusedAdam");
      s = state.step();
    }
    // LibTorch counts steps per parameter; here one count serves all. A parameter that
    // had no state yet (it never had a gradient) has zero moments, so the count it takes
    // only changes its bias corrections, which its zero moments make moot.
    step = std::max(step, s);
  }
  step_ = std::max<int64_t>(step, 0);
}

// ------------------------------------------------------------------------------------------
// FusedRmsprop
// ------------------------------------------------------------------------------------------

FusedRmsprop::FusedRmsprop(std::vector<Tensor> params, const FusedRmspropOptions& options)
    : options_(options), flat_(std::move(params)) {
  if (!(options.lr >= 0) || !(options.eps >= 0) || !(options.alpha >= 0 && options.alpha <= 1)) {
    throw std::invalid_argument("FusedRmsprop: lr and eps must be >= 0 and alpha in [0, 1]");
  }
  square_avg_ = torch::zeros({flat_.numel()}, torch::kFloat32);
  aten_fuses_multiply_add();
}

void FusedRmsprop::zero_grad() { flat_.zero_grad(); }

void FusedRmsprop::step() {
  flat_.bind();
  if (flat_.numel() == 0) return;
  ++step_;
  kernels::RmspropScalars s{};
  s.alpha = static_cast<float>(options_.alpha);
  s.one_minus_alpha = static_cast<float>(1 - options_.alpha);
  s.eps = static_cast<float>(options_.eps);
  s.neg_lr = static_cast<float>(-options_.lr);
  float* p = flat_.value_data();
  const float* g = flat_.grad_data();
  float* sq = square_avg_.data_ptr<float>();
  kernels::rmsprop(p, g, sq, flat_.numel(), s, aten_fuses_multiply_add());
}

torch::optim::RMSpropOptions FusedRmsprop::torch_options() const {
  return torch::optim::RMSpropOptions(options_.lr).alpha(options_.alpha).eps(options_.eps);
}

void FusedRmsprop::save(torch::serialize::OutputArchive& archive) const {
  const std::vector<Tensor>& params = flat_.params();
  torch::optim::RMSprop out(params, torch_options());
  if (step_ > 0) {
    for (size_t i = 0; i < params.size(); ++i) {
      auto state = std::make_unique<torch::optim::RMSpropParamState>();
      state->step(step_);
      state->square_avg(flat_.slot(square_avg_, i).clone());
      out.state()[tensor_key(params[i])] = std::move(state);
    }
  }
  out.save(archive);
}

void FusedRmsprop::load(torch::serialize::InputArchive& archive) {
  flat_.bind();
  const std::vector<Tensor>& params = flat_.params();
  torch::optim::RMSprop in(params, torch_options());
  in.load(archive);
  torch::NoGradGuard ng;
  int64_t step = 0;
  for (size_t i = 0; i < params.size(); ++i) {
    Tensor sq = flat_.slot(square_avg_, i);
    auto it = in.state().find(tensor_key(params[i]));
    if (it == in.state().end()) {
      sq.zero_();
    } else {
      const auto& state = static_cast<const torch::optim::RMSpropParamState&>(*it->second);
      take_state(state.square_avg(), sq, i, "square_avg", "FusedRmsprop");
      step = std::max(step, state.step());
    }
  }
  step_ = step;
}

Adam::Adam(std::vector<torch::Tensor> params, const FusedAdamOptions& o) : params_(params) {
  if (fast_kernels()) {
    fused_ = std::make_unique<FusedAdam>(std::move(params), o);
  } else {
    plain_ = std::make_unique<torch::optim::Adam>(
        params_, torch::optim::AdamOptions(o.lr).betas({o.beta1, o.beta2}).eps(o.eps).weight_decay(o.weight_decay));
  }
}

void Adam::zero_grad() {
  if (fused_) return fused_->zero_grad();
  plain_->zero_grad();
}

void Adam::step() {
  if (fused_) return fused_->step();
  plain_->step();
}

double Adam::step_with_grad_norm() {
  if (fused_) return fused_->step_with_grad_norm();
  const double norm = grad_norm(params_);
  plain_->step();
  return norm;
}

void Adam::save(torch::serialize::OutputArchive& ar) const {
  if (fused_) return fused_->save(ar);
  plain_->save(ar);
}

void Adam::load(torch::serialize::InputArchive& ar) {
  if (fused_) return fused_->load(ar);
  plain_->load(ar);
}

Rmsprop::Rmsprop(std::vector<torch::Tensor> params, const FusedRmspropOptions& o) {
  if (fast_kernels()) {
    fused_ = std::make_unique<FusedRmsprop>(std::move(params), o);
  } else {
    plain_ = std::make_unique<torch::optim::RMSprop>(params, torch::optim::RMSpropOptions(o.lr).alpha(o.alpha).eps(o.eps));
  }
}

void Rmsprop::zero_grad() {
  if (fused_) return fused_->zero_grad();
  plain_->zero_grad();
}

void Rmsprop::step() {
  if (fused_) return fused_->step();
  plain_->step();
}

void Rmsprop::save(torch::serialize::OutputArchive& ar) const {
  if (fused_) return fused_->save(ar);
  plain_->save(ar);
}

void Rmsprop::load(torch::serialize::InputArchive& ar) {
  if (fused_) return fused_->load(ar);
  plain_->load(ar);
}

}  // namespace splinerl::nets
