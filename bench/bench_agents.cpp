// DDPG and SAC update cost per critic head at the HalfCheetahBullet sizes (26-number
// observation, 6-number action), each with its own preset's networks (configs/ddpg/*.toml:
// [400, 300], batch 64; configs/sac/*.toml: [256, 256], batch 64), one thread. Each update
// samples its batch from a replay buffer of 10,000 random transitions, as in training.
//
//   update/<agent>/<head>   one agent.update(): batch sampling, critic(s), actor, targets
//   gemm/<agent>/<head>     the floor: the matrix products that update runs (recorded, with
//                           their shapes and operand layouts, from one update), alone, on
//                           preallocated operands (at::mm_out / at::addmm_out)
//
// Run: ./build/bench/bench_agents [--benchmark_filter=...] [--one-row: the spline one row at a time]
// Profile one update's operators (self time per operator, from ATen's RecordFunction
// callbacks; the shares, not the absolute times, are what to read, since the callbacks
// themselves cost time):
//   ./build/bench/bench_agents --profile ddpg/spl [--updates 2000]   [--by-caller]
//     (cartpole/<preset>: a DQN preset; --by-caller keys each operator by its outermost caller)
// docs/benchmarks.md ("DDPG and SAC updates against PyTorch-Python") has the figures;
// bench/python/bench_update.py is the same update in PyTorch-Python.
#include <ATen/record_function.h>
#include <benchmark/benchmark.h>
#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <map>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "one_row_flag.h"
#include "splinerl/agents/agent.h"
#include "splinerl/common/runtime.h"
#include "splinerl/config/config.h"
#include "splinerl/nets/actor.h"

namespace {

constexpr int64_t kObs = 26, kAct = 6;  // HalfCheetahBullet
constexpr int kFill = 10000;

std::unique_ptr<splinerl::agents::Agent> make_filled_agent(const std::string& agent, const std::string& head) {
  const std::string path = std::string(SPLINERL_SOURCE_DIR) + "/configs/" + agent + "/" + head + ".toml";
  // The replay buffer holds what is filled (the preset's 1,000,000 would only cost memory).
  auto cfg = splinerl::config::load_config(path, {"agent.replay_capacity=" + std::to_string(kFill)});
  // "cartpole/<preset>": the DQN presets at bench_dqn's sizes (4 observations, 2 actions),
  // for --profile; otherwise the continuous sizes above.
  const bool discrete = agent == "cartpole";
  const int64_t obs_dim = discrete ? 4 : kObs;
  splinerl::envs::ActionSpace space;
  if (discrete) {
    space.kind = splinerl::envs::ActionSpace::Kind::Discrete;
    space.n = 2;
  } else {
    space.kind = splinerl::envs::ActionSpace::Kind::Box;
    space.n = kAct;
    space.low.assign(kAct, -1.0);
    space.high.assign(kAct, 1.0);
  }
  auto a = splinerl::agents::make_agent(cfg, obs_dim, space);
  std::mt19937_64 rng(1);
  std::normal_distribution<double> n(0.0, 1.0);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<double> s(obs_dim), s2(obs_dim), act(discrete ? 1 : kAct);
  for (int i = 0; i < kFill; ++i) {
    for (auto& x : s) x = n(rng);
    for (auto& x : s2) x = n(rng);
    if (discrete) {
      act[0] = i % 2;
    } else {
      for (auto& x : act) x = u(rng);
    }
    a->observe(s, act, n(rng), s2, i % 200 == 199);
  }
  return a;
}

// ---------------------------------------------------------------------------------------
// Operator recording (RecordFunction callbacks)
// ---------------------------------------------------------------------------------------

struct Gemm {
  bool addmm;                      // addmm(bias, a, b) or mm(a, b)
  int64_t m, k, n;                 // a [m, k], b [k, n]
  bool a_t, b_t;                   // operand stored transposed (a column-major view)
  int64_t bias_rows;               // addmm's bias: [n] broadcast (1) or [m, n] (m)
};

struct OpTime {
  int64_t calls = 0;
  double self_us = 0.0;
};

struct Frame {
  std::string name;
  std::chrono::steady_clock::time_point start;
  double child_us = 0.0;
};

struct Recorder {
  bool record_gemms = false, time_ops = false;
  bool by_caller = false;  // --by-caller: each operator keyed by the outermost one it runs in
  std::vector<Gemm> gemms;
  std::map<std::string, OpTime> ops;
  std::vector<Frame> stack;
};
Recorder* g_rec = nullptr;

bool transposed(const at::Tensor& t) { return t.dim() == 2 && t.stride(0) == 1 && t.size(1) > 1; }

std::unique_ptr<at::ObserverContext> on_start(const at::RecordFunction& fn) {
  if (!g_rec) return nullptr;
  const char* name = fn.name();
  if (g_rec->record_gemms) {
    const bool mm = std::strcmp(name, "aten::mm") == 0, addmm = std::strcmp(name, "aten::addmm") == 0;
    if (mm || addmm) {
      auto in = fn.inputs();
      const size_t a_at = addmm ? 1 : 0;
      if (in.size() > a_at + 1 && in[a_at].isTensor() && in[a_at + 1].isTensor()) {
        const at::Tensor& a = in[a_at].toTensor();
        const at::Tensor& b = in[a_at + 1].toTensor();
        Gemm g{addmm, a.size(0), a.size(1), b.size(1), transposed(a), transposed(b), 1};
        if (addmm && in[0].isTensor() && in[0].toTensor().dim() == 2) g.bias_rows = in[0].toTensor().size(0);
        g_rec->gemms.push_back(g);
      }
    }
  }
  if (g_rec->time_ops) {
    std::string key = name;
    if (g_rec->by_caller && !g_rec->stack.empty()) key = g_rec->stack.front().name + " > " + key;
    g_rec->stack.push_back({std::move(key), std::chrono::steady_clock::now(), 0.0});
  }
  return nullptr;
}

void on_end(const at::RecordFunction&, at::ObserverContext*) {
  if (!g_rec || !g_rec->time_ops || g_rec->stack.empty()) return;
  Frame f = std::move(g_rec->stack.back());
  g_rec->stack.pop_back();
  const double total = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - f.start).count();
  OpTime& t = g_rec->ops[f.name];
  ++t.calls;
  t.self_us += total - f.child_us;
  if (!g_rec->stack.empty()) g_rec->stack.back().child_us += total;
}

