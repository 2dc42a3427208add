// NC-QR's fused head (issue 19) against its LibTorch reference: the same values, means,
// diagnostics and gradients, to the last bit, in every pass, with and without gradients
// through the mean (the DDPG and SAC actor steps), float and double.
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

TEST(NcqrFused, GivesTheReferencesBitsInEveryPass) {
  torch::manual_seed(9);
  int cases = 0, zero_scales = 0;
  for (const int N : {8, 32, 1, 5}) {
    for (const auto dtype : {torch::kFloat32, torch::kFloat64}) {
      sh::HeadConfig c;
      c.kind = "ncqr";
      c.num_quantiles = N;
      const int64_t B = 9, F = 6, A = 3;
      sh::Head head = sh::make_head(c, F, A);
      head->to(dtype);
      // Large weights: logits far apart (softmax near 0 and 1) and about half the scales
      // alpha below zero, so that the relu cuts them.
      {
        torch::NoGradGuard ng;
        for (auto& q : head->parameters()) q.mul_(6.0);
      }
      const auto opts = torch::TensorOptions().dtype(dtype);
      const Tensor x = torch::randn({B, F}, opts);
      const Tensor upstream = torch::randn({B, A, N}, opts), upstream_mean = torch::randn({B, A}, opts);
      const std::string name = "N=" + std::to_string(N) + (dtype == torch::kFloat32 ? " float" : " double");
      for (const auto pass : {sh::Pass::Train, sh::Pass::Target, sh::Pass::Act}) {
        for (const auto objective : {st::Objective::None, st::Objective::Values, st::Objective::Mean}) {
          if (objective == st::Objective::Mean && pass == sh::Pass::Train) continue;  // no mean in the Train pass
          splinerl::use_kernels(splinerl::Kernels::Fast);
          const st::PassResult f = st::run_pass(*head, x, pass, objective, Tensor(), upstream, upstream_mean);
          splinerl::use_kernels(splinerl::Kernels::Reference);
          const st::PassResult r = st::run_pass(*head, x, pass, objective, Tensor(), upstream, upstream_mean);
          splinerl::use_kernels(splinerl::Kernels::Fast);
          const std::string what = name + " pass " + std::to_string(static_cast<int>(pass)) + " objective " +
                                   std::to_string(static_cast<int>(objective));
          st::expect_same(f, r, what);
          if (objective != st::Objective::None) {
            EXPECT_GT(f.grads[0].abs().sum().item<double>(), 0.0) << what;
          }
          if (objective == st::Objective::None && pass == sh::Pass::Train) {
            zero_scales += static_cast<int>(f.r.diagnostics.at(2) > 0);
          }
          ++cases;
        }
      }
    }
  }
  EXPECT_EQ(cases, 4 * 2 * (3 + 3 + 2));
  EXPECT_GT(zero_scales, 0) << "no case had a scale cut by the relu";
}

TEST(NcqrFused, RefusesASecondBackward) {
  sh::HeadConfig c;
  c.kind = "ncqr";
  sh::Head head = sh::make_head(c, 4, 2);
  const Tensor x = torch::randn({3, 4});
  Tensor loss = head->forward(x, sh::Pass::Train).values.sum();
  loss.backward();
  EXPECT_THROW(loss.backward(), c10::Error);
}
