// NDQFN's fused head (issue 19) against its LibTorch reference: the same values, knots,
// means, diagnostics and gradients, to the last bit, in every pass and fraction regime.
#include <gtest/gtest.h>

#include <ATen/CPUGeneratorImpl.h>
#include <torch/torch.h>

#include <string>
#include <vector>

#include "splinerl/heads/head.h"

namespace {

namespace sh = splinerl::heads;
using torch::Tensor;

struct Pass {
  sh::ReturnSamples r;
  std::vector<Tensor> grads;  // features, then the head's parameters
};

// One pass of `head` on features x (a fresh leaf), with the global generator reset to
// `state` first (random fractions are drawn from it); for the Train pass also the
// gradients of sum(values * upstream).
Pass run(sh::HeadImpl& head, const Tensor& x0, sh::Pass pass, const Tensor& state, const Tensor& upstream) {
  at::Generator gen = at::detail::getDefaultCPUGenerator();
  gen.set_state(state);
  Pass p;
  const Tensor x = x0.clone().requires_grad_(pass == sh::Pass::Train);
  for (auto& q : head.parameters()) q.mutable_grad() = Tensor();
  if (pass == sh::Pass::Train) {
    p.r = head.forward(x, pass);
    (p.r.values * upstream).sum().backward();
    p.grads.push_back(x.grad());
    for (auto& q : head.parameters()) p.grads.push_back(q.grad().clone());
  } else {
    torch::NoGradGuard ng;
    p.r = head.forward(x, pass);
  }
  return p;
}

void expect_same(const Tensor& a, const Tensor& b, const std::string& what) {
  ASSERT_EQ(a.defined(), b.defined()) << what;
  if (!a.defined()) return;
  ASSERT_EQ(a.sizes(), b.sizes()) << what;
  ASSERT_EQ(a.scalar_type(), b.scalar_type()) << what;
  EXPECT_TRUE(torch::equal(a, b)) << what << ": largest difference " << (a - b).abs().max().item<double>();
}

}  // namespace

TEST(NdqfnFused, GivesTheReferencesBitsInEveryPass) {
  torch::manual_seed(5);
  int cases = 0;
  for (const std::string fractions : {"random", "uniform"}) {
    for (const std::string mean : {"default", "quantiles"}) {
      for (const auto& [K, N] : std::vector<std::pair<int, int>>{{8, 8}, {5, 24}, {1, 3}}) {
        for (const auto dtype : {torch::kFloat32, torch::kFloat64}) {
          sh::HeadConfig c;
          c.kind = "ndqfn";
          c.num_bins = K;
          c.num_quantiles = N;
          c.fractions = fractions;
          c.mean = mean;
          const int64_t B = 7, F = 6, A = 3;
          sh::Head head = sh::make_head(c, F, A);
          head->to(dtype);
          // Large weights, so that some increments leave softplus's linear region (> 20).
          {
            torch::NoGradGuard ng;
            for (auto& q : head->parameters()) q.mul_(8.0);
          }
          const Tensor x = torch::randn({B, F}, torch::TensorOptions().dtype(dtype));
          const Tensor upstream = torch::randn({B, A, N}, torch::TensorOptions().dtype(dtype));
          const Tensor state = at::detail::getDefaultCPUGenerator().get_state();
          const std::string name = fractions + "/" + mean + " K=" + std::to_string(K) + " N=" + std::to_string(N) +
                                   (dtype == torch::kFloat32 ? " float" : " double");
          for (const auto pass : {sh::Pass::Train, sh::Pass::Target, sh::Pass::Act}) {
            head->set_fused(true);
            const Pass f = run(*head, x, pass, state, upstream);
            head->set_fused(false);
            const Pass r = run(*head, x, pass, state, upstream);
            const std::string what = name + " pass " + std::to_string(static_cast<int>(pass));
            expect_same(f.r.values, r.r.values, what + " values");
            expect_same(f.r.taus, r.r.taus, what + " taus");
            expect_same(f.r.mean, r.r.mean, what + " mean");
            EXPECT_EQ(f.r.diagnostics, r.r.diagnostics) << what;
            ASSERT_EQ(f.grads.size(), r.grads.size()) << what;
            for (size_t i = 0; i < f.grads.size(); ++i) expect_same(f.grads[i], r.grads[i], what + " grad " + std::to_string(i));
            ++cases;
          }
          head->set_fused(true);
        }
      }
    }
  }
  EXPECT_EQ(cases, 2 * 2 * 3 * 2 * 3);
}

