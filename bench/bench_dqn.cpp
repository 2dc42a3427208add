// DQN update cost for every CartPole preset's head (Table 2 network: [128, 128], batch 32,
// 2 actions), one thread. Run: ./build/bench/bench_dqn [--one-row: the spline one row at a time]
#include <benchmark/benchmark.h>
#include <torch/torch.h>

#include <random>

#include "one_row_flag.h"
#include "splinerl/agents/dqn.h"
#include "splinerl/common/runtime.h"
#include "splinerl/config/config.h"
#include "splinerl/losses/losses.h"
#include "splinerl/nets/mlp.h"
#include "splinerl/nets/optim.h"

namespace {

void BM_DqnUpdate(benchmark::State& state, std::string preset) {
  torch::set_num_threads(1);
  auto cfg = splinerl::config::load_config(std::string(SPLINERL_SOURCE_DIR) + "/configs/cartpole/" + preset + ".toml");
  splinerl::agents::DqnAgent agent(cfg.agent, cfg.head, 4, 2, 0);
  std::mt19937_64 rng(1);
  std::normal_distribution<double> n(0.0, 0.1);
  for (int i = 0; i < 4096; ++i) {
    std::vector<double> s = {n(rng), n(rng), n(rng), n(rng)}, s2 = {n(rng), n(rng), n(rng), n(rng)};
    agent.observe(s, i % 2, 1.0, s2, i % 50 == 0);
  }
  for (int i = 0; i < 20; ++i) agent.update();
  for (auto _ : state) agent.update();
  state.SetItemsProcessed(state.iterations());
}

// One update of each of S agents of a preset (seeds 0..S-1) as one population update
// (DqnAgent::update_population, issue 19); items are member updates, so items/s against
// update/<preset>'s is what batching S seeds buys.
void BM_PopulationUpdate(benchmark::State& state, std::string preset) {
  torch::set_num_threads(1);
  auto cfg = splinerl::config::load_config(std::string(SPLINERL_SOURCE_DIR) + "/configs/cartpole/" + preset + ".toml");
  const int64_t S = state.range(0);
  std::vector<std::unique_ptr<splinerl::agents::DqnAgent>> agents;
  std::vector<splinerl::agents::DqnAgent*> members;
  for (int64_t k = 0; k < S; ++k) {
    agents.push_back(std::make_unique<splinerl::agents::DqnAgent>(cfg.agent, cfg.head, 4, 2, k));
    members.push_back(agents.back().get());
    std::mt19937_64 rng(1 + k);
    std::normal_distribution<double> n(0.0, 0.1);
    for (int i = 0; i < 4096; ++i) {
      std::vector<double> s = {n(rng), n(rng), n(rng), n(rng)}, s2 = {n(rng), n(rng), n(rng), n(rng)};
      agents.back()->observe(s, i % 2, 1.0, s2, i % 50 == 0);
    }
  }
  for (int i = 0; i < 20; ++i) splinerl::agents::DqnAgent::update_population(members);
  for (auto _ : state) splinerl::agents::DqnAgent::update_population(members);
  state.SetItemsProcessed(state.iterations() * S);
}

void BM_Act(benchmark::State& state, std::string preset) {
  torch::set_num_threads(1);
  auto cfg = splinerl::config::load_config(std::string(SPLINERL_SOURCE_DIR) + "/configs/cartpole/" + preset + ".toml");
  splinerl::agents::DqnAgent agent(cfg.agent, cfg.head, 4, 2, 0);
  std::vector<double> s = {0.01, 0.02, 0.03, 0.04};
  for (auto _ : state) benchmark::DoNotOptimize(agent.greedy(s));
}

// What logging the gradient norm adds to an update when nothing clips it (every CartPole
// preset): nets::grad_norm over the gradients of a [128, 128] extractor and a QR head's
// output layer (N = 8, 2 actions), the parameters the update/qr row trains.
void BM_GradNorm(benchmark::State& state) {
  torch::set_num_threads(1);
  torch::manual_seed(0);
  splinerl::nets::Mlp mlp(4, std::vector<int64_t>{128, 128});
  torch::nn::Linear out(128, 16);
  torch::Tensor y = out->forward(mlp->forward(torch::randn({32, 4})));
  y.pow(2).mean().backward();
  std::vector<torch::Tensor> params = mlp->parameters();
  for (const auto& p : out->parameters()) params.push_back(p);
  for (auto _ : state) benchmark::DoNotOptimize(splinerl::nets::grad_norm(params));
}

// The quantile Huber loss (Eq. 6-7), forward and backward, at the shapes of the CartPole
// presets' updates: batch 32, N predictions against M = N targets (qr, iqn: 8; ndqfn1: 24).
void BM_QuantileHuber(benchmark::State& state) {
  torch::set_num_threads(1);
  torch::manual_seed(0);
  const int64_t B = 32, N = state.range(0);
  torch::Tensor pred = torch::randn({B, N}).requires_grad_(true);
  const torch::Tensor taus = torch::rand({B, N}), target = torch::randn({B, N});
  for (auto _ : state) {
    torch::Tensor loss = splinerl::losses::quantile_huber(pred, taus, target).mean();
    loss.backward();
    benchmark::DoNotOptimize(pred.grad().data_ptr());
  }
}

// One optimizer step (zero_grad + step; the gradients are fixed) over the parameters the
// update/qr row trains, with LibTorch's Adam and with the flat-buffer FusedAdam that the
// agents use (issue 19). The two give the same bits (tests/core/test_optim.cpp).
template <bool kFused>
void BM_AdamStep(benchmark::State& state) {
  torch::set_num_threads(1);
  torch::manual_seed(0);
  splinerl::nets::Mlp mlp(4, std::vector<int64_t>{128, 128});
  torch::nn::Linear out(128, 16);
  std::vector<torch::Tensor> params = mlp->parameters();
  for (const auto& p : out->parameters()) params.push_back(p);
  auto grads = [&] {
    torch::Tensor y = out->forward(mlp->forward(torch::randn({32, 4})));
    y.pow(2).mean().backward();
  };
  if constexpr (kFused) {
    splinerl::nets::FusedAdam adam(params, splinerl::nets::FusedAdamOptions{});
    grads();
    for (auto _ : state) adam.step();
  } else {
    torch::optim::Adam adam(params, torch::optim::AdamOptions(1e-3));
    grads();
    for (auto _ : state) adam.step();
  }
}

void BM_ZeroGrad(benchmark::State& state, bool fused) {
  torch::set_num_threads(1);
  splinerl::nets::Mlp mlp(4, std::vector<int64_t>{128, 128});
  torch::nn::Linear out(128, 16);
  std::vector<torch::Tensor> params = mlp->parameters();
  for (const auto& p : out->parameters()) params.push_back(p);
  out->forward(mlp->forward(torch::randn({32, 4}))).sum().backward();
  splinerl::nets::FusedAdam fa(params, splinerl::nets::FusedAdamOptions{});
  torch::optim::Adam ta(params, torch::optim::AdamOptions(1e-3));
  for (auto _ : state) {
    if (fused) {
      fa.zero_grad();
    } else {
      ta.zero_grad();
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  splinerl::configure_allocator();
  benchmark::AddCustomContext("malloc", splinerl::malloc_in_use());  // cmake/Tcmalloc.cmake
  take_one_row_flag(argc, argv);
  for (std::string p : {"dqn", "qr", "iqn", "fqf", "ncqr", "mm", "ndqfn", "spl", "spl1", "ndqfn1", "spl-rnd", "ndqfn-uni"}) {
    benchmark::RegisterBenchmark(("update/" + p).c_str(), BM_DqnUpdate, p)->Unit(benchmark::kMicrosecond);
    benchmark::RegisterBenchmark(("act/" + p).c_str(), BM_Act, p)->Unit(benchmark::kMicrosecond);
  }
  for (std::string p : {"dqn", "qr", "ncqr", "mm", "spl"}) {
    benchmark::RegisterBenchmark(("population_update/" + p).c_str(), BM_PopulationUpdate, p)
        ->Arg(1)->Arg(2)->Arg(4)->Arg(8)->Arg(16)->Unit(benchmark::kMicrosecond);
  }
  benchmark::RegisterBenchmark("quantile_huber", BM_QuantileHuber)->Arg(8)->Arg(24)->Unit(benchmark::kMicrosecond);
  benchmark::RegisterBenchmark("grad_norm/qr", BM_GradNorm)->Unit(benchmark::kMicrosecond);
  benchmark::RegisterBenchmark("adam_step/qr/torch", BM_AdamStep<false>)->Unit(benchmark::kMicrosecond);
  benchmark::RegisterBenchmark("adam_step/qr/fused", BM_AdamStep<true>)->Unit(benchmark::kMicrosecond);
  benchmark::RegisterBenchmark("zero_grad/qr/torch", BM_ZeroGrad, false)->Unit(benchmark::kMicrosecond);
  benchmark::RegisterBenchmark("zero_grad/qr/fused", BM_ZeroGrad, true)->Unit(benchmark::kMicrosecond);
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
}