// Runs `fn` with the callbacks on (one thread: the autograd engine runs CPU backward work
// on the calling thread, so the stack is well nested).
template <typename F>
void recording(Recorder& rec, F fn) {
  g_rec = &rec;
  auto handle = at::addGlobalCallback(at::RecordFunctionCallback(on_start, on_end).needsInputs(rec.record_gemms));
  fn();
  at::removeCallback(handle);
  g_rec = nullptr;
}

std::vector<Gemm> gemms_of_one_update(splinerl::agents::Agent& agent) {
  Recorder rec;
  rec.record_gemms = true;
  recording(rec, [&] { agent.update(); });
  return rec.gemms;
}

// ---------------------------------------------------------------------------------------
// Benchmarks
// ---------------------------------------------------------------------------------------

void BM_Update(benchmark::State& state, std::string agent, std::string head) {
  torch::set_num_threads(1);
  auto a = make_filled_agent(agent, head);
  for (int i = 0; i < 50; ++i) a->update();
  for (auto _ : state) a->update();
  state.SetItemsProcessed(state.iterations());
}

// SAC's policy sample alone at the same sizes (26 -> [256, 256] -> 6, batch 64): without a
// graph (the critics' target), and with the backward of a loss on both outputs (the actor's
// update, whose critic part is not here).
void BM_ActorSample(benchmark::State& state, bool grad) {
  torch::set_num_threads(1);
  torch::manual_seed(0);
  splinerl::nets::GaussianActor actor(26, 6, std::vector<int64_t>{256, 256});
  const torch::Tensor obs = torch::randn({64, 26});
  for (auto _ : state) {
    if (grad) {
      for (auto& p : actor->parameters()) p.mutable_grad().reset();
      const auto s = actor->sample(obs);
      (s.log_prob.mean() + s.action.sum()).backward();
    } else {
      torch::NoGradGuard ng;
      benchmark::DoNotOptimize(actor->sample(obs).log_prob.data_ptr());
    }
  }
}

void BM_GemmFloor(benchmark::State& state, std::string agent, std::string head) {
  torch::set_num_threads(1);
  auto a = make_filled_agent(agent, head);
  for (int i = 0; i < 5; ++i) a->update();
  const std::vector<Gemm> gemms = gemms_of_one_update(*a);
  struct Operands {
    at::Tensor bias, a, b, out;
    bool addmm;
  };
  std::vector<Operands> ops;
  double flops = 0.0;
  for (const Gemm& g : gemms) {
    Operands o;
    o.addmm = g.addmm;
    o.a = g.a_t ? torch::randn({g.k, g.m}).t() : torch::randn({g.m, g.k});
    o.b = g.b_t ? torch::randn({g.n, g.k}).t() : torch::randn({g.k, g.n});
    o.out = torch::empty({g.m, g.n});
    if (g.addmm) o.bias = g.bias_rows == 1 ? torch::randn({g.n}) : torch::randn({g.m, g.n});
    flops += 2.0 * static_cast<double>(g.m * g.k * g.n);
    ops.push_back(std::move(o));
  }
  for (auto _ : state) {
    for (auto& o : ops) {
      if (o.addmm) {
        at::addmm_out(o.out, o.bias, o.a, o.b);
      } else {
        at::mm_out(o.out, o.a, o.b);
      }
    }
    benchmark::ClobberMemory();
  }
  state.counters["gemms"] = static_cast<double>(gemms.size());
  state.counters["MFLOP"] = flops / 1e6;
}