// With gradients on outside the Train pass (DDPG's and SAC's actor steps differentiate the
// Act pass's mean), the fused knots with their own node give the reference's mean, values
// and gradients to the last bit.
TEST(NdqfnFused, GradientsThroughTheMeanAndTheTargetValuesAreTheReferences) {
  torch::manual_seed(6);
  int cases = 0;
  for (const std::string mean : {"default", "quantiles"}) {
    for (const auto& [K, N] : std::vector<std::pair<int, int>>{{8, 8}, {5, 24}, {1, 3}}) {
      for (const auto dtype : {torch::kFloat32, torch::kFloat64}) {
        sh::HeadConfig c;
        c.kind = "ndqfn";
        c.num_bins = K;
        c.num_quantiles = N;
        c.fractions = "uniform";
        c.mean = mean;
        const int64_t B = 7, F = 6, A = 3;
        sh::Head head = sh::make_head(c, F, A);
        head->to(dtype);
        {
          torch::NoGradGuard ng;
          for (auto& q : head->parameters()) q.mul_(8.0);
        }
        const auto opts = torch::TensorOptions().dtype(dtype);
        const Tensor x0 = torch::randn({B, F}, opts);
        const Tensor up_mean = torch::randn({B, A}, opts), up_values = torch::randn({B, A, N}, opts);
        for (const auto pass : {sh::Pass::Act, sh::Pass::Target}) {
          std::vector<Tensor> out[2];
          for (int fused = 0; fused < 2; ++fused) {
            head->set_fused(fused == 1);
            const Tensor x = x0.clone().requires_grad_(true);
            for (auto& q : head->parameters()) q.mutable_grad() = Tensor();
            const sh::ReturnSamples r = head->forward(x, pass);
            Tensor objective = (r.mean * up_mean).sum();
            if (pass == sh::Pass::Target) objective = objective + (r.values * up_values).sum();
            objective.backward();
            out[fused] = {r.mean.detach(), x.grad()};
            if (pass == sh::Pass::Target) out[fused].push_back(r.values.detach());
            for (auto& q : head->parameters()) out[fused].push_back(q.grad().clone());
          }
          head->set_fused(true);
          const std::string what = mean + " K=" + std::to_string(K) + " N=" + std::to_string(N) +
                                   (dtype == torch::kFloat32 ? " float" : " double") + " pass " +
                                   std::to_string(static_cast<int>(pass));
          ASSERT_EQ(out[0].size(), out[1].size());
          for (size_t i = 0; i < out[0].size(); ++i) expect_same(out[1][i], out[0][i], what + " output " + std::to_string(i));
          EXPECT_GT(out[1][1].abs().sum().item<double>(), 0.0) << what;
          ++cases;
        }
      }
    }
  }
  EXPECT_EQ(cases, 2 * 3 * 2 * 2);
}

// With gradients on outside the Train pass the mean carries a gradient.
TEST(NdqfnFused, ActPassWithGradientsKeepsTheMeansGradient) {
  sh::HeadConfig c;
  c.kind = "ndqfn";
  sh::Head head = sh::make_head(c, 4, 1);
  const Tensor x = torch::randn({3, 4}).requires_grad_(true);
  const Tensor mean = head->forward(x, sh::Pass::Act).mean;
  ASSERT_TRUE(mean.requires_grad());
  mean.sum().backward();
  EXPECT_GT(x.grad().abs().sum().item<double>(), 0.0);
}
