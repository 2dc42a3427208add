// Shared by the fused heads' bitwise tests (test_*_fused.cpp): one pass of a head with or
// without gradients, and a bit-for-bit comparison of two tensors.
#pragma once

#include <gtest/gtest.h>

#include <ATen/CPUGeneratorImpl.h>
#include <torch/torch.h>

#include <string>
#include <vector>

#include "splinerl/heads/head.h"

namespace splinerl::testing {

struct PassResult {
  heads::ReturnSamples r;
  std::vector<torch::Tensor> grads;  // the features', then each of the head's parameters
  torch::Tensor aux;                 // heads with an auxiliary loss (FQF): that loss
};

// What run_pass differentiates.
enum class Objective { None, Values, Mean };

// One pass of `head` on features x0 (as a fresh leaf), with the global generator set to
// `state` first when it is defined (random fractions are drawn from it). With an
// objective, the gradients of sum(values * upstream) or sum(mean * upstream_mean), and
// for Values the auxiliary loss at random actions.
inline PassResult run_pass(heads::HeadImpl& head, const torch::Tensor& x0, heads::Pass pass, Objective objective,
                           const torch::Tensor& state, const torch::Tensor& upstream,
                           const torch::Tensor& upstream_mean = {}) {
  if (state.defined()) {
    at::Generator gen = at::detail::getDefaultCPUGenerator();
    gen.set_state(state);
  }
  PassResult out;
  const torch::Tensor x = x0.clone().requires_grad_(objective != Objective::None);
  for (auto& q : head.parameters()) q.mutable_grad() = torch::Tensor();
  if (objective == Objective::None) {
    torch::NoGradGuard ng;
    out.r = head.forward(x, pass);
    return out;
  }
  out.r = head.forward(x, pass);
  const torch::Tensor value =
      objective == Objective::Values ? (out.r.values * upstream).sum() : (out.r.mean * upstream_mean).sum();
  value.backward();
  out.grads.push_back(x.grad());
  for (auto& q : head.parameters()) out.grads.push_back(q.grad().defined() ? q.grad().clone() : torch::Tensor());
  if (objective == Objective::Values && !head.auxiliary_parameters().empty()) {
    const torch::Tensor actions = torch::randint(0, upstream.size(1), {x0.size(0)}, torch::kLong);
    out.aux = head.auxiliary_loss(x.detach(), actions, out.r).detach();
  }
  return out;
}

// A float tensor's bit patterns, as integers: equal exactly where the bits are (torch::equal
// takes -0 for +0, and no NaN for itself).
inline torch::Tensor bit_patterns(const torch::Tensor& t) {
  const torch::Tensor c = t.contiguous();
  if (c.scalar_type() == torch::kFloat64) return c.view(torch::kInt64);
  if (c.scalar_type() == torch::kFloat32) return c.view(torch::kInt32);
  return c;
}

// a and b the same to the last bit (and both undefined or both defined).
inline void expect_same(const torch::Tensor& a, const torch::Tensor& b, const std::string& what) {
  ASSERT_EQ(a.defined(), b.defined()) << what;
  if (!a.defined()) return;
  ASSERT_EQ(a.sizes(), b.sizes()) << what;
  ASSERT_EQ(a.scalar_type(), b.scalar_type()) << what;
  EXPECT_TRUE(torch::equal(bit_patterns(a), bit_patterns(b)))
      << what << ": largest difference " << (a - b).abs().max().item<double>();
}

// The two results of the same pass, output by output.
inline void expect_same(const PassResult& a, const PassResult& b, const std::string& what) {
  expect_same(a.r.values, b.r.values, what + " values");
  expect_same(a.r.taus, b.r.taus, what + " taus");
  expect_same(a.r.mean, b.r.mean, what + " mean");
  expect_same(a.aux, b.aux, what + " auxiliary loss");
  EXPECT_EQ(a.r.diagnostics, b.r.diagnostics) << what;
  ASSERT_EQ(a.grads.size(), b.grads.size()) << what;
  for (size_t i = 0; i < a.grads.size(); ++i) expect_same(a.grads[i], b.grads[i], what + " grad " + std::to_string(i));
}

}  // namespace splinerl::testing