// --profile AGENT/HEAD: self time per operator over `updates` updates.
int profile(const std::string& which, int updates, bool by_caller) {
  torch::set_num_threads(1);
  const auto slash = which.find('/');
  if (slash == std::string::npos) {
    std::fprintf(stderr, "bench_agents: --profile needs AGENT/HEAD (e.g. ddpg/spl), got '%s'\n", which.c_str());
    return 2;
  }
  auto a = make_filled_agent(which.substr(0, slash), which.substr(slash + 1));
  for (int i = 0; i < 50; ++i) a->update();
  // Plain timing first (no callbacks), then the operators.
  auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < updates; ++i) a->update();
  const double plain_us =
      std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count() / updates;
  Recorder rec;
  rec.time_ops = true;
  rec.by_caller = by_caller;
  t0 = std::chrono::steady_clock::now();
  recording(rec, [&] {
    for (int i = 0; i < updates; ++i) a->update();
  });
  const double traced_us =
      std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count() / updates;
  std::vector<std::pair<std::string, OpTime>> rows(rec.ops.begin(), rec.ops.end());
  std::sort(rows.begin(), rows.end(), [](const auto& x, const auto& y) { return x.second.self_us > y.second.self_us; });
  double in_ops = 0.0;
  for (const auto& r : rows) in_ops += r.second.self_us;
  std::printf("%s: %.1f us/update without callbacks, %.1f with; %.1f us/update inside operators, %.1f outside\n",
              which.c_str(), plain_us, traced_us, in_ops / updates, traced_us - in_ops / updates);
  std::printf("%-40s %10s %12s %7s\n", "operator (self time)", "calls/upd", "us/update", "share");
  for (const auto& r : rows) {
    const double us = r.second.self_us / updates;
    if (us < 0.05 * traced_us / 100.0) continue;
    std::printf("%-40s %10.1f %12.2f %6.1f%%\n", r.first.c_str(), static_cast<double>(r.second.calls) / updates, us,
                100.0 * us / traced_us);
  }
  std::printf("%-40s %10s %12.2f %6.1f%%\n", "(outside any operator)", "", traced_us - in_ops / updates,
              100.0 * (traced_us - in_ops / updates) / traced_us);
  return 0;
}

const std::vector<std::pair<std::string, std::vector<std::string>>> kCombos = {
    {"ddpg", {"expected", "qr", "iqn", "fqf", "ncqr", "mm", "ndqfn", "spl"}},
    {"sac", {"expected", "qr", "iqn", "fqf", "ncqr", "mm", "ndqfn", "spl"}},
    // The DQN presets at bench_dqn's sizes, for their floors (docs/benchmarks.md, "Floors").
    {"cartpole", {"dqn", "qr", "iqn", "fqf", "ncqr", "mm", "ndqfn", "spl"}},
};

}  // namespace

int main(int argc, char** argv) {
  splinerl::configure_allocator();
  benchmark::AddCustomContext("malloc", splinerl::malloc_in_use());  // cmake/Tcmalloc.cmake
  take_one_row_flag(argc, argv);
  std::string which;
  int updates = 2000;
  bool by_caller = false;
  std::vector<char*> rest;
  for (int i = 0; i < argc; ++i) {
    if (std::strcmp(argv[i], "--profile") == 0 && i + 1 < argc) {
      which = argv[++i];
    } else if (std::strcmp(argv[i], "--by-caller") == 0) {
      by_caller = true;
    } else if (std::strcmp(argv[i], "--updates") == 0 && i + 1 < argc) {
      updates = std::max(1, std::atoi(argv[++i]));
    } else {
      rest.push_back(argv[i]);
    }
  }
  if (!which.empty()) return profile(which, updates, by_caller);
  for (const auto& [agent, heads] : kCombos) {
    for (const auto& head : heads) {
      benchmark::RegisterBenchmark(("update/" + agent + "/" + head).c_str(), BM_Update, agent, head)
          ->Unit(benchmark::kMicrosecond);
      benchmark::RegisterBenchmark(("gemm/" + agent + "/" + head).c_str(), BM_GemmFloor, agent, head)
          ->Unit(benchmark::kMicrosecond);
    }
  }
  benchmark::RegisterBenchmark("actor_sample/sac/no_grad", BM_ActorSample, false)->Unit(benchmark::kMicrosecond);
  benchmark::RegisterBenchmark("actor_sample/sac/backward", BM_ActorSample, true)->Unit(benchmark::kMicrosecond);
  int n = static_cast<int>(rest.size());
  benchmark::Initialize(&n, rest.data());
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
