// NC-QR's fused head (issue 19) against its LibTorch reference: the same values, means,
// diagnostics and gradients, to the last bit, in every pass, with and without gradients
// through the mean (the DDPG and SAC actor steps), float and double.
#include <gtest/gtest.h>

#include <torch/torch.h>

#include <string>
#include <vector>

#include "splinerl/heads/head.h"

namespace {

namespace sh = splinerl::heads;
using torch::Tensor;

struct Result {
  sh::ReturnSamples r;
  std::vector<Tensor> grads;  // features, then the head's parameters
};

// One pass on features x (a fresh leaf). mode 0: no gradients; 1: the gradient of
// sum(values * upstream); 2: of sum(mean * upstream_mean) (the actor's objective).
Result run(sh::HeadImpl& head, const Tensor& x0, sh::Pass pass, int mode, const Tensor& upstream,
           const Tensor& upstream_mean) {
  Result out;
  const Tensor x = x0.clone().requires_grad_(mode != 0);
  for (auto& q : head.parameters()) q.mutable_grad() = Tensor();
  if (mode == 0) {
    torch::NoGradGuard ng;
    out.r = head.forward(x, pass);
    return out;
  }
  out.r = head.forward(x, pass);
  if (mode == 1) {
    (out.r.values * upstream).sum().backward();
  } else {
    (out.r.mean * upstream_mean).sum().backward();
  }
  out.grads.push_back(x.grad());
  for (auto& q : head.parameters()) out.grads.push_back(q.grad().defined() ? q.grad().clone() : Tensor());
  return out;
}

void expect_same(const Tensor& a, const Tensor& b, const std::string& what) {
  ASSERT_EQ(a.defined(), b.defined()) << what;
  if (!a.defined()) return;
  ASSERT_EQ(a.sizes(), b.sizes()) << what;
  ASSERT_EQ(a.scalar_type(), b.scalar_type()) << what;
  EXPECT_TRUE(torch::equal(a, b)) << what << ": largest difference " << (a - b).abs().max().item<double>();
}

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
        for (const int mode : {0, 1, 2}) {
          if (mode == 2 && pass == sh::Pass::Train) continue;  // no mean in the Train pass
          head->set_fused(true);
          const Result f = run(*head, x, pass, mode, upstream, upstream_mean);
          head->set_fused(false);
          const Result r = run(*head, x, pass, mode, upstream, upstream_mean);
          head->set_fused(true);
          const std::string what = name + " pass " + std::to_string(static_cast<int>(pass)) + " mode " +
                                   std::to_string(mode);
          expect_same(f.r.values, r.r.values, what + " values");
          expect_same(f.r.mean, r.r.mean, what + " mean");
          EXPECT_EQ(f.r.diagnostics, r.r.diagnostics) << what;
          ASSERT_EQ(f.grads.size(), r.grads.size()) << what;
          for (size_t i = 0; i < f.grads.size(); ++i) {
            expect_same(f.grads[i], r.grads[i], what + " grad " + std::to_string(i));
          }
          if (mode != 0) {
            EXPECT_GT(f.grads[0].abs().sum().item<double>(), 0.0) << what;
          }
          if (mode == 0 && pass == sh::Pass::Train) zero_scales += static_cast<int>(f.r.diagnostics.at(2) > 0);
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
