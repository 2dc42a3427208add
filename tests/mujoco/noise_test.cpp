// The paper's injected state noise (Table 3): statistics of the perturbation, quaternion
// renormalization, and sigma 0 being exactly the noiseless task.
#include <gtest/gtest.h>

#include <cmath>

#include "mujoco_test_util.h"
#include "splinerl/envs/mujoco/ant.h"
#include "splinerl/envs/mujoco/half_cheetah.h"
#include "splinerl/envs/mujoco/noise.h"
#include "splinerl/envs/mujoco/reacher.h"

namespace splinerl::envs {
namespace {

using namespace mujoco;

struct Moments {
  double n = 0, sum = 0, sum_sq = 0;
  void add(double x) {
    n += 1;
    sum += x;
    sum_sq += x * x;
  }
  double mean() const { return sum / n; }
  double sd() const { return std::sqrt(sum_sq / n - mean() * mean()); }
};

void expect_matches_sigma(const Moments& m, double sigma) {
  // Mean within 5 standard errors; the sd within 3% (the sd's standard error is about
  // sigma / sqrt(2 n), under 0.5% here).
  EXPECT_NEAR(m.mean(), 0.0, 5.0 * sigma / std::sqrt(m.n));
  EXPECT_NEAR(m.sd(), sigma, 0.03 * sigma);
}

TEST(MujocoNoise, PerturbationHasMeanZeroAndSdSigma) {
  HalfCheetah env;
  env.reset();
  const mjModel* m = env.model();
  mjData* d = env.data();
  const std::vector<double> q0(d->qpos, d->qpos + m->nq), v0(d->qvel, d->qvel + m->nv);
  Rng rng(42);
  const double sigma = 0.01;
  Moments all, first_qpos, last_qvel;
  for (int k = 0; k < 3000; ++k) {
    std::copy(q0.begin(), q0.end(), d->qpos);
    std::copy(v0.begin(), v0.end(), d->qvel);
    perturb_state(m, d, m->nq, m->nv, sigma, rng);
    for (int i = 0; i < m->nq; ++i) all.add(d->qpos[i] - q0[i]);
    for (int i = 0; i < m->nv; ++i) all.add(d->qvel[i] - v0[i]);
    first_qpos.add(d->qpos[0] - q0[0]);
    last_qvel.add(d->qvel[m->nv - 1] - v0[m->nv - 1]);
  }
  expect_matches_sigma(all, sigma);
  // Each coordinate on its own, too (fewer samples: looser).
  EXPECT_NEAR(first_qpos.sd(), sigma, 0.1 * sigma);
  EXPECT_NEAR(last_qvel.sd(), sigma, 0.1 * sigma);
}

TEST(MujocoNoise, WrapperAddsSigmaNoiseAfterEachStep) {
  // Compare each noisy step with the noiseless step from the same state.
  const double sigma = 0.008;
  auto noisy = make_env("HalfCheetah1");
  auto& wrapper = dynamic_cast<NoisyEnv&>(*noisy);
  ASSERT_EQ(wrapper.sigma(), sigma);
  HalfCheetah clean("HalfCheetah1");
  noisy->seed(1);
  noisy->reset();
  testing::RandomPolicy policy(2);
  Moments diffs;
  for (int k = 0; k < 600; ++k) {
    clean.load_state(wrapper.inner().save_state());
    const Action a = policy(noisy->action_space());
    const auto rc = clean.step(a);
    const auto rn = noisy->step(a);
    ASSERT_EQ(rn.reward, rc.reward);  // reward of the simulated transition
    ASSERT_EQ(rn.terminated, rc.terminated);
    for (size_t i = 0; i < rn.observation.size(); ++i) diffs.add(rn.observation[i] - rc.observation[i]);
    if (rn.done()) noisy->reset();
  }
  expect_matches_sigma(diffs, sigma);
}

TEST(MujocoNoise, QuaternionsStayNormalized) {
  auto env = make_env("Ant", {{"noise", 0.05}});
  auto& inner = dynamic_cast<NoisyEnv&>(*env).inner();
  env->reset();
  testing::RandomPolicy policy(3);
  for (int k = 0; k < 30; ++k) {
    const auto r = env->step(policy(env->action_space()));
    const double* quat = inner.data()->qpos + 3;
    const double norm = std::sqrt(quat[0] * quat[0] + quat[1] * quat[1] + quat[2] * quat[2] + quat[3] * quat[3]);
    ASSERT_NEAR(norm, 1.0, 1e-12);
    ASSERT_EQ(r.observation[1], quat[0]);  // the observation shows the perturbed state
    if (r.done()) env->reset();
  }
}

TEST(MujocoNoise, ReacherTargetIsNotPerturbed) {
  auto env = make_env("Reacher", {{"noise", 0.05}});
  const auto obs0 = env->reset();
  for (int k = 0; k < 50; ++k) {
    const auto r = env->step({0.0, 0.0});
    ASSERT_EQ(r.observation[4], obs0[4]);
    ASSERT_EQ(r.observation[5], obs0[5]);
  }
}

TEST(MujocoNoise, NoiseZeroIsExactlyTheNoiselessTask) {
  for (const std::string task : {"HalfCheetah", "Ant", "Reacher"}) {
    auto wrapped = make_env(task, {{"noise", 0.0}});
    std::unique_ptr<MujocoEnv> bare;
    if (task == "HalfCheetah") bare = std::make_unique<HalfCheetah>();
    if (task == "Ant") bare = std::make_unique<Ant>();
    if (task == "Reacher") bare = std::make_unique<Reacher>();
    wrapped->seed(9);
    bare->seed(9);
    EXPECT_TRUE(testing::same(testing::random_rollout(*wrapped, 300, 4),
                              testing::random_rollout(*bare, 300, 4)))
        << task;
  }
}

TEST(MujocoNoise, NoiseChangesTransitionsButNotInitialStates) {
  auto quiet = make_env("HalfCheetah", {{"noise", 0.0}});
  auto loud = make_env("HalfCheetah", {{"noise", 0.01}});
  quiet->seed(5);
  loud->seed(5);
  EXPECT_EQ(quiet->reset(), loud->reset());
  const auto rq = quiet->step(Action(6, 0.0));
  const auto rl = loud->step(Action(6, 0.0));
  EXPECT_EQ(rq.reward, rl.reward);
  EXPECT_NE(rq.observation, rl.observation);
}

TEST(MujocoNoise, RngSaveLoadAndNormalDraws) {
  Rng a(7);
  for (int k = 0; k < 3; ++k) a.normal();  // leaves a spare value pending
  Rng b;
  b.load("test", a.save());
  for (int k = 0; k < 10; ++k) ASSERT_EQ(a.normal(), b.normal());
  EXPECT_THROW(b.load("test", "garbage"), EnvError);
  Moments m;
  Rng c(1);
  for (int k = 0; k < 200000; ++k) m.add(c.normal());
  EXPECT_NEAR(m.mean(), 0.0, 0.01);
  EXPECT_NEAR(m.sd(), 1.0, 0.01);
  EXPECT_NE(derive_seed(1, 1), derive_seed(1, 2));
  EXPECT_NE(derive_seed(1, 1), derive_seed(2, 1));
}

}  // namespace
}  // namespace splinerl::envs
