// Registry entries, options, model lookup and MuJoCo's error handler.
#include <gtest/gtest.h>

#include <cstdlib>
#include <map>

#include "mujoco_test_util.h"
#include "splinerl/envs/mujoco/mujoco_env.h"
#include "splinerl/envs/mujoco/noise.h"

namespace splinerl::envs {
namespace {

using testing::mujoco_tasks;

const EnvInfo& info_of(const std::vector<EnvInfo>& all, const std::string& name) {
  for (const auto& i : all) {
    if (i.name == name) return i;
  }
  throw std::runtime_error("missing " + name);
}

TEST(MujocoRegistry, ListsEveryTaskWithTable3Noise) {
  const std::map<std::string, double> table3 = {
      {"InvertedPendulum", 0.02}, {"InvertedDoublePendulum", 0.01},
      {"InvertedPendulumSwingup", 0.05}, {"Reacher", 0.01}, {"Walker2D", 0.005},
      {"HalfCheetah", 0.005}, {"HalfCheetah1", 0.008}, {"HalfCheetah2", 0.01},
      {"Ant", 0.01}, {"Hopper", 0.003}, {"Humanoid", 0.003}};
  const auto all = list_envs();
  for (const auto& [name, sigma] : table3) {
    const EnvInfo& info = info_of(all, name);
    EXPECT_EQ(info.default_options.at("noise"), sigma) << name;
    EXPECT_EQ(info.default_options.at("max_steps"), 1000) << name;
    auto env = make_env(name);
    auto* noisy = dynamic_cast<mujoco::NoisyEnv*>(env.get());
    ASSERT_NE(noisy, nullptr) << name;
    EXPECT_EQ(noisy->sigma(), sigma) << name;
  }
}

TEST(MujocoRegistry, InfoMatchesTheConstructedEnv) {
  const std::map<std::string, std::pair<int, int>> sizes = {
      {"InvertedPendulum", {4, 1}}, {"InvertedDoublePendulum", {11, 1}},
      {"InvertedPendulumSwingup", {5, 1}}, {"Reacher", {11, 2}}, {"Walker2D", {17, 6}},
      {"HalfCheetah", {17, 6}}, {"Ant", {27, 8}}, {"Hopper", {11, 3}}, {"Humanoid", {376, 17}}};
  const auto all = list_envs();
  for (const auto& name : mujoco_tasks()) {
    const EnvInfo& info = info_of(all, name);
    auto env = make_env(name);
    EXPECT_EQ(env->name(), name);
    EXPECT_EQ(env->observation_size(), info.observation_size) << name;
    const auto space = env->action_space();
    EXPECT_FALSE(space.discrete());
    EXPECT_EQ(space.n, info.action_space.n) << name;
    EXPECT_EQ(space.low, info.action_space.low) << name;
    EXPECT_EQ(space.high, info.action_space.high) << name;
    EXPECT_EQ(static_cast<int>(env->reset().size()), info.observation_size) << name;
    const auto base = name.substr(0, 11) == "HalfCheetah" ? std::string("HalfCheetah") : name;
    if (sizes.count(base)) {
      EXPECT_EQ(info.observation_size, sizes.at(base).first) << name;
      EXPECT_EQ(info.action_space.n, sizes.at(base).second) << name;
    }
  }
}

TEST(MujocoRegistry, RejectsBadOptions) {
  EXPECT_THROW(make_env("Hopper", {{"noise", -0.1}}), EnvError);
  EXPECT_THROW(make_env("Hopper", {{"noise", 2.0}}), EnvError);
  EXPECT_THROW(make_env("Hopper", {{"max_steps", 0}}), EnvError);
  EXPECT_THROW(make_env("Hopper", {{"max_steps", 10.5}}), EnvError);
  EXPECT_THROW(make_env("Hopper", {{"sigma", 0.1}}), EnvError);
  try {
    make_env("Walker2D", {{"noise", -1.0}});
    FAIL() << "no error";
  } catch (const EnvError& e) {
    EXPECT_NE(std::string(e.what()).find("Walker2D"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("'noise'"), std::string::npos) << e.what();
  }
}

TEST(MujocoRegistry, ModelDirectoryCanBeOverridden) {
  ASSERT_EQ(setenv("SPLINERL_MODEL_DIR", "/nonexistent/splinerl-models", 1), 0);
  try {
    make_env("Hopper");
    unsetenv("SPLINERL_MODEL_DIR");
    FAIL() << "loaded a model from a missing directory";
  } catch (const EnvError& e) {
    unsetenv("SPLINERL_MODEL_DIR");
    EXPECT_NE(std::string(e.what()).find("/nonexistent/splinerl-models/hopper.xml"), std::string::npos)
        << e.what();
  }
  EXPECT_NO_THROW(make_env("Hopper"));
}

TEST(MujocoRegistry, MujocoErrorsBecomeEnvErrors) {
  mujoco::install_mujoco_handlers();
  EXPECT_THROW(mju_error("deliberate test error"), EnvError);
}

}  // namespace
}  // namespace splinerl::envs
