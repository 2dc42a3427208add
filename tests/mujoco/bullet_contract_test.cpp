// The env contract on every Bullet task, as tests/mujoco/env_contract_test.cpp checks it for
// the Gym tasks: registry entries (Table 3 noise, sizes, time limits), determinism per
// seed, checkpoints that continue bit for bit (the remembered foot contacts included), bad
// actions named, noise 0 being the noiseless task, and random- and zero-action returns in
// the ranges docs/envs.md records.
#include <gtest/gtest.h>

#include <cstring>
#include <limits>
#include <map>
#include <random>

#include "mujoco_test_util.h"
#include "splinerl/envs/mujoco/ant_bullet.h"
#include "splinerl/envs/mujoco/half_cheetah_bullet.h"
#include "splinerl/envs/mujoco/hopper_bullet.h"
#include "splinerl/envs/mujoco/humanoid_bullet.h"
#include "splinerl/envs/mujoco/inverted_double_pendulum_bullet.h"
#include "splinerl/envs/mujoco/inverted_pendulum_bullet.h"
#include "splinerl/envs/mujoco/noise.h"
#include "splinerl/envs/mujoco/reacher_bullet.h"
#include "splinerl/envs/mujoco/walker2d_bullet.h"

namespace splinerl::envs {
namespace {

using testing::random_rollout;
using testing::same;

struct Facts {
  std::string name;
  int obs, actions;
  double sigma;  // Table 3
  int time_limit;
};

const std::vector<Facts>& bullet_tasks() {
  static const std::vector<Facts> tasks = {
      {"InvertedPendulumBullet", 5, 1, 0.02, 1000},   {"InvertedDoublePendulumBullet", 9, 1, 0.01, 1000},
      {"InvertedPendulumSwingupBullet", 5, 1, 0.05, 1000}, {"ReacherBullet", 9, 2, 0.01, 150},
      {"Walker2DBullet", 22, 6, 0.005, 1000},         {"HalfCheetahBullet", 26, 6, 0.005, 1000},
      {"HalfCheetah1Bullet", 26, 6, 0.008, 1000},     {"HalfCheetah2Bullet", 26, 6, 0.01, 1000},
      {"AntBullet", 28, 8, 0.01, 1000},               {"HopperBullet", 15, 3, 0.003, 1000},
      {"HumanoidBullet", 44, 17, 0.003, 1000}};
  return tasks;
}

int steps_for(const std::string& name) { return name == "HumanoidBullet" ? 60 : 150; }

TEST(BulletContract, RegistryListsEveryTaskWithTable3NoiseSizesAndTimeLimit) {
  const auto all = list_envs();
  for (const auto& f : bullet_tasks()) {
    const EnvInfo* info = nullptr;
    for (const auto& i : all) {
      if (i.name == f.name) info = &i;
    }
    ASSERT_NE(info, nullptr) << f.name;
    EXPECT_EQ(info->default_options.at("noise"), f.sigma) << f.name;
    EXPECT_EQ(info->default_options.at("max_steps"), f.time_limit) << f.name;
    EXPECT_EQ(info->observation_size, f.obs) << f.name;
    EXPECT_EQ(info->action_space.n, f.actions) << f.name;
    EXPECT_NE(info->summary.find("PyBullet"), std::string::npos) << f.name << ": " << info->summary;
    auto env = make_env(f.name);
    EXPECT_EQ(env->name(), f.name);
    EXPECT_EQ(dynamic_cast<mujoco::NoisyEnv&>(*env).sigma(), f.sigma) << f.name;
    EXPECT_EQ(static_cast<int>(env->reset().size()), f.obs) << f.name;
    const auto space = env->action_space();
    EXPECT_EQ(space.n, f.actions);
    EXPECT_EQ(space.low, std::vector<double>(f.actions, -1.0)) << f.name;
    EXPECT_EQ(space.high, std::vector<double>(f.actions, 1.0)) << f.name;
  }
  // The Gym family says which reference it follows too.
  for (const auto& i : all) {
    if (i.name == "Hopper") {
      EXPECT_NE(i.summary.find("Gym Hopper-v4"), std::string::npos) << i.summary;
    }
  }
}

TEST(BulletContract, SameSeedSameRolloutDifferentSeedDifferent) {
  for (const auto& f : bullet_tasks()) {
    auto a = make_env(f.name), b = make_env(f.name), c = make_env(f.name);
    a->seed(7);
    b->seed(7);
    c->seed(8);
    const auto ra = random_rollout(*a, steps_for(f.name), 1);
    const auto rb = random_rollout(*b, steps_for(f.name), 1);
    const auto rc = random_rollout(*c, steps_for(f.name), 1);
    EXPECT_TRUE(same(ra, rb)) << f.name;
    EXPECT_FALSE(same(ra, rc)) << f.name;
    EXPECT_NE(ra.resets[0], rc.resets[0]) << f.name << ": the seed must change the initial state";
  }
}

TEST(BulletContract, CheckpointContinuesBitForBit) {
  for (const auto& f : bullet_tasks()) {
    auto env = make_env(f.name);
    env->seed(3);
    auto before = random_rollout(*env, 40, 11);
    if (before.steps.back().done()) env->reset();
    const std::string state = env->save_state();
    const auto expected = random_rollout(*env, steps_for(f.name), 12, false);
    auto fresh = make_env(f.name);
    fresh->seed(999);
    fresh->load_state(state);
    const auto got = random_rollout(*fresh, steps_for(f.name), 12, false);
    EXPECT_TRUE(same(expected, got)) << f.name;
    EXPECT_EQ(fresh->save_state(), env->save_state()) << f.name;
  }
}

TEST(BulletContract, CheckpointKeepsTheContactsTheNextObservationShows) {
  // HalfCheetahBullet remembers the last step's floor contacts: a state saved while a foot
  // touches must give the same next observation and alive bonus after loading.
  auto env = make_env("HalfCheetahBullet", {{"noise", 0.0}});
  env->seed(1);
  env->reset();
  testing::RandomPolicy p(5);
  for (int k = 0; k < 50; ++k) env->step(p(env->action_space()));
  const std::string state = env->save_state();
  EXPECT_NE(state.find("task_state 12"), std::string::npos);
  auto other = make_env("HalfCheetahBullet", {{"noise", 0.0}});
  other->load_state(state);
  const Action a = p(env->action_space());
  const auto r1 = env->step(a);
  const auto r2 = other->step(a);
  EXPECT_EQ(r1.observation, r2.observation);
  EXPECT_EQ(r1.reward, r2.reward);
  // A state without the contacts is refused.
  const auto cut = state.find("task_state");
  const std::string stripped = state.substr(0, cut) + state.substr(state.find('\n', cut) + 1);
  EXPECT_THROW(other->load_state(stripped), EnvError);
}

TEST(BulletContract, BadActionsRaiseNamingTaskAndIndex) {
  for (const auto& f : bullet_tasks()) {
    auto env = make_env(f.name);
    env->reset();
    const int n = env->action_space().n;
    const auto expect_error = [&](const Action& a, const std::string& fragment) {
      try {
        env->step(a);
        ADD_FAILURE() << f.name << ": no error for " << fragment;
      } catch (const EnvError& e) {
        const std::string what = e.what();
        EXPECT_NE(what.find(f.name), std::string::npos) << what;
        EXPECT_NE(what.find(fragment), std::string::npos) << what;
      }
    };
    expect_error(Action(n + 1, 0.0), std::to_string(n));
    expect_error(Action{}, std::to_string(n));
    Action a(n, 0.0);
    a[n - 1] = std::numeric_limits<double>::quiet_NaN();
    expect_error(a, "action[" + std::to_string(n - 1) + "]");
    a[n - 1] = 0.0;
    a[0] = std::numeric_limits<double>::infinity();
    expect_error(a, "action[0]");
    EXPECT_NO_THROW(env->step(Action(n, 0.0))) << f.name;
  }
}

std::unique_ptr<mujoco::MujocoEnv> bare(const std::string& name) {
  using namespace mujoco;
  if (name == "InvertedPendulumBullet") return std::make_unique<InvertedPendulumBullet>();
  if (name == "InvertedDoublePendulumBullet") return std::make_unique<InvertedDoublePendulumBullet>();
  if (name == "InvertedPendulumSwingupBullet") return std::make_unique<InvertedPendulumSwingupBullet>();
  if (name == "ReacherBullet") return std::make_unique<ReacherBullet>();
  if (name == "Walker2DBullet") return std::make_unique<Walker2DBullet>();
  if (name.rfind("HalfCheetah", 0) == 0) return std::make_unique<HalfCheetahBullet>(name);
  if (name == "AntBullet") return std::make_unique<AntBullet>();
  if (name == "HopperBullet") return std::make_unique<HopperBullet>();
  return std::make_unique<HumanoidBullet>();
}

TEST(BulletContract, NoiseZeroIsExactlyTheNoiselessTaskAndTheDefaultIsNot) {
  for (const auto& f : bullet_tasks()) {
    auto wrapped = make_env(f.name, {{"noise", 0.0}});
    auto plain = bare(f.name);
    auto noisy = make_env(f.name);
    wrapped->seed(9);
    plain->seed(9);
    noisy->seed(9);
    const int n = steps_for(f.name);
    const auto rw = random_rollout(*wrapped, n, 4);
    EXPECT_TRUE(same(rw, random_rollout(*plain, n, 4))) << f.name;
    const auto rn = random_rollout(*noisy, n, 4);
    EXPECT_EQ(rn.resets[0], rw.resets[0]) << f.name << ": noise must not change initial states";
    EXPECT_NE(rn.steps[0].observation, rw.steps[0].observation) << f.name;
    EXPECT_EQ(rn.steps[0].reward, rw.steps[0].reward) << f.name << ": reward of the simulated step";
  }
}

TEST(BulletContract, ReacherEpisodesLast150Steps) {
  auto env = make_env("ReacherBullet");
  env->reset();
  for (int k = 1; k <= 150; ++k) {
    const auto r = env->step({0.1, -0.1});
    ASSERT_FALSE(r.terminated);
    ASSERT_EQ(r.truncated, k == 150) << "step " << k;
  }
}

// ---- returns of a uniform random policy and of zero actions (docs/envs.md) ----

struct Range {
  double random_low, random_high, zero_low, zero_high;
};

TEST(BulletContract, RandomAndZeroActionReturnsFallInDocumentedRanges) {
  const std::map<std::string, Range> ranges = {
      {"InvertedPendulumBullet", {10, 60, 10, 40}},
      {"InvertedDoublePendulumBullet", {200, 420, 250, 420}},
      {"InvertedPendulumSwingupBullet", {-900, -550, -950, -650}},
      {"ReacherBullet", {-30, -5, -5, 2}},
      {"Walker2DBullet", {10, 25, 25, 55}},
      {"HalfCheetahBullet", {-1550, -1350, -1320, -1180}},
      {"AntBullet", {450, 680, 760, 920}},
      {"HopperBullet", {15, 28, 33, 63}},
      {"HumanoidBullet", {-65, -30, 40, 65}}};
  for (const auto& [task, range] : ranges) {
    for (const bool random : {true, false}) {
      auto env = make_env(task);
      testing::RandomPolicy policy(100);
      const int episodes = 5;
      double total = 0.0;
      for (int e = 0; e < episodes; ++e) {
        env->seed(e);
        env->reset();
        while (true) {
          const Action a = random ? policy(env->action_space()) : Action(env->action_space().n, 0.0);
          const auto r = env->step(a);
          total += r.reward;
          if (r.done()) break;
        }
      }
      const double mean = total / episodes;
      EXPECT_GE(mean, random ? range.random_low : range.zero_low) << task << (random ? " random" : " zero");
      EXPECT_LE(mean, random ? range.random_high : range.zero_high) << task << (random ? " random" : " zero");
      RecordProperty(task + (random ? "_random_return" : "_zero_return"), std::to_string(mean));
    }
  }
}

// A Bullet substep skips the kinematics (and centres of mass) that the last observation
// computed (BulletEnv::step1_after). On every state a random rollout visits, the substep
// that reuses them must give the same bits as the one that runs mj_step1 whole, in the
// next state and in everything the step derives. Ant shows why models with a free joint
// never reuse them: mj_kinematics normalizes qpos's quaternions in place, so running it
// twice is not running it once.
using mujoco::BulletEnv;
using mujoco::MujocoEnv;
using Stage = MujocoEnv::PositionStage;

// Arrays a substep writes or reads (by name), each as its doubles.
std::vector<std::pair<std::string, std::vector<double>>> substep_arrays(const mjModel* m, const mjData* d) {
  auto take = [](const char* name, const double* p, int n) {
    return std::make_pair(std::string(name), std::vector<double>(p, p + n));
  };
  return {take("qpos", d->qpos, m->nq),          take("qvel", d->qvel, m->nv),
          take("qacc", d->qacc, m->nv),          take("qacc_warmstart", d->qacc_warmstart, m->nv),
          take("xpos", d->xpos, 3 * m->nbody),   take("xipos", d->xipos, 3 * m->nbody),
          take("ximat", d->ximat, 9 * m->nbody), take("subtree_com", d->subtree_com, 3 * m->nbody),
          take("cdof", d->cdof, 6 * m->nv),      take("cinert", d->cinert, 10 * m->nbody),
          take("cvel", d->cvel, 6 * m->nbody),   take("qM", d->qM, m->nM),
          take("qfrc_bias", d->qfrc_bias, m->nv), take("qfrc_constraint", d->qfrc_constraint, m->nv),
          take("efc_force", d->efc_force, d->nefc)};
}

// From the state of `d`, the observation's kinematics and then a substep, both ways: with
// mj_step1 whole (as before the reuse) into `whole` and with step1_after into `reused`.
// Returns the arrays that differ.
void copy_state(const mjModel* m, const mjData* from, mjData* to) {
  to->time = from->time;
  std::copy(from->qpos, from->qpos + m->nq, to->qpos);
  std::copy(from->qvel, from->qvel + m->nv, to->qvel);
  std::copy(from->qacc_warmstart, from->qacc_warmstart + m->nv, to->qacc_warmstart);
  std::copy(from->ctrl, from->ctrl + m->nu, to->ctrl);
  std::copy(from->qfrc_applied, from->qfrc_applied + m->nv, to->qfrc_applied);
}

std::vector<std::string> reuse_differs(const mjModel* m, const mjData* d, Stage stage, mjData* whole,
                                       mjData* reused) {
  copy_state(m, d, whole);
  copy_state(m, d, reused);
  mj_kinematics(m, whole);
  if (stage == Stage::kComPos) mj_comPos(m, whole);
  mj_step1(m, whole);
  mj_step2(m, whole);
  mj_kinematics(m, reused);
  if (stage == Stage::kComPos) mj_comPos(m, reused);
  BulletEnv::step1_after(m, reused, stage);
  mj_step2(m, reused);
  std::vector<std::string> differ;
  if (whole->ncon != reused->ncon || whole->nefc != reused->nefc) differ.push_back("ncon/nefc");
  const auto a = substep_arrays(m, whole), b = substep_arrays(m, reused);
  for (size_t i = 0; i < a.size() && differ.empty(); ++i) {
    if (!a[i].second.empty() &&  // memcmp of an empty vector's null data() is undefined
        std::memcmp(a[i].second.data(), b[i].second.data(), sizeof(double) * a[i].second.size()) != 0) {
      differ.push_back(a[i].first);
    }
  }
  return differ;
}

template <class Task>
int differing_states(Stage stage, int steps, int* contacts) {
  Task env;
  env.seed(5);
  env.reset();
  std::mt19937_64 g(6);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  mjData* whole = mj_makeData(env.model());
  mjData* reused = mj_makeData(env.model());
  int bad = 0;
  for (int k = 0; k < steps; ++k) {
    if (!reuse_differs(env.model(), env.data(), stage, whole, reused).empty()) ++bad;
    *contacts += env.data()->ncon > 0;
    Action a(env.action_space().n);
    for (double& x : a) x = u(g);
    if (env.step(a).done()) env.reset();
  }
  mj_deleteData(whole);
  mj_deleteData(reused);
  return bad;
}

TEST(BulletContract, ReusedKinematicsGiveTheBitsOfAWholeStep1) {
  ASSERT_TRUE(BulletEnv::reuses_positions()) << "MuJoCo " << mj_version() << ": every substep runs mj_step1 whole";
  int contacts = 0;
  EXPECT_EQ(differing_states<mujoco::ReacherBullet>(Stage::kKinematics, 300, &contacts), 0);
  EXPECT_EQ(differing_states<mujoco::InvertedDoublePendulumBullet>(Stage::kKinematics, 300, &contacts), 0);
  EXPECT_EQ(differing_states<mujoco::Walker2DBullet>(Stage::kComPos, 300, &contacts), 0);
  EXPECT_EQ(differing_states<mujoco::HopperBullet>(Stage::kComPos, 300, &contacts), 0);
  EXPECT_EQ(differing_states<mujoco::HalfCheetahBullet>(Stage::kComPos, 300, &contacts), 0);
  EXPECT_GT(contacts, 100) << "the states must include contacts with the floor";
  int ant_contacts = 0;
  EXPECT_GT(differing_states<mujoco::AntBullet>(Stage::kComPos, 300, &ant_contacts), 0)
      << "kinematics run twice on Ant's free joint should differ somewhere (this is why the "
         "models with quaternions never reuse them)";
}

}  // namespace
}  // namespace splinerl::envs
