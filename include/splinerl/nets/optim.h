// Optimizers that update a whole network in one pass over flat arrays (issue 19).
//
// LibTorch's Adam runs eight tensor operations per parameter tensor and step (each with
// its dispatch, allocation and bookkeeping); for the small networks of the paper that
// costs more than the arithmetic. Here a network's parameters are views into one
// contiguous buffer and their gradients views into a second (FlatParameters), and the
// step is one loop over those arrays with the optimizer's state beside them.
//
// The loop does LibTorch's arithmetic in LibTorch's order, operation for operation
// (torch::optim::Adam / RMSprop of 1.13, float32), so a step gives the same bits as
// theirs: tests/core/test_optim.cpp holds the two together step by step. The one choice
// that depends on the machine is whether ATen's add-with-alpha and addcmul fuse their
// multiply-add (they do with its AVX2 and AVX-512 kernels, not with its default ones):
// aten_fuses_multiply_add() asks ATen once, on fixed numbers, and the loop follows.
//
// Checkpoints: save() and load() read and write exactly the archive that
// torch::optim::Adam / RMSprop write, so checkpoints from before this change load, and
// these load into LibTorch's optimizers.
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <memory>
#include <vector>

namespace splinerl::nets {

namespace kernels {
struct AdamScalars;
}

// A list of float32 CPU parameters gathered into one contiguous buffer: each parameter's
// data becomes a view into values(), and its gradient a view into grads(). Something that
// replaces a parameter's storage (Module::load does: InputArchive::read calls set_) or its
// gradient unties it; bind() finds that (one pointer comparison per tensor), copies the
// current values in and ties it again. The optimizers call bind() before each use.
class FlatParameters {
 public:
  FlatParameters() = default;
  explicit FlatParameters(std::vector<torch::Tensor> params);

  const std::vector<torch::Tensor>& params() const { return params_; }
  int64_t numel() const { return numel_; }
  int64_t offset(size_t i) const { return offsets_[i]; }
  torch::Tensor values() const { return values_; }
  torch::Tensor grads() const { return grads_; }  // the gradients as of the last bind()
  float* value_data() { return values_.data_ptr<float>(); }
  // Parameter i's part of `flat`, any [numel()] buffer laid out as values() (an
  // optimizer's state), viewed in the parameter's shape.
  torch::Tensor slot(const torch::Tensor& flat, size_t i) const;
  float* grad_data() { return grads_.data_ptr<float>(); }  // likewise

  // Ties every parameter and gradient to the buffers again where something untied it;
  // returns whether anything had to be tied. A gradient that a backward pass made after
  // zero_grad() is copied into its slot; a parameter without one gets a zero slot.
  bool bind();
  // Zeroes every gradient. The gradients are released (as set_to_none would), so that the
  // next backward pass's AccumulateGrad keeps each new gradient as it is instead of adding
  // it to zeros, and bind() copies them in: a copy instead of a fill of grads() and an
  // add per tensor. The values are those of LibTorch 1.13's zero_grad (zeroes in place,
  // then accumulates), since 0 + g == g, except for the sign of a zero: an entry -0 stays
  // -0 instead of becoming +0. Adam and RMSprop take the same step from both, up to the
  // sign of a parameter or moment that is exactly zero. Whoever reads gradients between a
  // backward pass and the step calls bind() first.
  void zero_grad();
  // Zeroes every gradient in place (one fill of grads()), for code that adds into .grad()
  // itself rather than through autograd's AccumulateGrad (nets::grouped_forward).
  void zero_grad_in_place();

 private:
  torch::Tensor grad_slot(size_t i) const;
  std::vector<torch::Tensor> params_;
  std::vector<int64_t> offsets_;
  std::vector<torch::Tensor> grad_views_;  // grad_slot(i), made once
  int64_t numel_ = 0;
  torch::Tensor values_, grads_;
};

// Whether ATen's CPU kernels compute add(a, b, alpha) and addcmul as one fused
// multiply-add on this machine (its AVX2 / AVX-512 kernels do, its default ones do not):
// found once by running both on fixed numbers. Throws if ATen agrees with neither form,
// or the two operations disagree (then no loop here could give its bits).
bool aten_fuses_multiply_add();

struct FusedAdamOptions {
  double lr = 1e-3;
  double beta1 = 0.9, beta2 = 0.999;
  double eps = 1e-8;
  double weight_decay = 0.0;  // L2, added to the gradient as torch::optim::Adam does
};

// Adam (Kingma & Ba 2015) as torch::optim::Adam 1.13 computes it, without amsgrad.
// Every parameter's state starts at construction: a parameter that no loss reaches gets
// a zero gradient, whose Adam step leaves it unchanged (LibTorch would skip it until its
// first gradient; its step count then starts later, nothing else differs).
class FusedAdam {
 public:
  FusedAdam(std::vector<torch::Tensor> params, const FusedAdamOptions& options);

