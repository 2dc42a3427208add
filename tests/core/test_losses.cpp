// Golden values of the distributional losses, derived by hand in the comments.
#include <gtest/gtest.h>
#include <ATen/Version.h>

#include <cmath>
#include <cstring>
#include <torch/torch.h>

#include "splinerl/losses/losses.h"

namespace sl = splinerl::losses;
using torch::Tensor;

namespace {

// A float tensor's bit patterns (torch::equal takes -0 for +0).
torch::Tensor bits(const torch::Tensor& t) {
  const torch::Tensor c = t.contiguous();
  return c.scalar_type() == torch::kFloat64 ? c.view(torch::kInt64) : c.view(torch::kInt32);
}
Tensor t2(std::vector<double> v, int64_t rows = 1) {
  return torch::tensor(v, torch::kFloat64).view({rows, -1});
}
}  // namespace

TEST(QuantileHuber, HandDerivedInsideThreshold) {
  // pred = [0, 1] at taus [0.25, 0.75]; one target 0.5; kappa = 1.
  // delta_1 = 0.5 - 0 = 0.5 >= 0: weight |0.25 - 0| = 0.25, L = 0.5 * 0.25 = 0.125 -> 0.03125
  // delta_2 = 0.5 - 1 = -0.5 < 0: weight |0.75 - 1| = 0.25, L = 0.125           -> 0.03125
  // sum over i, mean over the one target: 0.0625
  Tensor l = sl::quantile_huber(t2({0, 1}), torch::tensor({0.25, 0.75}, torch::kFloat64), t2({0.5}));
  EXPECT_NEAR(l.item<double>(), 0.0625, 1e-12);
}

TEST(QuantileHuber, HandDerivedOutsideThreshold) {
  // pred = [0] at tau 0.1; targets [3, -2]; kappa = 1.
  // delta = 3: weight 0.1, L = 1 * (3 - 0.5) = 2.5 -> 0.25
  // delta = -2: weight |0.1 - 1| = 0.9, L = 2 - 0.5 = 1.5 -> 1.35
  // mean over the two targets: (0.25 + 1.35) / 2 = 0.8
  Tensor l = sl::quantile_huber(t2({0}), torch::tensor({0.1}, torch::kFloat64), t2({3, -2}));
  EXPECT_NEAR(l.item<double>(), 0.8, 1e-12);
  // kappa = 2: delta = 3 -> 0.1 * 2 * (3 - 1) = 0.4; delta = -2 inside: 0.9 * 0.5 * 4 = 1.8; mean 1.1
  Tensor l2 = sl::quantile_huber(t2({0}), torch::tensor({0.1}, torch::kFloat64), t2({3, -2}), 2.0);
  EXPECT_NEAR(l2.item<double>(), 1.1, 1e-12);
}

TEST(QuantileHuber, ZeroWhenTargetEqualsPredictionAndPermutationInvariant) {
  Tensor pred = torch::full({3, 4}, 2.5, torch::kFloat64);
  Tensor taus = (torch::arange(4, torch::kFloat64) + 0.5) / 4;
  EXPECT_EQ(sl::quantile_huber(pred, taus, pred.clone()).abs().max().item<double>(), 0.0);
  torch::manual_seed(0);
  Tensor p = torch::randn({5, 8}, torch::kFloat64), t = torch::randn({5, 8}, torch::kFloat64);
  Tensor perm = torch::randperm(8);
  Tensor a = sl::quantile_huber(p, (torch::arange(8, torch::kFloat64) + 0.5) / 8, t);
  Tensor b = sl::quantile_huber(p, (torch::arange(8, torch::kFloat64) + 0.5) / 8, t.index_select(1, perm));
  EXPECT_LT((a - b).abs().max().item<double>(), 1e-12);
}

TEST(QuantileHuber, NoGradientIntoTargetOrTaus) {
  Tensor p = torch::randn({2, 3}, torch::kFloat64).requires_grad_();
  Tensor t = torch::randn({2, 5}, torch::kFloat64).requires_grad_();
  Tensor taus = torch::rand({2, 3}, torch::kFloat64).requires_grad_();
  sl::quantile_huber(p, taus, t).sum().backward();
  EXPECT_TRUE(p.grad().defined());
  EXPECT_FALSE(t.grad().defined());
  EXPECT_FALSE(taus.grad().defined());
}

