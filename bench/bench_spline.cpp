// Forward + backward of the spline quantile function against a QR head (issue 2).
//
// Batch 64 states x 2 actions, 128 features, one thread, like an SPL-DQN update:
//   SplHead:       Linear(128 -> 2 (3K+1)) -> view [64, 2, 3K+1] -> spline_quantiles_packed
//                  at the fixed tau_hat_i = (i + 0.5) / N, quantiles only (no mean, slopes
//                  or knots: what SplHead's Train pass asks for) -> sum -> backward.
//   SplHeadMean:   the same with the exact mean (SplineQuery::mean), loss adds it.
//   SplHeadSlices: the six-tensor spline_quantiles on five narrow/select views of the same
//                  linear output, default outputs (slopes and knots too): the call the head
//                  made before the packed entry point.
//   QrHead:        Linear(128 -> 2 N) -> sum -> backward (the QR-DQN head).
//   SplineOnly:    spline_quantiles_packed on a leaf [64, 2, 3K+1] (no linear layer).
//   SplineOnly6:   the six-tensor spline_quantiles on five leaves, default outputs.
//   SplTarget / QrTarget: a target-network pass under NoGradGuard: the linear layer, the
//                  quantiles and the mean (the exact integral for SPL, the average for QR).
//   SplineInUpdate/train|target/N: the two spline calls of one CartPole SPL update (batch
//                  32 x 2 actions = 64 rows, K = 8) on leaves, no linear layer: the Train
//                  pass (quantiles with the saved partials, then backward) and the target
//                  pass (quantiles and the exact mean, no gradient). N = 1 against N = 8
//                  splits a row's cost (its knots, and the mean's integral) from a query's.
// --one-row runs the forward kernel one row at a time instead of in groups of four.
// Each training iteration drops the gradients (zero_grad with set_to_none), as a training
// step does. Results and the SPL/QR ratios: docs/benchmarks.md ("Spline vs QR head").
#include <benchmark/benchmark.h>

#include <vector>

#include "one_row_flag.h"
#include "splinerl/common/runtime.h"
#include "splinerl/distributions/spline.h"

