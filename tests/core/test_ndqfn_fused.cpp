// NDQFN's fused head (issue 19) against its LibTorch reference: the same values, knots,
// means, diagnostics and gradients, to the last bit, in every pass and fraction regime.
#include <gtest/gtest.h>

#include <torch/torch.h>

#include <string>
#include <vector>

#include "core/head_passes.h"
#include "splinerl/common/kernels.h"
#include "splinerl/heads/head.h"

namespace {

namespace sh = splinerl::heads;
namespace st = splinerl::testing;
using torch::Tensor;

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
            // The Train pass with the gradient of sum(values * upstream), the others without.
            const auto objective = pass == sh::Pass::Train ? st::Objective::Values : st::Objective::None;
            splinerl::use_kernels(splinerl::Kernels::Fast);
            const st::PassResult f = st::run_pass(*head, x, pass, objective, state, upstream);
            splinerl::use_kernels(splinerl::Kernels::Reference);
            const st::PassResult r = st::run_pass(*head, x, pass, objective, state, upstream);
            st::expect_same(f, r, name + " pass " + std::to_string(static_cast<int>(pass)));
            ++cases;
          }
          splinerl::use_kernels(splinerl::Kernels::Fast);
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
            splinerl::use_kernels(fused == 1 ? splinerl::Kernels::Fast : splinerl::Kernels::Reference);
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
          splinerl::use_kernels(splinerl::Kernels::Fast);
          const std::string what = mean + " K=" + std::to_string(K) + " N=" + std::to_string(N) +
                                   (dtype == torch::kFloat32 ? " float" : " double") + " pass " +
                                   std::to_string(static_cast<int>(pass));
          ASSERT_EQ(out[0].size(), out[1].size());
          for (size_t i = 0; i < out[0].size(); ++i) {
            st::expect_same(out[1][i], out[0][i], what + " output " + std::to_string(i));
          }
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