TEST(Mmd, HandDerived) {
  // pred [0, 2], target [1], k(x, y) = -|x - y|:
  // mean k(p, p) = -(0 + 2 + 2 + 0) / 4 = -1; k(t, t) = 0; mean k(p, t) = -(1 + 1) / 2 = -1
  // d^2 = -1 + 0 - 2 * (-1) = 1
  EXPECT_NEAR(sl::mmd_unrectified(t2({0, 2}), t2({1})).item<double>(), 1.0, 1e-12);
  // pred [0], target [1, 3]: k(p,p) = 0; k(t,t) = -(0 + 2 + 2 + 0) / 4 = -1; k(p,t) = -(1 + 3)/2 = -2
  // d^2 = 0 - 1 + 4 = 3
  EXPECT_NEAR(sl::mmd_unrectified(t2({0}), t2({1, 3})).item<double>(), 3.0, 1e-12);
}

TEST(Mmd, ZeroAtEqualityPermutationInvariantNoTargetGradient) {
  torch::manual_seed(1);
  Tensor p = torch::randn({4, 8}, torch::kFloat64);
  EXPECT_LT(sl::mmd_unrectified(p, p.clone()).abs().max().item<double>(), 1e-12);
  Tensor t = torch::randn({4, 8}, torch::kFloat64).requires_grad_();
  Tensor pp = p.clone().requires_grad_();
  Tensor a = sl::mmd_unrectified(pp, t);
  Tensor b = sl::mmd_unrectified(pp, t.index_select(1, torch::randperm(8)));
  EXPECT_LT((a - b).abs().max().item<double>(), 1e-12);
  a.sum().backward();
  EXPECT_TRUE(pp.grad().defined());
  EXPECT_FALSE(t.grad().defined());
}

TEST(Huber, HandDerivedAndNoTargetGradient) {
  // |d| = 0.5 -> 0.125; |d| = 3 -> 2.5
  Tensor p = torch::tensor({{0.0}, {0.0}}, torch::kFloat64).requires_grad_();
  Tensor t = torch::tensor({{0.5}, {-3.0}}, torch::kFloat64).requires_grad_();
  Tensor l = sl::huber(p, t);
  EXPECT_NEAR(l[0].item<double>(), 0.125, 1e-12);
  EXPECT_NEAR(l[1].item<double>(), 2.5, 1e-12);
  l.sum().backward();
  EXPECT_FALSE(t.grad().defined());
}

TEST(FqfFraction, GradientIsTheW1Gradient) {
  // N = 2: fractions [0, tau_1, 1]; dW1/dtau_1 = 2 Z(tau_1) - Z(hat_1) - Z(hat_0).
  Tensor f = torch::tensor({{0.0, 0.3, 1.0}}, torch::kFloat64).requires_grad_();
  Tensor hats = torch::tensor({{1.0, 4.0}}, torch::kFloat64);
  Tensor inner = torch::tensor({{2.0}}, torch::kFloat64);
  sl::fqf_fraction(f, hats, inner).sum().backward();
  EXPECT_NEAR(f.grad()[0][1].item<double>(), 2 * 2.0 - 4.0 - 1.0, 1e-12);
  EXPECT_EQ(f.grad()[0][0].item<double>(), 0.0);
  EXPECT_EQ(f.grad()[0][2].item<double>(), 0.0);
}

TEST(Losses, ShapeErrorsNameTheArgument) {
  EXPECT_THROW(sl::quantile_huber(torch::zeros({2}), torch::zeros({2}), torch::zeros({2, 1})), c10::Error);
  EXPECT_THROW(sl::quantile_huber(torch::zeros({2, 3}), torch::zeros({4}), torch::zeros({2, 1})), c10::Error);
  EXPECT_THROW(sl::mmd_unrectified(torch::zeros({2, 3}), torch::zeros({3, 3})), c10::Error);
}

