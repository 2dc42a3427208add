// IQN's and FQF's fused fraction embedding (issue 19) against its LibTorch reference: the
// same values, means, diagnostics and gradients, to the last bit, in every pass (with the
// fractions shared by the batch and one row per state), with and without gradients through
// the mean (the DDPG and SAC actor steps), float and double; and FQF's fraction loss.
#include <gtest/gtest.h>

#include <torch/torch.h>

#include <string>
#include <vector>

#include "core/head_passes.h"
#include "splinerl/common/kernels.h"
#include "splinerl/heads/head.h"
#include "splinerl/heads/iqn.h"

namespace {

namespace sh = splinerl::heads;
namespace st = splinerl::testing;
using torch::Tensor;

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
        if (kind == "iqn") c.edit_options<splinerl::heads::IqnOptions>().mean_fractions = 6;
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
          for (const auto objective : {st::Objective::None, st::Objective::Values, st::Objective::Mean}) {
            if (objective == st::Objective::Mean && pass == sh::Pass::Train) continue;  // no mean in the Train pass
            if (objective == st::Objective::Values && pass == sh::Pass::Act && kind == "iqn") continue;  // no values
            splinerl::use_kernels(splinerl::Kernels::Fast);
            const st::PassResult f = st::run_pass(*head, x, pass, objective, state, upstream, upstream_mean);
            splinerl::use_kernels(splinerl::Kernels::Reference);
            const st::PassResult r = st::run_pass(*head, x, pass, objective, state, upstream, upstream_mean);
            splinerl::use_kernels(splinerl::Kernels::Fast);
            const std::string what = name + " pass " + std::to_string(static_cast<int>(pass)) + " objective " +
                                     std::to_string(static_cast<int>(objective));
            st::expect_same(f, r, what);
            if (objective != st::Objective::None) {
              EXPECT_GT(f.grads[0].abs().sum().item<double>(), 0.0) << what;
            }
            ++cases;
          }
        }
        // The quantile function at fractions shared by the batch.
        const Tensor taus = torch::rand({5}, opts);
        splinerl::use_kernels(splinerl::Kernels::Fast);
        const Tensor qf = head->quantile_function(x, taus).detach();
        splinerl::use_kernels(splinerl::Kernels::Reference);
        const Tensor qr = head->quantile_function(x, taus).detach();
        splinerl::use_kernels(splinerl::Kernels::Fast);
        st::expect_same(qf, qr, name + " quantile function");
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

// The node keeps the features for the backward pass; writing into them after the forward
// pass would make the gradient wrong, so backward refuses with a message that says so.
TEST(CosineFused, RefusesFeaturesChangedInPlaceAfterTheForwardPass) {
  sh::HeadConfig c;
  c.kind = "iqn";
  sh::Head head = sh::make_head(c, 4, 2);
  const Tensor leaf = torch::randn({3, 4}).requires_grad_(true);
  const Tensor features = leaf * 1.0;  // not a leaf: it may be written in place
  Tensor loss = head->forward(features, sh::Pass::Train).values.sum();
  {
    torch::NoGradGuard ng;
    features.add_(1.0);
  }
  try {
    loss.backward();
    FAIL() << "backward ran on features changed in place";
  } catch (const c10::Error& e) {
    EXPECT_NE(std::string(e.what()).find("modified in place"), std::string::npos) << e.what();
  }
}