namespace {

namespace dist = splinerl::distributions;

constexpr int64_t kBatch = 64, kActions = 2, kFeatures = 128;

torch::Tensor features() {
  torch::manual_seed(0);
  return torch::randn({kBatch, kFeatures});
}

torch::Tensor tau_hat(int64_t N) {
  return (torch::arange(N, torch::kFloat32) + 0.5) / static_cast<double>(N);
}

void drop_grads(torch::nn::Module& m) {
  for (auto& p : m.parameters()) p.mutable_grad().reset();
}

dist::SplineQuery head_query(bool with_mean) {
  dist::SplineQuery q;
  q.mean = with_mean;
  q.slopes = false;
  q.knots = false;
  return q;
}

// One SPL head update: spline parameters from the features, quantiles (and the mean).
void run_spl_head(benchmark::State& state, bool with_mean) {
  const int64_t K = state.range(0), N = state.range(1);
  const torch::Tensor x = features(), tau = tau_hat(N);
  torch::nn::Linear linear(kFeatures, kActions * (3 * K + 1));
  const dist::SplineQuery query = head_query(with_mean);
  for (auto _ : state) {
    drop_grads(*linear);
    const torch::Tensor out = linear(x).view({kBatch, kActions, 3 * K + 1});
    const dist::SplineQuantiles q = dist::spline_quantiles_packed(out, tau, {}, query);
    torch::Tensor loss = q.quantiles.sum();
    if (with_mean) loss = loss + q.mean.sum();
    loss.backward();
    benchmark::DoNotOptimize(linear->weight.grad().data_ptr());
  }
}

void BM_SplHead(benchmark::State& state) { run_spl_head(state, false); }
void BM_SplHeadMean(benchmark::State& state) { run_spl_head(state, true); }

// The former call: five strided views into the six-tensor entry point, every output.
void BM_SplHeadSlices(benchmark::State& state) {
  const int64_t K = state.range(0), N = state.range(1);
  const torch::Tensor x = features(), tau = tau_hat(N);
  torch::nn::Linear linear(kFeatures, kActions * (3 * K + 1));
  dist::SplineQuery query;
  query.mean = false;
  for (auto _ : state) {
    drop_grads(*linear);
    const torch::Tensor out = linear(x).view({kBatch, kActions, 3 * K + 1});
    const dist::SplineQuantiles q = dist::spline_quantiles(
        out.narrow(-1, 0, K), out.narrow(-1, K, K), out.narrow(-1, 2 * K, K - 1),
        out.select(-1, 3 * K - 1), out.select(-1, 3 * K), tau, {}, query);
    q.quantiles.sum().backward();
    benchmark::DoNotOptimize(linear->weight.grad().data_ptr());
  }
}

// One QR head update: N quantiles per action straight from a linear layer.
void BM_QrHead(benchmark::State& state) {
  const int64_t N = state.range(1);
  const torch::Tensor x = features();
  torch::nn::Linear linear(kFeatures, kActions * N);
  for (auto _ : state) {
    drop_grads(*linear);
    const torch::Tensor q = linear(x).view({kBatch, kActions, N});
    q.sum().backward();
    benchmark::DoNotOptimize(linear->weight.grad().data_ptr());
  }
}

// The spline kernel alone, on one packed leaf.
void BM_SplineOnly(benchmark::State& state) {
  const int64_t K = state.range(0), N = state.range(1);
  torch::manual_seed(0);
  torch::Tensor leaf = torch::randn({kBatch, kActions, 3 * K + 1}).requires_grad_(true);
  const torch::Tensor tau = tau_hat(N);
  const dist::SplineQuery query = head_query(false);
  for (auto _ : state) {
    leaf.mutable_grad().reset();
    const dist::SplineQuantiles q = dist::spline_quantiles_packed(leaf, tau, {}, query);
    q.quantiles.sum().backward();
    benchmark::DoNotOptimize(leaf.grad().data_ptr());
  }
}

// The six-tensor entry point on five leaves, every output but the mean.
void BM_SplineOnly6(benchmark::State& state) {
  const int64_t K = state.range(0), N = state.range(1);
  torch::manual_seed(0);
  std::vector<torch::Tensor> leaves = {
      torch::randn({kBatch, kActions, K}), torch::randn({kBatch, kActions, K}),
      torch::randn({kBatch, kActions, K - 1}), torch::randn({kBatch, kActions}),
      torch::randn({kBatch, kActions})};
  for (auto& t : leaves) t.requires_grad_(true);
  const torch::Tensor tau = tau_hat(N);
  dist::SplineQuery query;
  query.mean = false;
  for (auto _ : state) {
    for (auto& t : leaves) t.mutable_grad().reset();
    const dist::SplineQuantiles q = dist::spline_quantiles(leaves[0], leaves[1], leaves[2],
                                                           leaves[3], leaves[4], tau, {}, query);
    q.quantiles.sum().backward();
    benchmark::DoNotOptimize(leaves[0].grad().data_ptr());
  }
}

// A target-network pass: no gradient, the quantiles and the mean.
void BM_SplTarget(benchmark::State& state) {
  const int64_t K = state.range(0), N = state.range(1);
  const torch::Tensor x = features(), tau = tau_hat(N);
  torch::nn::Linear linear(kFeatures, kActions * (3 * K + 1));
  const dist::SplineQuery query = head_query(true);
  torch::NoGradGuard no_grad;
  for (auto _ : state) {
    const torch::Tensor out = linear(x).view({kBatch, kActions, 3 * K + 1});
    const dist::SplineQuantiles q = dist::spline_quantiles_packed(out, tau, {}, query);
    benchmark::DoNotOptimize(q.mean.data_ptr());
  }
}

void BM_QrTarget(benchmark::State& state) {
  const int64_t N = state.range(1);
  const torch::Tensor x = features();
  torch::nn::Linear linear(kFeatures, kActions * N);
  torch::NoGradGuard no_grad;
  for (auto _ : state) {
    const torch::Tensor q = linear(x).view({kBatch, kActions, N});
    const torch::Tensor mean = q.mean(-1);
    benchmark::DoNotOptimize(mean.data_ptr());
  }
}

void BM_SplineInUpdate(benchmark::State& state, bool train) {
  constexpr int64_t kRows = 32, K = 8;
  const int64_t N = state.range(0);
  torch::manual_seed(0);
  torch::Tensor leaf = torch::randn({kRows, kActions, 3 * K + 1}).requires_grad_(train);
  const torch::Tensor tau = tau_hat(N);
  const dist::SplineQuery query = head_query(!train);
  for (auto _ : state) {
    if (train) {
      leaf.mutable_grad().reset();
      const dist::SplineQuantiles q = dist::spline_quantiles_packed(leaf, tau, {}, query);
      q.quantiles.sum().backward();
      benchmark::DoNotOptimize(leaf.grad().data_ptr());
    } else {
      torch::NoGradGuard no_grad;
      const dist::SplineQuantiles q = dist::spline_quantiles_packed(leaf, tau, {}, query);
      benchmark::DoNotOptimize(q.mean.data_ptr());
    }
  }
}

// (K, N): K in {8, 32}, N in {8, 24, 32}. The QR head ignores K; it is listed with the same
// pairs so that every SPL row has its QR row beside it.
void args(benchmark::internal::Benchmark* b) {
  for (int64_t K : {8, 32}) {
    for (int64_t N : {8, 24, 32}) b->Args({K, N});
  }
  b->ArgNames({"K", "N"})->Unit(benchmark::kMicrosecond);
}

BENCHMARK(BM_QrHead)->Apply(args);
BENCHMARK(BM_SplHead)->Apply(args);
BENCHMARK(BM_SplHeadMean)->Apply(args);
BENCHMARK(BM_SplHeadSlices)->Apply(args);
BENCHMARK(BM_SplineOnly)->Apply(args);
BENCHMARK(BM_SplineOnly6)->Apply(args);
BENCHMARK(BM_QrTarget)->Apply(args);
BENCHMARK(BM_SplTarget)->Apply(args);
BENCHMARK_CAPTURE(BM_SplineInUpdate, train, true)->Arg(1)->Arg(8)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_SplineInUpdate, target, false)->Arg(1)->Arg(8)->Unit(benchmark::kMicrosecond);

}  // namespace

int main(int argc, char** argv) {
  splinerl::configure_allocator();
  benchmark::AddCustomContext("malloc", splinerl::malloc_in_use());  // cmake/Tcmalloc.cmake
  torch::set_num_threads(1);
  take_one_row_flag(argc, argv);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