// The fused quantile Huber loss (one loop, one autograd node) against the reference made
// of tensor operations: the same bits, value and gradient, over shapes, taus layouts, both
// float types, the threshold's two sides (many |delta| near kappa) and two incoming
// gradients (the batch mean an update takes, and random weights).
TEST(QuantileHuber, FusedGivesTheReferencesBitsValueAndGradient) {
  torch::manual_seed(21);
  struct Case {
    int64_t B, N, M;
    int tau_layout;  // 0: [N], 1: [1, N], 2: [B, N]
    double kappa;
  };
  const std::vector<Case> cases = {{32, 8, 8, 1, 1.0},  {32, 8, 8, 2, 1.0}, {64, 32, 32, 0, 1.0}, {7, 5, 3, 2, 0.5},
                                   {16, 24, 24, 1, 2.0}, {3, 1, 40, 0, 1.0}, {5, 17, 9, 2, 1e-3}};
  int compared = 0;
  for (const auto dtype : {torch::kFloat32, torch::kFloat64}) {
    for (const Case& c : cases) {
      for (int upstream = 0; upstream < 2; ++upstream) {
        const auto opts = torch::TensorOptions().dtype(dtype);
        Tensor base = torch::randn({c.B, c.N}, opts) * 1.5;
        Tensor target = torch::randn({c.B, c.M}, opts) * 1.5;
        // A quarter of the targets at exactly kappa from a prediction, and some just beyond.
        target.narrow(1, 0, std::min<int64_t>(c.M, 2)).copy_(base.narrow(1, 0, 1) + c.kappa);
        Tensor taus;
        if (c.tau_layout == 2) {
          taus = torch::rand({c.B, c.N}, opts);
        } else {
          taus = (torch::arange(c.N, opts) + 0.5) / static_cast<double>(c.N);
          if (c.tau_layout == 1) taus = taus.unsqueeze(0);
        }
        Tensor weights = torch::rand({c.B}, opts);
        Tensor p1 = base.clone().requires_grad_(true), p2 = base.clone().requires_grad_(true);
        Tensor l1 = sl::quantile_huber(p1, taus, target, c.kappa);
        Tensor l2 = sl::quantile_huber_reference(p2, taus, target, c.kappa);
        ASSERT_EQ(l1.scalar_type(), dtype);
        ASSERT_TRUE(torch::equal(bits(l1), bits(l2))) << "value, B " << c.B << " N " << c.N << " M " << c.M << " kappa "
                                          << c.kappa << ": largest difference " << (l1 - l2).abs().max().item<double>();
        if (upstream == 0) {
          l1.mean().backward();
          l2.mean().backward();
        } else {
          (l1 * weights).sum().backward();
          (l2 * weights).sum().backward();
        }
        ASSERT_TRUE(torch::equal(bits(p1.grad()), bits(p2.grad())))
            << "gradient, B " << c.B << " N " << c.N << " M " << c.M << " kappa " << c.kappa << " upstream "
            << upstream << ": largest difference " << (p1.grad() - p2.grad()).abs().max().item<double>();
        ASSERT_GT(p1.grad().abs().max().item<double>(), 0.0);
        ++compared;
      }
    }
  }
  EXPECT_EQ(compared, 28);
}

TEST(QuantileHuber, FusedLossWithoutGradientAndTwiceBackward) {
  Tensor p = torch::randn({4, 3}), taus = torch::rand({3}), target = torch::randn({4, 5});
  EXPECT_FALSE(sl::quantile_huber(p, taus, target).requires_grad());
  Tensor q = p.clone().requires_grad_(true);
  Tensor l = sl::quantile_huber(q, taus, target).sum();
  l.backward();
  EXPECT_THROW(l.backward(), c10::Error);
}

TEST(Huber, FusedGivesTheReferencesBitsValueAndGradient) {
  torch::manual_seed(22);
  int compared = 0;
  for (const auto dtype : {torch::kFloat32, torch::kFloat64}) {
    for (const double kappa : {1.0, 0.3}) {
      for (const auto& shape : std::vector<std::vector<int64_t>>{{32, 1}, {64}, {5, 3, 2}}) {
        const auto opts = torch::TensorOptions().dtype(dtype);
        Tensor base = torch::randn(shape, opts) * 2, target = torch::randn(shape, opts) * 2;
        target.view(-1).narrow(0, 0, 1).copy_(base.view(-1).narrow(0, 0, 1) + kappa);  // exactly at kappa
        Tensor p1 = base.clone().requires_grad_(true), p2 = base.clone().requires_grad_(true);
        Tensor l1 = sl::huber(p1, target, kappa), l2 = sl::huber_reference(p2, target, kappa);
        ASSERT_TRUE(torch::equal(bits(l1), bits(l2))) << "value, kappa " << kappa;
        Tensor w = torch::rand({shape[0]}, opts);
        (l1 * w).sum().backward();
        (l2 * w).sum().backward();
        ASSERT_TRUE(torch::equal(bits(p1.grad()), bits(p2.grad())))
            << "gradient, kappa " << kappa << ": largest difference " << (p1.grad() - p2.grad()).abs().max().item<double>();
        ASSERT_GT(p1.grad().abs().max().item<double>(), 0.0);
        ++compared;
      }
    }
  }
  EXPECT_EQ(compared, 12);
}