  const std::vector<torch::Tensor>& params() const { return flat_.params(); }
  FlatParameters& flat() { return flat_; }
  const FusedAdamOptions& options() const { return options_; }
  int64_t steps() const { return step_; }

  void zero_grad();
  void zero_grad_in_place() { flat_.zero_grad_in_place(); }  // FlatParameters::zero_grad_in_place
  void step();
  // step(), returning the gradients' norm as nets::grad_norm(params()) gives it before the
  // step (the same bits), from the same pass over the gradients where the loops serve.
  double step_with_grad_norm();

  // torch::optim::Adam's archive: the param group with its options, and per parameter
  // its step, exp_avg and exp_avg_sq. load() keeps this optimizer's options (the run's
  // config), takes the state, and says which parameter did not fit.
  void save(torch::serialize::OutputArchive& archive) const;
  void load(torch::serialize::InputArchive& archive);

 private:
  torch::optim::AdamOptions torch_options() const;
  FusedAdamOptions options_;
  FlatParameters flat_;
  torch::Tensor exp_avg_, exp_avg_sq_;
  kernels::AdamScalars next_scalars();  // counts the step; its scalars as torch::optim::Adam's
  int64_t step_ = 0;
};

struct FusedRmspropOptions {
  double lr = 1e-2;
  double alpha = 0.99;
  double eps = 1e-8;
};

// RMSProp as torch::optim::RMSprop 1.13 computes it with its defaults otherwise (not
// centered, no momentum, no weight decay): what FQF's fraction network uses.
class FusedRmsprop {
 public:
  FusedRmsprop(std::vector<torch::Tensor> params, const FusedRmspropOptions& options);

  const std::vector<torch::Tensor>& params() const { return flat_.params(); }
  const FusedRmspropOptions& options() const { return options_; }

  void zero_grad();
  void step();
  void save(torch::serialize::OutputArchive& archive) const;
  void load(torch::serialize::InputArchive& archive);

 private:
  torch::optim::RMSpropOptions torch_options() const;
  FusedRmspropOptions options_;
  FlatParameters flat_;
  torch::Tensor square_avg_;
  int64_t step_ = 0;
};

// The optimizers the agents use. Under the fast kernels (common/kernels.h), chosen when the
// optimizer is built, the loops above (one pass over flat buffers, torch::optim's bits);
// under the reference kernels LibTorch's own torch::optim::Adam / RMSprop. Checkpoints are
// torch::optim's archive either way.
class Adam {
 public:
  Adam(std::vector<torch::Tensor> params, const FusedAdamOptions& options);
  void zero_grad();
  void step();
  // step(), returning the gradients' norm before it (nets::grad_norm's value).
  double step_with_grad_norm();
  void save(torch::serialize::OutputArchive& archive) const;
  void load(torch::serialize::InputArchive& archive);
  const std::vector<torch::Tensor>& params() const { return params_; }
  // The fast layer's optimizer, or nullptr under the reference kernels.
  FusedAdam* fused() { return fused_.get(); }

 private:
  std::vector<torch::Tensor> params_;
  std::unique_ptr<FusedAdam> fused_;
  std::unique_ptr<torch::optim::Adam> plain_;
};

class Rmsprop {
 public:
  Rmsprop(std::vector<torch::Tensor> params, const FusedRmspropOptions& options);
  void zero_grad();
  void step();
  void save(torch::serialize::OutputArchive& archive) const;
  void load(torch::serialize::InputArchive& archive);

 private:
  std::unique_ptr<FusedRmsprop> fused_;
  std::unique_ptr<torch::optim::RMSprop> plain_;
};

}  // namespace splinerl::nets
