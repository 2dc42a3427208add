// The flat-buffer optimizers (nets/optim.h) against LibTorch's own Adam and RMSprop:
// same bits, step for step, on random problems; checkpoints readable both ways.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <sstream>

#include <ATen/Version.h>

#include <random>

#include "../../src/nets/optim_kernels.h"
#include "splinerl/nets/mlp.h"
#include "splinerl/nets/optim.h"

namespace {

using splinerl::nets::FlatParameters;
using splinerl::nets::FusedAdam;
using splinerl::nets::FusedAdamOptions;
using splinerl::nets::FusedRmsprop;
using splinerl::nets::FusedRmspropOptions;
using torch::Tensor;

// A small network with odd sizes, so that every tensor has a tail outside ATen's vector
// loop, and a tanh so that gradients change from step to step.
struct Net : torch::nn::Module {
  Net() {
    a = register_module("a", torch::nn::Linear(5, 13));
    b = register_module("b", torch::nn::Linear(13, 7));
    c = register_module("c", torch::nn::Linear(7, 3));
  }
  Tensor forward(Tensor x) { return c(torch::tanh(b(torch::relu(a(x))))); }
  torch::nn::Linear a{nullptr}, b{nullptr}, c{nullptr};
};

void copy_params(Net& to, Net& from) {
  torch::NoGradGuard ng;
  auto t = to.parameters(), f = from.parameters();
  for (size_t i = 0; i < t.size(); ++i) t[i].copy_(f[i]);
}

void copy_params_of(torch::nn::Module& to, torch::nn::Module& from) {
  torch::NoGradGuard ng;
  auto t = to.parameters(), f = from.parameters();
  for (size_t i = 0; i < t.size(); ++i) t[i].copy_(f[i]);
}

// Bitwise equality of two parameter lists; names the first tensor that differs.
::testing::AssertionResult same_bits(const std::vector<Tensor>& x, const std::vector<Tensor>& y) {
  if (x.size() != y.size()) return ::testing::AssertionFailure() << "different counts";
  for (size_t i = 0; i < x.size(); ++i) {
    const Tensor a = x[i].detach().contiguous(), b = y[i].detach().contiguous();
    if (a.sizes() != b.sizes() ||
        std::memcmp(a.data_ptr<float>(), b.data_ptr<float>(), sizeof(float) * static_cast<size_t>(a.numel())) != 0) {
      return ::testing::AssertionFailure() << "tensor " << i << " differs; largest difference "
                                           << (a - b).abs().max().item<double>();
    }
  }
  return ::testing::AssertionSuccess();
}

double loss_of(Net& net, const Tensor& x, const Tensor& y) {
  Tensor loss = (net.forward(x) - y).pow(2).mean();
  loss.backward();
  return loss.item<double>();
}

struct AdamCase {
  double lr, eps, weight_decay, beta1, beta2;
};

FusedAdamOptions options_of(const AdamCase& c) {
  FusedAdamOptions o;
  o.lr = c.lr;
  o.eps = c.eps;
  o.weight_decay = c.weight_decay;
  o.beta1 = c.beta1;
  o.beta2 = c.beta2;
  return o;
}

class FusedAdamMatchesTorch : public ::testing::TestWithParam<AdamCase> {};

TEST_P(FusedAdamMatchesTorch, StepForStepToTheLastBit) {
  const AdamCase c = GetParam();
  torch::manual_seed(7);
  Net ref, ours;
  copy_params(ours, ref);
  torch::optim::Adam torch_adam(ref.parameters(), torch::optim::AdamOptions(c.lr)
                                                      .betas(std::make_tuple(c.beta1, c.beta2))
                                                      .eps(c.eps)
                                                      .weight_decay(c.weight_decay));
  const FusedAdamOptions o = options_of(c);
  FusedAdam fused(ours.parameters(), o);
  ASSERT_TRUE(same_bits(ours.parameters(), ref.parameters()));  // flattening keeps the values
  for (int step = 0; step < 200; ++step) {
    const Tensor x = torch::randn({17, 5}), y = torch::randn({17, 3});
    torch_adam.zero_grad();
    fused.zero_grad();
    const double l1 = loss_of(ref, x, y), l2 = loss_of(ours, x, y);
    ASSERT_EQ(l1, l2) << "step " << step;
    torch_adam.step();
    fused.step();
    ASSERT_TRUE(same_bits(ours.parameters(), ref.parameters())) << "after step " << step;
  }
  // The parameters moved (the test compares something).
  Net fresh;
  EXPECT_FALSE(same_bits(ours.parameters(), fresh.parameters()));
}

// step_with_grad_norm: one pass over the gradients for the step and the logged norm. It
// must take step()'s step and return grad_norm's norm (taken before the step), bit for bit,
// the net's odd sizes giving every remainder of the eight-lane loop but 2 and 6; and a NaN
// gradient must give grad_norm's NaN (ATen's sign) after the same step.
TEST_P(FusedAdamMatchesTorch, StepWithGradNormGivesTheStepAndTheNormOfGradNorm) {
  const AdamCase c = GetParam();
  torch::manual_seed(8);
  Net a, b;
  copy_params(b, a);
  const FusedAdamOptions o = options_of(c);
  FusedAdam separate(a.parameters(), o), together(b.parameters(), o);
  for (int step = 0; step < 200; ++step) {
    const Tensor x = torch::randn({17, 5}), y = torch::randn({17, 3});
    separate.zero_grad();
    together.zero_grad();
    loss_of(a, x, y);
    loss_of(b, x, y);
    if (step == 199) {  // a NaN in one gradient
      torch::NoGradGuard ng;
      a.b->weight.grad()[2][3] = std::nan("");
      b.b->weight.grad()[2][3] = std::nan("");
    }
    separate.flat().bind();
    const double expected = splinerl::nets::grad_norm(separate.params());
    separate.step();
    const double got = together.step_with_grad_norm();
    ASSERT_EQ(std::memcmp(&expected, &got, sizeof got), 0) << "step " << step << ": " << expected << " " << got;
    if (step < 199) {
      ASSERT_TRUE(same_bits(b.parameters(), a.parameters())) << "after step " << step;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Options, FusedAdamMatchesTorch,
                         ::testing::Values(AdamCase{1e-3, 1e-8, 0.0, 0.9, 0.999},     // the presets
                                           AdamCase{1e-2, 0.01 / 32, 0.0, 0.9, 0.999},  // a large eps
                                           AdamCase{3e-4, 1e-8, 1e-2, 0.9, 0.999},    // DDPG's critic decay
                                           AdamCase{5e-2, 1e-6, 0.1, 0.5, 0.9},
                                           // beta2 0.9: from step 158 on sqrt(bias_correction2)
                                           // rounds to 1.0f, where the loop skips its division
                                           // (with and without decay).
                                           AdamCase{1e-2, 1e-8, 0.0, 0.9, 0.9}));

// zero_grad releases the gradients and bind() copies the new ones into the flat buffer:
// a parameter that a step's loss does not reach must step with a zero gradient (not the
// previous step's, which its slot still holds), and two backward passes before a step
// must add up as LibTorch's in-place gradients do.
TEST(FusedAdam, MatchesTorchWhenALossMissesParametersOrTwoLossesAdd) {
  torch::manual_seed(11);
  Net ref, ours;
  copy_params(ours, ref);
  torch::optim::Adam torch_adam(ref.parameters(), torch::optim::AdamOptions(1e-2));
  FusedAdamOptions o;
  o.lr = 1e-2;
  FusedAdam fused(ours.parameters(), o);
  auto head_only = [](Net& net, const Tensor& h, const Tensor& y) {  // reaches c, not a or b
    (net.c(h) - y).pow(2).mean().backward();
  };
  for (int step = 0; step < 60; ++step) {
    const Tensor x = torch::randn({6, 5}), h = torch::randn({6, 7}), y = torch::randn({6, 3});
    torch_adam.zero_grad();
    fused.zero_grad();
    if (step % 3 == 1) {  // (after step 0, so that LibTorch holds a gradient for every parameter)
      head_only(ref, h, y);
      head_only(ours, h, y);
    } else {
      loss_of(ref, x, y);
      loss_of(ours, x, y);
      if (step % 3 == 2) {  // a second loss added to the same gradients
        head_only(ref, h, y);
        head_only(ours, h, y);
      }
    }
    torch_adam.step();
    fused.step();
    ASSERT_TRUE(same_bits(ours.parameters(), ref.parameters())) << "after step " << step;
  }
}

TEST(FusedRmsprop, MatchesTorchStepForStepToTheLastBit) {
  torch::manual_seed(8);
  Net ref, ours;
  copy_params(ours, ref);
  torch::optim::RMSprop torch_rms(ref.parameters(), torch::optim::RMSpropOptions(1e-3));
  FusedRmspropOptions o;
  o.lr = 1e-3;
  FusedRmsprop fused(ours.parameters(), o);
  for (int step = 0; step < 200; ++step) {
    const Tensor x = torch::randn({9, 5}), y = torch::randn({9, 3});
    torch_rms.zero_grad();
    fused.zero_grad();
    loss_of(ref, x, y);
    loss_of(ours, x, y);
    torch_rms.step();
    fused.step();
    ASSERT_TRUE(same_bits(ours.parameters(), ref.parameters())) << "after step " << step;
  }
}

// A plain loop of Adam's formula in double, without LibTorch's float rounding: the fused
// step stays within float precision of it (a check of the formula that does not lean on
// LibTorch's implementation).
TEST(FusedAdam, FollowsAdamsFormula) {
  Tensor p = torch::tensor({0.5f, -1.0f, 2.0f}).requires_grad_(true);
  FusedAdamOptions o;
  o.lr = 0.1;
  FusedAdam adam({p}, o);
  double q[3] = {0.5, -1.0, 2.0}, m[3] = {0, 0, 0}, v[3] = {0, 0, 0};
  for (int t = 1; t <= 20; ++t) {
    adam.zero_grad();
    (p * p).sum().backward();  // gradient 2p
    adam.step();
    for (int i = 0; i < 3; ++i) {
      const double g = 2 * q[i];
      m[i] = 0.9 * m[i] + 0.1 * g;
      v[i] = 0.999 * v[i] + 0.001 * g * g;
      const double mh = m[i] / (1 - std::pow(0.9, t)), vh = v[i] / (1 - std::pow(0.999, t));
      q[i] -= 0.1 * mh / (std::sqrt(vh) + 1e-8);
    }
  }
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(p[i].item<double>(), q[i], 1e-5) << i;
  EXPECT_EQ(adam.steps(), 20);
}

// Module::load replaces a parameter's storage (InputArchive::read calls set_): the next
// step ties it to the flat buffer again, and updates the loaded values.
TEST(FlatParameters, StepAfterModuleLoadUpdatesTheLoadedParameters) {
  torch::manual_seed(9);
  Net a, b;
  FusedAdam adam(a.parameters(), FusedAdamOptions{});
  std::stringstream buf;
  {
    torch::serialize::OutputArchive ar;
    b.save(ar);
    ar.save_to(buf);
  }
  torch::serialize::InputArchive in;
  in.load_from(buf);
  a.load(in);
  ASSERT_TRUE(same_bits(a.parameters(), b.parameters()));
  const Tensor x = torch::randn({4, 5}), y = torch::randn({4, 3});
  adam.zero_grad();
  loss_of(a, x, y);
  adam.step();
  EXPECT_FALSE(same_bits(a.parameters(), b.parameters()));
  // LibTorch's own zero_grad works on the flat gradients (they are not autograd views),
  // and a Module::zero_grad that drops them is mended at the next step.
  torch::optim::SGD sgd(a.parameters(), torch::optim::SGDOptions(0.1));
  EXPECT_NO_THROW(sgd.zero_grad());
  a.zero_grad();
  loss_of(a, x, y);
  adam.step();
  // The flat buffer holds the module's parameters again.
  FlatParameters& flat = adam.flat();
  EXPECT_FALSE(flat.bind());
  EXPECT_EQ(a.parameters()[0].data_ptr(), static_cast<void*>(flat.value_data()));
}

// Checkpoints: a FusedAdam archive loads into torch::optim::Adam and the other way
// round (checkpoints from before the fused optimizer), and the runs go on identically.
TEST(FusedAdam, CheckpointsAreTorchAdamArchivesBothWays) {
  torch::manual_seed(10);
  Net ref, ours;
  copy_params(ours, ref);
  torch::optim::Adam torch_adam(ref.parameters(), torch::optim::AdamOptions(1e-2));
  FusedAdamOptions o;
  o.lr = 1e-2;
  FusedAdam fused(ours.parameters(), o);
  auto run = [&](int steps) {
    for (int s = 0; s < steps; ++s) {
      const Tensor x = torch::randn({6, 5}), y = torch::randn({6, 3});
      torch_adam.zero_grad();
      fused.zero_grad();
      loss_of(ref, x, y);
      loss_of(ours, x, y);
      torch_adam.step();
      fused.step();
    }
  };
  run(15);
  // Swap states through archives: torch's into a new FusedAdam, ours into a new torch Adam.
  std::stringstream from_torch, from_fused;
  {
    torch::serialize::OutputArchive a, b;
    torch_adam.save(a);
    a.save_to(from_torch);
    fused.save(b);
    b.save_to(from_fused);
  }
  Net ref2, ours2;
  copy_params(ref2, ours);
  copy_params(ours2, ref);
  torch::optim::Adam torch_adam2(ref2.parameters(), torch::optim::AdamOptions(1e-2));
  FusedAdam fused2(ours2.parameters(), o);
  {
    torch::serialize::InputArchive a, b;
    a.load_from(from_torch);
    fused2.load(a);
    b.load_from(from_fused);
    torch_adam2.load(b);
  }
  EXPECT_EQ(fused2.steps(), 15);
  for (int s = 0; s < 10; ++s) {
    const Tensor x = torch::randn({6, 5}), y = torch::randn({6, 3});
    for (auto* n : {&ref, &ours, &ref2, &ours2}) n->zero_grad();
    torch_adam.zero_grad();
    fused.zero_grad();
    torch_adam2.zero_grad();
    fused2.zero_grad();
    for (auto* n : {&ref, &ours, &ref2, &ours2}) loss_of(*n, x, y);
    torch_adam.step();
    fused.step();
    torch_adam2.step();
    fused2.step();
  }
  EXPECT_TRUE(same_bits(ours2.parameters(), ref.parameters()));
  EXPECT_TRUE(same_bits(ref2.parameters(), ours.parameters()));
  EXPECT_TRUE(same_bits(ours.parameters(), ref.parameters()));
}

TEST(FusedAdam, RefusesACheckpointOfAnotherNetworkWithAMessage) {
  torch::manual_seed(11);
  Net net;
  FusedAdam adam(net.parameters(), FusedAdamOptions{});
  adam.zero_grad();
  loss_of(net, torch::randn({2, 5}), torch::randn({2, 3}));
  adam.step();
  std::stringstream buf;
  {
    torch::serialize::OutputArchive ar;
    adam.save(ar);
    ar.save_to(buf);
  }
  // Same number of tensors, other shapes.
  std::vector<Tensor> other;
  for (const auto& p : net.parameters()) other.push_back(torch::zeros({p.numel() + 1}).requires_grad_(true));
  FusedAdam wrong(other, FusedAdamOptions{});
  torch::serialize::InputArchive in;
  in.load_from(buf);
  try {
    wrong.load(in);
    FAIL() << "a checkpoint of other shapes loaded";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("exp_avg for parameter 0 has shape"), std::string::npos) << e.what();
  }
}

// nets::soft_update's loop against the two ATen operations it replaces.
TEST(SoftUpdate, GivesTheBitsOfMulThenAddWithAlpha) {
  torch::manual_seed(12);
  Net target, online, expected;
  copy_params(expected, target);
  for (const double sigma : {0.005, 0.3}) {
    splinerl::nets::soft_update(target, online, sigma);
    {
      torch::NoGradGuard ng;
      auto e = expected.parameters(), o = online.parameters();
      for (size_t i = 0; i < e.size(); ++i) e[i].mul_(1.0 - sigma).add_(o[i], sigma);
    }
    ASSERT_TRUE(same_bits(target.parameters(), expected.parameters())) << sigma;
  }
  EXPECT_FALSE(same_bits(target.parameters(), online.parameters()));
}

TEST(FlatParameters, RefusesWhatItCannotFlatten) {
  EXPECT_THROW(FlatParameters({torch::zeros({3}, torch::kFloat64)}), std::invalid_argument);
  Tensor p = torch::zeros({3}).requires_grad_(true);
  EXPECT_THROW(FlatParameters({p, p}), std::invalid_argument);
}

}  // namespace

namespace {

// The fused ReLU MLP (one autograd node) against Linear + relu modules: the same output
// and the same gradients, weights, biases and input, to the last bit.
TEST(FusedMlp, GivesTheBitsOfLinearAndReluModules) {
  for (const auto& hidden : std::vector<std::vector<int64_t>>{{128, 128}, {400, 300}, {13, 7, 5}}) {
    for (const int64_t batch : {32, 64, 5}) {
      torch::manual_seed(30);
      splinerl::nets::Mlp fused(6, hidden), plain(6, hidden);
      copy_params_of(*plain, *fused);
      Tensor x0 = torch::randn({batch, 6});
      Tensor x1 = x0.clone().requires_grad_(true), x2 = x0.clone().requires_grad_(true);
      Tensor y1 = fused->forward(x1), y2 = plain->forward_unfused(x2);
      ASSERT_TRUE(torch::equal(y1, y2));
      ASSERT_EQ(std::string(y1.grad_fn()->name()), "ReluMlpBackward");
      Tensor w = torch::randn(y1.sizes());
      (y1 * w).sum().backward();
      (y2 * w).sum().backward();
      ASSERT_TRUE(same_bits({x1.grad()}, {x2.grad()})) << "input gradient";
      auto g1 = fused->parameters(), g2 = plain->parameters();
      for (size_t i = 0; i < g1.size(); ++i) {
        ASSERT_TRUE(same_bits({g1[i].grad()}, {g2[i].grad()})) << "parameter " << i << " batch " << batch;
      }
    }
  }
}

TEST(FusedMlp, NoGraphWithoutGradientAndRefusesAnInputChangedInPlace) {
  splinerl::nets::Mlp mlp(3, std::vector<int64_t>{4});
  {
    torch::NoGradGuard ng;
    EXPECT_FALSE(mlp->forward(torch::randn({2, 3})).requires_grad());
  }
  Tensor x = torch::randn({2, 3}).requires_grad_(true);
  Tensor y = mlp->forward(x * 1.0);
  Tensor z = mlp->forward(x);
  {
    torch::NoGradGuard ng;
    x.mul_(2.0);
  }
  EXPECT_NO_THROW(y.sum().backward());  // its input was x * 1.0, untouched
  EXPECT_THROW(z.sum().backward(), c10::Error);
}

}  // namespace

namespace {

// at::norm's bits from its own kernel, or a reason why not.
::testing::AssertionResult norm_bits_equal(const Tensor& t) {
  const float aten = t.norm().item<float>();
  const float ours = splinerl::nets::kernels::aten_avx2_norm(t.data_ptr<float>(), t.numel());
  if (std::memcmp(&aten, &ours, sizeof aten) == 0) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "length " << t.numel() << ": at::norm " << aten << ", loop " << ours;
}

}  // namespace

// Where ATen says it runs its AVX2 kernels (this project's machines), the probe must find
// the loop equal to at::norm: otherwise grad_norm falls back to ATen and the loop below
// would go untested.
TEST(GradNorm, TheLoopServesWhereAtenRunsItsAvx2Kernels) {
  const bool avx2 = at::show_config().find("CPU capability usage: AVX2") != std::string::npos;
  if (!avx2) GTEST_SKIP() << "ATen does not run its AVX2 kernels here; grad_norm calls at::norm";
  EXPECT_TRUE(splinerl::nets::norm_loop_matches_aten());
}

// The loop against at::norm on random vectors: lengths 0 to 70,000 (every remainder of
// the 8-lane loop and of its tail among them), values over 40 binades, zeros, and
// infinities and NaN.
TEST(GradNorm, LoopGivesTheBitsOfAtNorm) {
  if (!splinerl::nets::norm_loop_matches_aten()) GTEST_SKIP() << "the probe found another ATen kernel";
  torch::manual_seed(11);
  std::mt19937 rng(11);
  for (int trial = 0; trial < 3000; ++trial) {
    const int64_t n = trial < 400 ? trial % 100
                                  : static_cast<int64_t>(std::exp(std::uniform_real_distribution<double>(0, 11.2)(rng)));
    const double scale = std::exp(std::uniform_real_distribution<double>(-14, 14)(rng));
    Tensor t = torch::randn({n}) * scale;
    if (trial % 5 == 0 && n > 0) t[static_cast<int64_t>(rng() % n)] = 0.0;
    ASSERT_TRUE(norm_bits_equal(t)) << "trial " << trial;
  }
  for (float special : {INFINITY, -INFINITY, NAN, 1e-41f, 3e38f}) {
    Tensor t = torch::randn({13});
    t[5] = special;
    EXPECT_TRUE(norm_bits_equal(t)) << special;
  }
}

// grad_norm against its formula in ATen (one norm per gradient, the norm of their stack),
// loop or not: over a network whose tensors have every size class, with one parameter
// without a gradient.
TEST(GradNorm, EqualsTheNormOfTheStackOfAtNorms) {
  torch::manual_seed(3);
  Net net;
  torch::nn::Linear unused(3, 2);
  for (int step = 0; step < 50; ++step) {
    net.zero_grad();
    loss_of(net, torch::randn({17, 5}) * (1 + step), torch::randn({17, 3}));
    std::vector<Tensor> params = net.parameters();
    params.push_back(unused->weight);
    std::vector<Tensor> norms;
    for (const auto& p : params) {
      if (p.grad().defined()) norms.push_back(p.grad().norm());
    }
    const double expected = torch::stack(norms).norm().item<double>();
    const double got = splinerl::nets::grad_norm(params);
    ASSERT_EQ(std::memcmp(&expected, &got, sizeof got), 0) << "step " << step << ": " << expected << " vs " << got;
  }
  EXPECT_EQ(splinerl::nets::grad_norm({unused->weight}), 0.0);
}

namespace {
// Random gradients with two NaNs in them, of the sign and payload that `trial` picks, in
// two of the tensors (the NaN tests' construction).
void random_gradients_with_two_nans(std::vector<Tensor>& params, int trial) {
  const uint32_t payloads[] = {0xffc00000u, 0x7fc00001u, 0x7fc00000u, 0xffc00007u};
  for (auto& p : params) p.grad().copy_(torch::randn(p.sizes()));
  for (int k = 0; k < 2; ++k) {
    Tensor g = params[(trial + 3 * k) % params.size()].grad().view(-1);
    float nan;
    std::memcpy(&nan, &payloads[(trial + k) % 4], sizeof nan);
    g[(trial * 7 + k) % g.numel()] = nan;
  }
}
}  // namespace

// Gradients with NaNs of both signs (and other payloads): the norm's NaN has at::norm's
// bits (sign included, which episodes.csv shows as "nan" or "-nan").
TEST(GradNorm, NansOfBothSignsGiveAtNormsNan) {
  torch::manual_seed(4);
  Net net;
  loss_of(net, torch::randn({17, 5}), torch::randn({17, 3}));
  std::vector<Tensor> params = net.parameters();
  int differing_signs = 0;
  for (int trial = 0; trial < 64; ++trial) {
    torch::NoGradGuard ng;
    random_gradients_with_two_nans(params, trial);
    std::vector<Tensor> norms;
    for (const auto& p : params) norms.push_back(p.grad().norm());
    const double expected = torch::stack(norms).norm().item<double>();
    const double got = splinerl::nets::grad_norm(params);
    ASSERT_EQ(std::memcmp(&expected, &got, sizeof got), 0) << "trial " << trial;
    differing_signs += std::signbit(expected) ? 1 : 0;
  }
  EXPECT_GT(differing_signs, 0);  // both signs occurred
  EXPECT_LT(differing_signs, 64);
}

// step_with_grad_norm with NaNs of both signs in the gradients (GradNorm.NansOfBothSigns'
// construction): ATen's NaN, as grad_norm gives it.
TEST(FusedAdam, StepWithGradNormGivesGradNormsNanOfBothSigns) {
  torch::manual_seed(4);
  Net net;
  FusedAdam adam(net.parameters(), FusedAdamOptions{});
  int negative = 0;
  for (int trial = 0; trial < 64; ++trial) {
    adam.zero_grad();
    loss_of(net, torch::randn({17, 5}), torch::randn({17, 3}));
    std::vector<Tensor> params = net.parameters();
    {
      torch::NoGradGuard ng;
      random_gradients_with_two_nans(params, trial);
    }
    const double expected = splinerl::nets::grad_norm(params);
    const double got = adam.step_with_grad_norm();
    ASSERT_EQ(std::memcmp(&expected, &got, sizeof got), 0) << "trial " << trial;
    negative += std::signbit(expected) ? 1 : 0;
  }
  EXPECT_GT(negative, 0);  // both signs occurred
  EXPECT_LT(negative, 64);
}

// The biases' gradient sums (ReluMlpBackward's sum(0)) against ATen's sum(0), bit for bit:
// row counts on both sides of the cascade's blocks of 16 and 256, the column counts the loop
// takes (multiples of 32), values over 30 binades.
TEST(ColumnSums, GiveTheBitsOfSumOverRows) {
  const bool avx2 = at::show_config().find("CPU capability usage: AVX2") != std::string::npos;
  if (avx2) {
    EXPECT_TRUE(splinerl::nets::column_sum_loop_matches_aten());
  }
  if (!splinerl::nets::column_sum_loop_matches_aten()) GTEST_SKIP() << "the probe found another ATen kernel";
  torch::manual_seed(12);
  for (int64_t rows : {1, 2, 4, 5, 15, 16, 17, 32, 33, 48, 64, 100, 255, 256, 257, 513, 4097}) {
    for (int64_t cols : {32, 64, 128, 256}) {
      const Tensor t = torch::randn({rows, cols}) * torch::exp(torch::randn({rows, cols}) * 5);
      const Tensor aten = t.sum(0);
      std::vector<float> ours(static_cast<size_t>(cols));
      splinerl::nets::kernels::aten_column_sums(t.data_ptr<float>(), rows, cols, ours.data());
      ASSERT_EQ(std::memcmp(aten.data_ptr<float>(), ours.data(), sizeof(float) * cols), 0)
          << "rows " << rows << " cols " << cols;
    }
  }
}
