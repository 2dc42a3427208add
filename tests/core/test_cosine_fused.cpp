// IQN's and FQF's fused fraction embedding (issue 19) against its LibTorch reference: the
// same values, means, diagnostics and gradients, to the last bit, in every pass (with the
// fractions shared by the batch and one row per state), with and without gradients through
// the mean (the DDPG and SAC actor steps), float and double; and FQF's fraction loss.
#include <gtest/gtest.h>

#include <ATen/CPUGeneratorImpl.h>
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
  Tensor aux;                 // FQF: the fraction loss
};

// One pass on features x (a fresh leaf) with the global generator at `state` (IQN draws its
// fractions from it). mode 0: no gradients; 1: the gradient of sum(values * upstream);
// 2: of sum(mean * upstream_mean).
Result run(sh::HeadImpl& head, const Tensor& x0, sh::Pass pass, int mode, const Tensor& state,
           const Tensor& upstream, const Tensor& upstream_mean) {
  at::Generator gen = at::detail::getDefaultCPUGenerator();
  gen.set_state(state);
  Result out;
  const Tensor x = x0.clone().requires_grad_(mode != 0);
  for (auto& q : head.parameters()) q.mutable_grad() = Tensor();
  if (mode == 0) {
    torch::NoGradGuard ng;
    out.r = head.forward(x, pass);
    return out;
  }
  out.r = head.forward(x, pass);
  Tensor objective = mode == 1 ? (out.r.values * upstream).sum() : (out.r.mean * upstream_mean).sum();
  objective.backward();
  out.grads.push_back(x.grad());
  for (auto& q : head.parameters()) out.grads.push_back(q.grad().defined() ? q.grad().clone() : Tensor());
  if (mode == 1 && !head.auxiliary_parameters().empty()) {
    const Tensor actions = torch::randint(0, upstream.size(1), {x0.size(0)}, torch::kLong);
    out.aux = head.auxiliary_loss(x.detach(), actions, out.r).detach();
  }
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

TEST(CosineFused, GivesTheReferencesBitsInEveryPass) {
  torch::manual_seed(11);
  int cases = 0;
  for (const std::string kind : {"iqn", "fqf"}) {
    for (const auto& [N, E, B] : std::vector<std::tuple<int, int, int>>{{8, 64, 7}, {1, 5, 4}, {5, 16, 1}}) {
      for (const auto dtype : {torch::kFloat32, torch::kFloat64}) {
        sh::HeadConfig c;
        c.kind = kind;
        c.num_quantiles = N;
        c.embedding_dim = E;
        c.mean_fractions = 6;
        if (kind == "fqf" && N == 1) c.num_quantiles = 2;  // FQF needs two fractions
        const int64_t F = 12, A = 3, Nq = c.num_quantiles;
        sh::Head head = sh::make_head(c, F, A);
        head->to(dtype);
        {
          torch::NoGradGuard ng;  // larger weights: more of the embedding below zero
          for (auto& q : head->parameters()) q.mul_(3.0);
        }
        const auto opts = torch::TensorOptions().dtype(dtype);
        const Tensor x = torch::randn({B, F}, opts);
        const Tensor upstream = torch::randn({B, A, Nq}, opts), upstream_mean = torch::randn({B, A}, opts);
        const Tensor state = at::detail::getDefaultCPUGenerator().get_state();
        const std::string name = kind + " N=" + std::to_string(Nq) + " E=" + std::to_string(E) + " B=" +
                                 std::to_string(B) + (dtype == torch::kFloat32 ? " float" : " double");
        for (const auto pass : {sh::Pass::Train, sh::Pass::Target, sh::Pass::Act}) {
          for (const int mode : {0, 1, 2}) {
            if (mode == 2 && pass == sh::Pass::Train) continue;   // no mean in the Train pass
            if (mode == 1 && pass == sh::Pass::Act && kind == "iqn") continue;  // IQN's Act pass has no values
            head->set_fused(true);
            const Result f = run(*head, x, pass, mode, state, upstream, upstream_mean);
            head->set_fused(false);
            const Result r = run(*head, x, pass, mode, state, upstream, upstream_mean);
            head->set_fused(true);
            const std::string what = name + " pass " + std::to_string(static_cast<int>(pass)) + " mode " +
                                     std::to_string(mode);
            expect_same(f.r.values, r.r.values, what + " values");
            expect_same(f.r.taus, r.r.taus, what + " taus");
            expect_same(f.r.mean, r.r.mean, what + " mean");
            expect_same(f.aux, r.aux, what + " fraction loss");
            EXPECT_EQ(f.r.diagnostics, r.r.diagnostics) << what;
            ASSERT_EQ(f.grads.size(), r.grads.size()) << what;
            for (size_t i = 0; i < f.grads.size(); ++i) {
              expect_same(f.grads[i], r.grads[i], what + " grad " + std::to_string(i));
            }
            if (mode != 0) {
              EXPECT_GT(f.grads[0].abs().sum().item<double>(), 0.0) << what;
            }
            ++cases;
          }
        }
        // The quantile function at fractions shared by the batch.
        const Tensor taus = torch::rand({5}, opts);
        head->set_fused(true);
        const Tensor qf = head->quantile_function(x, taus).detach();
        head->set_fused(false);
        const Tensor qr = head->quantile_function(x, taus).detach();
        head->set_fused(true);
        expect_same(qf, qr, name + " quantile function");
      }
    }
  }
  EXPECT_EQ(cases, 2 * 3 * 2 * 8 - 3 * 2);  // IQN skips its Act pass with values
}

TEST(CosineFused, RefusesASecondBackward) {
  sh::HeadConfig c;
  c.kind = "iqn";
  sh::Head head = sh::make_head(c, 4, 2);
  Tensor loss = head->forward(torch::randn({3, 4}), sh::Pass::Train).values.sum();
  loss.backward();
  EXPECT_THROW(loss.backward(), c10::Error);
}
