// Env steps per second of each MuJoCo task, beside the raw physics limit on the same model:
// mj_step x frame_skip replaying exactly the states the noiseless env visits (the same
// recorded random actions and reset states), so the two differ only by the wrapper's work
// (action checks and clipping, warning checks, derived quantities, reward, observation,
// resets). A third line per task adds the paper's state noise (Table 3).
//
//   bench_mujoco --benchmark_filter=Hopper
// Issue 5's target: env >= 90% of raw without noise, and noise costs < 10% more.
// The Bullet tasks (issue 17, same target): their env does mj_step1, Bullet's link damping
// and mj_step2 per substep, so a free-running raw replay would drift onto other states
// (other contacts, other solver work). Their raw line therefore starts every env step from
// the state the noiseless env had there (qpos, qvel, the solver's warm start; recorded),
// then runs mj_step x substeps: the same states, without the env's work and the damping.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdint>
#include <ctime>
#include <map>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "splinerl/envs/env.h"
#include "splinerl/envs/mujoco/mujoco_env.h"
#include "splinerl/envs/mujoco/noise.h"

namespace {

using splinerl::envs::Action;
using splinerl::envs::Env;
using splinerl::envs::make_env;
using splinerl::envs::mujoco::MujocoEnv;
using splinerl::envs::mujoco::NoisyEnv;

constexpr int kRecordedSteps = 4096;

// A fixed sequence of uniform random actions and, from a noiseless run with them, the
// state after every reset and where the episodes end.
struct Recording {
  std::vector<Action> actions;
  std::vector<bool> ends_episode;                  // step k ended its episode
  std::vector<std::vector<double>> start_qpos, start_qvel;  // per episode
  // Bullet tasks: the state before every step (qpos, qvel, qacc_warmstart).
  std::vector<std::vector<double>> step_qpos, step_qvel, step_warm;
};

bool is_bullet(const std::string& task) {
  return task.size() > 6 && task.compare(task.size() - 6, 6, "Bullet") == 0;
}

Recording record(const std::string& task) {
  Recording rec;
  auto env = make_env(task, {{"noise", 0.0}});
  MujocoEnv& sim = dynamic_cast<NoisyEnv&>(*env).inner();
  const auto space = env->action_space();
  std::mt19937_64 g(12345);
  auto start = [&] {
    env->reset();
    const mjModel* m = sim.model();
    rec.start_qpos.emplace_back(sim.data()->qpos, sim.data()->qpos + m->nq);
    rec.start_qvel.emplace_back(sim.data()->qvel, sim.data()->qvel + m->nv);
  };
  env->seed(1);
  start();
  for (int k = 0; k < kRecordedSteps; ++k) {
    Action a(space.n);
    for (int i = 0; i < space.n; ++i) {
      a[i] = space.low[i] + (space.high[i] - space.low[i]) * (static_cast<double>(g() >> 11) * 0x1.0p-53);
    }
    if (is_bullet(task)) {
      const mjModel* m = sim.model();
      const mjData* d = sim.data();
      rec.step_qpos.emplace_back(d->qpos, d->qpos + m->nq);
      rec.step_qvel.emplace_back(d->qvel, d->qvel + m->nv);
      rec.step_warm.emplace_back(d->qacc_warmstart, d->qacc_warmstart + m->nv);
    }
    const bool done = env->step(a).done();
    rec.actions.push_back(a);
    rec.ends_episode.push_back(done);
    if (done) start();
  }
  return rec;
}

const Recording& recording(const std::string& task) {
  static std::map<std::string, Recording> cache;
  auto it = cache.find(task);
  if (it == cache.end()) it = cache.emplace(task, record(task)).first;
  return it->second;
}

// Raw physics: mj_step x frame_skip over the recorded episodes.
void BM_Raw(benchmark::State& state, std::string task) {
  const Recording& rec = recording(task);
  auto env = make_env(task, {{"noise", 0.0}});
  MujocoEnv& sim = dynamic_cast<NoisyEnv&>(*env).inner();
  const mjModel* m = sim.model();
  mjData* d = mj_makeData(m);
  const int fs = sim.frame_skip();
  size_t k = 0, episode = 0;
  auto restart = [&] {
    mj_resetData(m, d);
    std::copy(rec.start_qpos[episode].begin(), rec.start_qpos[episode].end(), d->qpos);
    std::copy(rec.start_qvel[episode].begin(), rec.start_qvel[episode].end(), d->qvel);
    mj_forward(m, d);
  };
  restart();
  const bool replay_states = !rec.step_qpos.empty();
  for (auto _ : state) {
    const Action& a = rec.actions[k];
    if (replay_states) {
      std::copy(rec.step_qpos[k].begin(), rec.step_qpos[k].end(), d->qpos);
      std::copy(rec.step_qvel[k].begin(), rec.step_qvel[k].end(), d->qvel);
      std::copy(rec.step_warm[k].begin(), rec.step_warm[k].end(), d->qacc_warmstart);
    }
    for (int i = 0; i < m->nu; ++i) d->ctrl[i] = a[i];
    for (int f = 0; f < fs; ++f) mj_step(m, d);
    benchmark::DoNotOptimize(d->qpos[0]);
    if (rec.ends_episode[k]) {
      ++episode;
      restart();
    }
    if (++k == rec.actions.size()) {
      k = 0;
      episode = 0;
      restart();
    }
  }
  mj_deleteData(d);
  state.SetItemsProcessed(state.iterations());
  state.counters["env_steps_per_s"] = benchmark::Counter(static_cast<double>(state.iterations()),
                                                         benchmark::Counter::kIsRate);
}

// The env through the registry (a NoisyEnv), with the given noise sigma (< 0: the task's
// paper default).
void BM_Env(benchmark::State& state, std::string task, double noise) {
  const Recording& rec = recording(task);
  std::unique_ptr<Env> env =
      noise < 0 ? make_env(task) : make_env(task, {{"noise", noise}});
  size_t k = 0;
  env->seed(1);
  env->reset();
  for (auto _ : state) {
    const auto r = env->step(rec.actions[k]);
    benchmark::DoNotOptimize(r.reward);
    // Noiseless, the episodes end exactly where the recording's do.
    if (r.done()) env->reset();
    if (++k == rec.actions.size()) {
      k = 0;
      env->seed(1);
      env->reset();
    }
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["env_steps_per_s"] = benchmark::Counter(static_cast<double>(state.iterations()),
                                                         benchmark::Counter::kIsRate);
}

// CPU time of this thread, in seconds (excludes time the thread is not running).
double thread_seconds() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

// Bullet tasks: the env and the raw replay of the same recorded states in alternating
// chunks of 64 steps, each timed on this thread's CPU clock, so that both see the same
// machine (the project machine is shared; separate runs drift by +-20 %). The raw replay
// also resets where the env's episodes end (mj_resetData, the recorded start state,
// mj_forward), as BM_Raw does. Counters: both rates and env_over_raw.
void BM_Pair(benchmark::State& state, std::string task) {
  constexpr size_t kChunk = 64;
  const Recording& rec = recording(task);
  auto env = make_env(task, {{"noise", 0.0}});
  MujocoEnv& sim = dynamic_cast<NoisyEnv&>(*env).inner();
  const mjModel* m = sim.model();
  mjData* d = mj_makeData(m);
  const int fs = sim.frame_skip();
  env->seed(1);
  env->reset();
  std::vector<size_t> episode_after(rec.actions.size(), 0);  // episode started after step j
  for (size_t j = 0, e = 0; j < rec.actions.size(); ++j) {
    if (rec.ends_episode[j]) ++e;
    episode_after[j] = e;
  }
  size_t k = 0;
  double env_time = 0.0, raw_time = 0.0;
  size_t steps = 0;
  for (auto _ : state) {
    const size_t begin = k;
    double t0 = thread_seconds();
    for (size_t i = 0; i < kChunk; ++i) {
      const auto r = env->step(rec.actions[begin + i]);
      benchmark::DoNotOptimize(r.reward);
      if (r.done()) env->reset();
    }
    double t1 = thread_seconds();
    for (size_t i = 0; i < kChunk; ++i) {
      const size_t j = begin + i;
      std::copy(rec.step_qpos[j].begin(), rec.step_qpos[j].end(), d->qpos);
      std::copy(rec.step_qvel[j].begin(), rec.step_qvel[j].end(), d->qvel);
      std::copy(rec.step_warm[j].begin(), rec.step_warm[j].end(), d->qacc_warmstart);
      for (int a = 0; a < m->nu; ++a) d->ctrl[a] = rec.actions[j][a];
      for (int f = 0; f < fs; ++f) mj_step(m, d);
      benchmark::DoNotOptimize(d->qpos[0]);
      if (rec.ends_episode[j]) {
        const size_t e = episode_after[j];
        mj_resetData(m, d);
        std::copy(rec.start_qpos[e].begin(), rec.start_qpos[e].end(), d->qpos);
        std::copy(rec.start_qvel[e].begin(), rec.start_qvel[e].end(), d->qvel);
        mj_forward(m, d);
      }
    }
    double t2 = thread_seconds();
    env_time += t1 - t0;
    raw_time += t2 - t1;
    steps += kChunk;
    k += kChunk;
    if (k + kChunk > rec.actions.size()) {
      k = 0;
      env->seed(1);
      env->reset();
    }
  }
  mj_deleteData(d);
  state.counters["env_steps_per_s"] = static_cast<double>(steps) / env_time;
  state.counters["raw_steps_per_s"] = static_cast<double>(steps) / raw_time;
  state.counters["env_over_raw"] = raw_time / env_time;
}

}  // namespace

int main(int argc, char** argv) {
  const std::vector<std::string> tasks = {
      "InvertedPendulum", "InvertedDoublePendulum", "InvertedPendulumSwingup", "Reacher", "Walker2D",
      "HalfCheetah", "Ant", "Hopper", "Humanoid",
      "InvertedPendulumBullet", "InvertedDoublePendulumBullet", "InvertedPendulumSwingupBullet",
      "ReacherBullet", "Walker2DBullet", "HalfCheetahBullet", "AntBullet", "HopperBullet", "HumanoidBullet"};
  for (const auto& t : tasks) {
    benchmark::RegisterBenchmark(("Raw/" + t).c_str(), BM_Raw, t)->MinTime(1.0);
    benchmark::RegisterBenchmark(("Env/" + t + "/noise0").c_str(), BM_Env, t, 0.0)->MinTime(1.0);
    benchmark::RegisterBenchmark(("Env/" + t + "/paper_noise").c_str(), BM_Env, t, -1.0)->MinTime(1.0);
    if (is_bullet(t)) benchmark::RegisterBenchmark(("Pair/" + t).c_str(), BM_Pair, t)->MinTime(2.0);
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