TEST(Mmd, FusedGivesTheReferencesBitsValueAndGradient) {
  torch::manual_seed(23);
  int compared = 0;
  for (const auto dtype : {torch::kFloat32, torch::kFloat64}) {
    for (const auto& [B, N, M] : std::vector<std::tuple<int64_t, int64_t, int64_t>>{{32, 8, 8}, {64, 32, 32}, {5, 3, 7}}) {
      const auto opts = torch::TensorOptions().dtype(dtype);
      Tensor base = torch::randn({B, N}, opts), target = torch::randn({B, M}, opts);
      target.narrow(1, 0, 1).copy_(base.narrow(1, 0, 1));  // ties: sgn 0
      Tensor p1 = base.clone().requires_grad_(true), p2 = base.clone().requires_grad_(true);
      Tensor l1 = sl::mmd_unrectified(p1, target), l2 = sl::mmd_unrectified_reference(p2, target);
      ASSERT_TRUE(torch::equal(bits(l1), bits(l2))) << "value, N " << N << ": " << (l1 - l2).abs().max().item<double>();
      Tensor w = torch::rand({B}, opts);
      (l1 * w).sum().backward();
      (l2 * w).sum().backward();
      ASSERT_TRUE(torch::equal(bits(p1.grad()), bits(p2.grad())))
          << "gradient, N " << N << ": largest difference " << (p1.grad() - p2.grad()).abs().max().item<double>();
      ++compared;
    }
  }
  EXPECT_EQ(compared, 6);
}

// Where ATen runs its AVX2 kernels (this project's machines), the probe must find the loop
// in ATen's order; otherwise the loops below would go untested behind ATen's own mean.
TEST(SumLoop, ServesWhereAtenRunsItsAvx2Kernels) {
  const bool avx2 = at::show_config().find("CPU capability usage: AVX2") != std::string::npos;
  if (!avx2) GTEST_SKIP() << "ATen does not run its AVX2 kernels here; the means are ATen's";
  EXPECT_TRUE(sl::sum_loop_matches_aten());
}

// mean_last_dim against mean(-1), bit for bit: every length up to 40 (the loop serves 1-4,
// 8, 16, 24 and 32; the others go to ATen), values over 30 binades with zeros of both
// signs, a non-contiguous input, and a tensor that needs a gradient (ATen's, with its graph).
TEST(SumLoop, MeanLastDimGivesTheBitsOfMean) {
  torch::manual_seed(5);
  for (int64_t n = 1; n <= 40; ++n) {
    for (int trial = 0; trial < 20; ++trial) {
      Tensor t = torch::randn({6, 2, n}) * torch::exp(torch::randn({6, 2, n}) * 5);
      t.view(-1)[trial % t.numel()] = (trial % 2) ? -0.0 : 0.0;
      const Tensor ours = sl::mean_last_dim(t), aten = t.mean(-1);
      ASSERT_EQ(ours.sizes(), aten.sizes());
      ASSERT_EQ(std::memcmp(ours.data_ptr<float>(), aten.data_ptr<float>(), sizeof(float) * aten.numel()), 0)
          << "n " << n << " trial " << trial;
    }
  }
  const Tensor wide = torch::randn({8, 5});
  EXPECT_TRUE(torch::equal(sl::mean_last_dim(wide.t()), wide.t().mean(-1)));  // not contiguous
  Tensor leaf = torch::randn({4, 8}).requires_grad_();
  const Tensor m = sl::mean_last_dim(leaf);
  ASSERT_TRUE(m.requires_grad());
  m.sum().backward();
  EXPECT_TRUE(torch::equal(leaf.grad(), torch::full({4, 8}, 1.0f / 8)));
}

