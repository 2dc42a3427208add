// Stochastic CartPole: the classic dynamics, the time limit, the neighbour moves,
// determinism, checkpoint round trips and validation.
#include "splinerl/envs/cartpole.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

namespace splinerl::envs {
namespace {

using State = CartPole::State;

// A hand-tuned linear controller that keeps the classic pole up for 500 steps.
int balance(const Observation& s) {
  return (0.1 * s[0] + 0.5 * s[1] + 10.0 * s[2] + 2.0 * s[3]) > 0 ? 1 : 0;
}

// Expects `f` to throw EnvError whose message contains every string in `parts`.
template <typename F>
void expect_env_error(F f, const std::vector<std::string>& parts) {
  try {
    f();
    ADD_FAILURE() << "no EnvError thrown";
  } catch (const EnvError& e) {
    for (const auto& p : parts) {
      EXPECT_NE(std::string(e.what()).find(p), std::string::npos)
          << "message '" << e.what() << "' does not name '" << p << "'";
    }
  }
}

TEST(CartPole, DynamicsFromRestMatchesHandDerivation) {
  // From rest, pushing right (+10 N): sin = 0, cos = 1, total mass 1.1,
  //   temp = 10 / 1.1 = 100/11
  //   theta_acc = -temp / (0.5 (4/3 - 0.1/1.1)) = -(100/11) / (41/66) = -600/41
  //   x_acc = temp - 0.05 theta_acc / 1.1 = 100/11 + 300/451 = 4400/451
  // Euler with tau = 0.02: x_dot = 88/451, theta_dot = -12/41, positions unchanged.
  const State s = CartPole::dynamics({0, 0, 0, 0}, 1);
  EXPECT_DOUBLE_EQ(s[0], 0.0);
  EXPECT_DOUBLE_EQ(s[1], 88.0 / 451.0);
  EXPECT_DOUBLE_EQ(s[2], 0.0);
  EXPECT_DOUBLE_EQ(s[3], -12.0 / 41.0);
  // Pushing left mirrors it.
  const State l = CartPole::dynamics({0, 0, 0, 0}, 0);
  EXPECT_DOUBLE_EQ(l[1], -88.0 / 451.0);
  EXPECT_DOUBLE_EQ(l[3], 12.0 / 41.0);
}

TEST(CartPole, DynamicsMatchesGymReferenceValues) {
  // Reference values from a transcription of Gym's CartPoleEnv.step (euler) in Python.
  const State a = CartPole::dynamics({0.1, -0.2, 0.05, 0.3}, 0);
  EXPECT_NEAR(a[0], 0.096, 1e-15);
  EXPECT_NEAR(a[1], -0.3957976546439626, 1e-14);
  EXPECT_NEAR(a[2], 0.056, 1e-15);
  EXPECT_NEAR(a[3], 0.6080233136061515, 1e-14);
  const State b = CartPole::dynamics({-1.0, 0.5, -0.1, -0.4}, 1);
  EXPECT_NEAR(b[0], -0.99, 1e-15);
  EXPECT_NEAR(b[1], 0.6963877519375107, 1e-14);
  EXPECT_NEAR(b[2], -0.108, 1e-15);
  EXPECT_NEAR(b[3], -0.7224609712752836, 1e-14);
}

TEST(CartPole, ThresholdsAreTwelveDegreesAndTwoPointFourMetres) {
  const double t = 12.0 * 2.0 * M_PI / 360.0;
  EXPECT_FALSE(CartPole::out_of_bounds({2.4, 0, t, 0}));
  EXPECT_FALSE(CartPole::out_of_bounds({-2.4, 0, -t, 0}));
  EXPECT_TRUE(CartPole::out_of_bounds({2.4 + 1e-12, 0, 0, 0}));
  EXPECT_TRUE(CartPole::out_of_bounds({0, 0, -t - 1e-12, 0}));
}

TEST(CartPole, ResetDrawsFromTheInitialBox) {
  CartPole env;
  env.seed(7);
  for (int i = 0; i < 200; ++i) {
    const Observation o = env.reset();
    ASSERT_EQ(o.size(), 4u);
    for (double v : o) {
      EXPECT_GE(v, -0.05);
      EXPECT_LT(v, 0.05);
    }
  }
}

TEST(CartPole, ZeroNeighbourProbIsClassicDeterministicCartPole) {
  CartPoleOptions o;
  o.neighbour_prob = 0.0;
  CartPole env(o);
  env.seed(3);
  Observation obs = env.reset();
  State s{obs[0], obs[1], obs[2], obs[3]};
  for (int t = 0; t < 500; ++t) {
    const int a = (t * 7) % 3 == 0 ? 1 : balance(obs);
    const StepResult r = env.step({double(a)});
    s = CartPole::dynamics(s, a);
    for (int i = 0; i < 4; ++i) ASSERT_EQ(r.observation[i], s[i]) << "step " << t;
    EXPECT_EQ(r.reward, 1.0);
    obs = r.observation;
    if (r.done()) break;
  }
  EXPECT_EQ(env.neighbour_moves(), 0);
}

TEST(CartPole, FallingPoleTerminatesNotTruncates) {
  CartPole env;
  env.seed(1);
  env.reset();
  StepResult r;
  int steps = 0;
  do {
    r = env.step({1.0});
    ++steps;
    EXPECT_EQ(r.reward, 1.0);  // +1 on every step, the last included
  } while (!r.done());
  EXPECT_TRUE(r.terminated);
  EXPECT_FALSE(r.truncated);
  EXPECT_LT(steps, 100);
  // The episode is over: stepping again is an error until reset.
  expect_env_error([&] { env.step({0.0}); }, {"CartPole", "reset"});
}

TEST(CartPole, BalancedPoleIsTruncatedAtFiveHundredSteps) {
  CartPoleOptions o;
  o.neighbour_prob = 0.0;
  CartPole env(o);
  env.seed(11);
  Observation obs = env.reset();
  double ret = 0;
  for (int t = 1; t <= 500; ++t) {
    const StepResult r = env.step({double(balance(obs))});
    ret += r.reward;
    obs = r.observation;
    ASSERT_FALSE(r.terminated) << "the controller dropped the pole at step " << t;
    ASSERT_EQ(r.truncated, t == 500) << "step " << t;
  }
  EXPECT_EQ(ret, 500.0);
  EXPECT_EQ(env.steps(), 500);
}

TEST(CartPole, TerminationTakesPrecedenceOverTruncation) {
  CartPoleOptions o;
  o.neighbour_prob = 0.0;
  int fall = 0;
  {
    CartPole env(o);
    env.seed(5);
    env.reset();
    while (!env.step({1.0}).done()) {
    }
    fall = env.steps();
  }
  o.max_steps = fall;  // the time limit falls on the step the pole falls
  CartPole env(o);
  env.seed(5);
  env.reset();
  StepResult r;
  do r = env.step({1.0});
  while (!r.done());
  EXPECT_EQ(env.steps(), fall);
  EXPECT_TRUE(r.terminated);
  EXPECT_FALSE(r.truncated);
}

TEST(CartPole, MaxStepsOptionSetsTheTimeLimit) {
  auto env = make_env("CartPole", {{"max_steps", 3}, {"neighbour_prob", 0.0}});
  env->seed(2);
  env->reset();
  EXPECT_FALSE(env->step({0.0}).done());
  EXPECT_FALSE(env->step({1.0}).done());
  const StepResult r = env->step({0.0});
  EXPECT_TRUE(r.truncated);
  EXPECT_FALSE(r.terminated);
}

TEST(CartPole, NeighbourMoveFrequencyMatchesProbability) {
  // Counts the steps whose next state differs from the classic one; each such move is a
  // displacement of at most neighbour_radius in every component.
  for (const double p : {0.05, 0.3}) {
    CartPoleOptions o;
    o.neighbour_prob = p;
    CartPole env(o);
    env.seed(123);
    int moves = 0, total = 0;
    Observation obs = env.reset();
    const int n = 40000;
    while (total < n) {
      const State before{obs[0], obs[1], obs[2], obs[3]};
      const int a = balance(obs);
      const StepResult r = env.step({double(a)});
      const State classic = CartPole::dynamics(before, a);
      bool moved = false;
      for (int i = 0; i < 4; ++i) {
        const double d = r.observation[i] - classic[i];
        EXPECT_LE(std::abs(d), o.neighbour_radius + 1e-12);
        moved = moved || d != 0.0;
      }
      moves += moved;
      ++total;
      obs = r.done() ? env.reset() : r.observation;
    }
    const double freq = double(moves) / total;
    const double se = std::sqrt(p * (1 - p) / total);
    EXPECT_NEAR(freq, p, 4.5 * se) << "p = " << p;
  }
}

TEST(CartPole, SameSeedSameTrajectoryDifferentSeedDiffers) {
  auto run = [](std::uint64_t seed) {
    CartPole env;
    env.seed(seed);
    std::vector<double> trace;
    Observation obs = env.reset();
    for (int t = 0; t < 2000; ++t) {
      const StepResult r = env.step({double(balance(obs))});
      trace.insert(trace.end(), r.observation.begin(), r.observation.end());
      trace.push_back(r.done());
      obs = r.done() ? env.reset() : r.observation;
    }
    return trace;
  };
  EXPECT_EQ(run(42), run(42));
  EXPECT_NE(run(42), run(43));
}

TEST(CartPole, SaveLoadContinuesBitForBit) {
  CartPoleOptions o;
  o.neighbour_prob = 0.2;  // many random moves, so the generator state matters
  auto play = [](CartPole& env, Observation obs, int n) {
    std::vector<double> trace;
    for (int t = 0; t < n; ++t) {
      const StepResult r = env.step({double(balance(obs))});
      trace.insert(trace.end(), r.observation.begin(), r.observation.end());
      trace.push_back(r.reward);
      trace.push_back(r.terminated);
      trace.push_back(r.truncated);
      obs = r.done() ? env.reset() : r.observation;
      if (r.done()) trace.insert(trace.end(), obs.begin(), obs.end());
    }
    return trace;
  };
  CartPole a(o);
  a.seed(9);
  Observation obs = a.reset();
  for (int t = 0; t < 37; ++t) obs = a.step({double(balance(obs))}).observation;
  const std::string saved = a.save_state();
  const std::vector<double> expected = play(a, obs, 1500);

  CartPole b(o);
  b.seed(999);  // overwritten by load_state
  b.load_state(saved);
  EXPECT_EQ(b.steps(), 37);
  const Observation resumed(b.state().begin(), b.state().end());
  EXPECT_EQ(resumed, obs);
  EXPECT_EQ(play(b, resumed, 1500), expected);
  EXPECT_EQ(b.save_state(), a.save_state());
}

TEST(CartPole, LoadStateRejectsMalformedStrings) {
  CartPole env;
  for (const std::string bad : {"", "garbage", "CartPole-state-v1 1 2 3",
                                "WindyGridworld-state-v1 0 0 0 0 0"}) {
    expect_env_error([&] { env.load_state(bad); }, {"CartPole", "load_state"});
  }
  std::string s = env.save_state();
  expect_env_error([&] { env.load_state(s + " extra"); }, {"CartPole"});
}

TEST(CartPole, BadActionsRaiseNamingTheTask) {
  CartPole env;
  env.reset();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (const Action& a : std::vector<Action>{{2.0}, {-1.0}, {0.5}, {nan}}) {
    expect_env_error([&] { env.step(a); }, {"CartPole", "action[0]"});
  }
  expect_env_error([&] { env.step({}); }, {"CartPole", "1 element"});
  expect_env_error([&] { env.step({0.0, 1.0}); }, {"CartPole", "1 element"});
  CartPole fresh;
  expect_env_error([&] { fresh.step({0.0}); }, {"CartPole", "reset"});
}

TEST(CartPole, BadOptionsRaiseNamingThem) {
  expect_env_error([] { make_env("CartPole", {{"neighbour_prob", 1.5}}); },
                   {"CartPole", "neighbour_prob", "[0, 1]"});
  expect_env_error([] { make_env("CartPole", {{"neighbour_prob", -0.1}}); },
                   {"neighbour_prob"});
  expect_env_error([] { make_env("CartPole", {{"neighbour_radius", -1}}); },
                   {"neighbour_radius"});
  expect_env_error([] { make_env("CartPole", {{"max_steps", 0}}); }, {"max_steps"});
  expect_env_error([] { make_env("CartPole", {{"max_steps", 2.5}}); }, {"max_steps"});
  expect_env_error([] { make_env("CartPole", {{"noise", 0.1}}); }, {"CartPole", "noise"});
  CartPoleOptions o;
  o.neighbour_prob = 2;
  expect_env_error([&] { CartPole env(o); }, {"neighbour_prob"});
}

TEST(CartPole, IsRegisteredWithItsOptions) {
  bool found = false;
  for (const EnvInfo& info : list_envs()) {
    if (info.name != "CartPole") continue;
    found = true;
    EXPECT_EQ(info.observation_size, 4);
    EXPECT_TRUE(info.action_space.discrete());
    EXPECT_EQ(info.action_space.n, 2);
    EXPECT_EQ(info.default_options.at("neighbour_prob"), 0.05);
    EXPECT_EQ(info.default_options.at("max_steps"), 500);
  }
  EXPECT_TRUE(found);
  auto env = make_env("CartPole", {{"neighbour_prob", 0.1}});
  EXPECT_EQ(env->name(), "CartPole");
  EXPECT_EQ(env->observation_size(), 4);
  EXPECT_EQ(env->reset().size(), 4u);
}

}  // namespace
}  // namespace splinerl::envs