// batch_mean against loss.mean(), value and gradient bit for bit, for batch sizes the loop
// serves and others, through a graph whose gradient depends on the mean's.
TEST(SumLoop, BatchMeanGivesTheMeanAndItsGradient) {
  torch::manual_seed(6);
  for (int64_t B : {1, 2, 3, 4, 5, 8, 16, 24, 31, 32, 64}) {
    for (int trial = 0; trial < 20; ++trial) {
      const Tensor base = torch::randn({B}) * torch::exp(torch::randn({B}) * 4), w = torch::randn({B});
      const double scale = std::exp(torch::randn({}).item<double>() * 3);  // the incoming gradient
      Tensor a = base.clone().requires_grad_(), b = base.clone().requires_grad_();
      const Tensor ours = sl::batch_mean(a * w), aten = (b * w).mean();
      ASSERT_EQ(ours.dim(), 0);
      const float x = ours.item<float>(), y = aten.item<float>();
      ASSERT_EQ(std::memcmp(&x, &y, sizeof x), 0) << "B " << B;
      (ours * scale).backward();
      (aten * scale).backward();
      ASSERT_EQ(std::memcmp(a.grad().data_ptr<float>(), b.grad().data_ptr<float>(), sizeof(float) * B), 0)
          << "B " << B << " trial " << trial;
    }
  }
  const Tensor plain = torch::randn({32});
  EXPECT_FALSE(sl::batch_mean(plain).requires_grad());
  EXPECT_THROW(sl::batch_mean(torch::randn({4, 8})), c10::Error);
}

// NaNs of both signs in what the loops sum: the results are ATen's NaNs, sign included
// (episodes.csv prints "nan" or "-nan").
TEST(SumLoop, NansOfBothSignsGiveAtensNans) {
  torch::manual_seed(8);
  const uint32_t payloads[] = {0xffc00000u, 0x7fc00001u, 0x7fc00000u};
  for (int trial = 0; trial < 60; ++trial) {
    Tensor t = torch::randn({5, 8}), loss = torch::randn({32});
    for (int k = 0; k < 3; ++k) {
      float nan;
      std::memcpy(&nan, &payloads[(trial + k) % 3], sizeof nan);
      t.view(-1)[(trial * 5 + k * 3) % 40] = nan;
      loss[(trial + 11 * k) % 32] = nan;
    }
    const Tensor ours = sl::mean_last_dim(t), aten = t.mean(-1);
    ASSERT_EQ(std::memcmp(ours.data_ptr<float>(), aten.data_ptr<float>(), sizeof(float) * 5), 0) << "trial " << trial;
    const float a = sl::batch_mean(loss).item<float>(), b = loss.mean().item<float>();
    ASSERT_EQ(std::memcmp(&a, &b, sizeof a), 0) << "trial " << trial;
  }
}

// NaNs of both signs among the predictions: the fused loss's value has the reference's NaNs,
// sign and payload included (its mean(2).sum(1) by the loop falls back to ATen's for them).
// Its gradient does not follow the reference's where a prediction is NaN: the reference's
// graph multiplies a zero gradient by the NaN delta (where's backward into 0.5 d^2), the
// fused kernel selects the branch and gives 0; so only the value is compared here.
TEST(QuantileHuber, NansOfBothSignsGiveTheReferencesNanValues) {
  torch::manual_seed(9);
  const uint32_t payloads[] = {0xffc00000u, 0x7fc00001u, 0x7fc00000u};
  int nan_rows = 0;
  for (int trial = 0; trial < 30; ++trial) {
    Tensor base = torch::randn({32, 8}), target = torch::randn({32, 8});
    for (int k = 0; k < 3; ++k) {
      float nan;
      std::memcpy(&nan, &payloads[(trial + k) % 3], sizeof nan);
      base.view(-1)[(trial * 13 + k * 5) % 256] = nan;
    }
    const Tensor taus = (torch::arange(8, torch::kFloat32) + 0.5) / 8.0;
    const Tensor l1 = sl::quantile_huber(base, taus, target), l2 = sl::quantile_huber_reference(base, taus, target);
    ASSERT_EQ(std::memcmp(l1.data_ptr<float>(), l2.data_ptr<float>(), sizeof(float) * 32), 0) << "trial " << trial;
    nan_rows += l1.isnan().sum().item<int>();
  }
  EXPECT_GT(nan_rows, 0);
}
