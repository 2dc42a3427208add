// Stochastic Windy Gridworld: wind, edges and goal on hand-picked transitions, the exact
// model against step(), the time limit, determinism, checkpoints and validation.
#include "splinerl/envs/windy_gridworld.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <map>
#include <string>
#include <vector>

namespace splinerl::envs {
namespace {

using windy::kDown;
using windy::kGoal;
using windy::kLeft;
using windy::kRight;
using windy::kStart;
using windy::kUp;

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

WindyGridworldOptions deterministic() {
  WindyGridworldOptions o;
  o.random_prob = 0.0;
  return o;
}

// One deterministic step of the env from `from`.
StepResult step_from(GridCell from, int action) {
  WindyGridworld env(deterministic());
  env.reset_to(from);
  return env.step({double(action)});
}

TEST(WindyGridworld, WindIsSuttonAndBartos) {
  const int expected[10] = {0, 0, 0, 1, 1, 1, 2, 2, 1, 0};
  for (int c = 0; c < 10; ++c) EXPECT_EQ(windy::wind(c), expected[c]) << "column " << c;
  EXPECT_THROW(windy::wind(10), std::invalid_argument);
}

TEST(WindyGridworld, WindPushesNorthFromTheColumnMovedFrom) {
  // Calm column: a plain move.
  EXPECT_EQ(windy::move({3, 0}, kRight, true), (GridCell{3, 1}));
  // Column 3 (wind 1): right from (3, 3) ends one row up, in column 4.
  EXPECT_EQ(windy::move({3, 3}, kRight, true), (GridCell{2, 4}));
  // Column 6 (wind 2): up from (3, 6) goes 1 + 2 rows north.
  EXPECT_EQ(windy::move({3, 6}, kUp, true), (GridCell{0, 6}));
  // The wind is that of the column moved FROM: left from column 8 (wind 1) into column 7
  // (wind 2) rises one row, not two.
  EXPECT_EQ(windy::move({3, 8}, kLeft, true), (GridCell{2, 7}));
  // Right from column 5 (wind 1) into column 6 (wind 2) rises one row.
  EXPECT_EQ(windy::move({5, 5}, kRight, true), (GridCell{4, 6}));
  // Down against wind 2 nets one row north.
  EXPECT_EQ(windy::move({4, 7}, kDown, true), (GridCell{3, 7}));
  // Without wind the same moves are plain.
  EXPECT_EQ(windy::move({3, 6}, kUp, false), (GridCell{2, 6}));
  EXPECT_EQ(windy::move({3, 3}, kRight, false), (GridCell{3, 4}));
}

TEST(WindyGridworld, EdgesClipTheMoveAndTheWindOnce) {
  EXPECT_EQ(windy::move({0, 0}, kUp, true), (GridCell{0, 0}));
  EXPECT_EQ(windy::move({0, 0}, kLeft, true), (GridCell{0, 0}));
  EXPECT_EQ(windy::move({6, 0}, kDown, true), (GridCell{6, 0}));
  EXPECT_EQ(windy::move({6, 9}, kRight, true), (GridCell{6, 9}));
  EXPECT_EQ(windy::move({6, 9}, kDown, false), (GridCell{6, 9}));
  // The wind pushes against the top edge: row 1 - 1 - 2 < 0 clips to row 0.
  EXPECT_EQ(windy::move({1, 7}, kUp, true), (GridCell{0, 7}));
  EXPECT_EQ(windy::move({0, 7}, kDown, true), (GridCell{0, 7}));  // 0 + 1 - 2 -> 0
  EXPECT_EQ(windy::move({0, 6}, kRight, true), (GridCell{0, 7}));
  // Move and wind are added before clipping: down from the bottom row in column 6 ends
  // at row 6 + 1 - 2 = 5.
  EXPECT_EQ(windy::move({6, 6}, kDown, true), (GridCell{5, 6}));
  // The wind of column 8 still lifts a move into the calm last column.
  EXPECT_EQ(windy::move({4, 8}, kRight, true), (GridCell{3, 9}));
  // Against the top edge in a windy column only the sideways part of the move acts.
  EXPECT_EQ(windy::move({0, 4}, kLeft, true), (GridCell{0, 3}));
}

TEST(WindyGridworld, ReachingTheGoalTerminatesWithMinusOne) {
  const StepResult r = step_from({4, 8}, kLeft);  // column 8 wind 1: (4,8) -> (3,7)
  EXPECT_EQ(r.observation, (Observation{3, 7}));
  EXPECT_EQ(r.reward, -1.0);
  EXPECT_TRUE(r.terminated);
  EXPECT_FALSE(r.truncated);
  const StepResult s = step_from({3, 6}, kRight);  // wind 2: lands at (1, 7), not the goal
  EXPECT_EQ(s.observation, (Observation{1, 7}));
  EXPECT_FALSE(s.done());
  EXPECT_EQ(s.reward, -1.0);
}

TEST(WindyGridworld, SuttonBartoFifteenStepPathWithoutStochasticity) {
  // Right x9, down x4, left x2: 15 steps from (3, 0) to the goal (Example 6.5).
  WindyGridworld env(deterministic());
  EXPECT_EQ(env.reset(), (Observation{3, 0}));
  std::vector<int> actions(9, kRight);
  actions.insert(actions.end(), 4, kDown);
  actions.insert(actions.end(), 2, kLeft);
  double ret = 0;
  StepResult r;
  for (std::size_t i = 0; i < actions.size(); ++i) {
    ASSERT_FALSE(r.done()) << "ended early at step " << i;
    r = env.step({double(actions[i])});
    ret += r.reward;
  }
  EXPECT_TRUE(r.terminated);
  EXPECT_EQ(ret, -15.0);
}

TEST(WindyGridworld, ExactModelSumsToOneAndIsAbsorbingAtTheGoal) {
  for (const double p : {0.0, 0.1, 0.5, 1.0}) {
    for (int i = 0; i < windy::kNumCells; ++i) {
      for (int a = 0; a < windy::kNumActions; ++a) {
        const auto ts = windy::transitions(windy::cell_at(i), a, p);
        double total = 0;
        for (std::size_t k = 0; k < ts.size(); ++k) {
          EXPECT_GT(ts[k].prob, 0.0);
          EXPECT_TRUE(windy::in_grid(ts[k].next));
          EXPECT_EQ(ts[k].terminal, ts[k].next == kGoal);
          for (std::size_t m = 0; m < k; ++m) EXPECT_NE(ts[m].next, ts[k].next);  // merged
          total += ts[k].prob;
        }
        EXPECT_NEAR(total, 1.0, 1e-15) << "cell " << i << " action " << a << " p " << p;
      }
    }
  }
  const auto g = windy::transitions(kGoal, kUp, 0.1);
  ASSERT_EQ(g.size(), 1u);
  EXPECT_EQ(g[0].next, kGoal);
  EXPECT_EQ(g[0].prob, 1.0);
  EXPECT_EQ(g[0].reward, 0.0);
}

TEST(WindyGridworld, ExactModelOnAHandPickedCorner) {
  // (0, 0), up, p = 0.1: the windy move and the random up and left stay put
  // (0.9 + 0.025 + 0.025); random down -> (1, 0) and random right -> (0, 1), 0.025 each.
  const auto ts = windy::transitions({0, 0}, kUp, 0.1);
  std::map<int, double> p;
  for (const auto& t : ts) p[windy::cell_index(t.next)] = t.prob;
  ASSERT_EQ(p.size(), 3u);
  EXPECT_NEAR(p[windy::cell_index({0, 0})], 0.95, 1e-15);
  EXPECT_NEAR(p[windy::cell_index({1, 0})], 0.025, 1e-15);
  EXPECT_NEAR(p[windy::cell_index({0, 1})], 0.025, 1e-15);
  for (const auto& t : ts) EXPECT_EQ(t.reward, -1.0);
}

TEST(WindyGridworld, ExactModelAgreesWithEmpiricalFrequencies) {
  struct Case {
    GridCell from;
    int action;
    double p;
  };
  const std::vector<Case> cases = {{{3, 6}, kUp, 0.1},   {{0, 0}, kUp, 0.1},
                                   {{4, 8}, kLeft, 0.1}, {{6, 9}, kRight, 0.5},
                                   {{2, 7}, kDown, 0.5}, {{3, 3}, kRight, 1.0}};
  const int n = 20000;
  for (const Case& c : cases) {
    WindyGridworldOptions o;
    o.random_prob = c.p;
    WindyGridworld env(o);
    env.seed(77);
    std::map<int, int> counts;
    for (int i = 0; i < n; ++i) {
      env.reset_to(c.from);
      const StepResult r = env.step({double(c.action)});
      const GridCell next{int(r.observation[0]), int(r.observation[1])};
      ++counts[windy::cell_index(next)];
      EXPECT_EQ(r.terminated, next == kGoal);
    }
    std::map<int, double> model;
    for (const auto& t : windy::transitions(c.from, c.action, c.p)) {
      model[windy::cell_index(t.next)] = t.prob;
    }
    for (const auto& [cell, count] : counts) {
      EXPECT_TRUE(model.count(cell)) << "outcome " << cell << " is not in the model";
    }
    for (const auto& [cell, prob] : model) {
      const double freq = double(counts[cell]) / n;
      const double se = std::sqrt(prob * (1 - prob) / n);
      EXPECT_NEAR(freq, prob, 4.5 * se + 1e-12)
          << "from (" << c.from.row << ", " << c.from.col << ") action " << c.action
          << " to cell " << cell;
    }
  }
}

TEST(WindyGridworld, TruncatesAtMaxSteps) {
  auto env = make_env("WindyGridworld", {{"random_prob", 0.0}, {"max_steps", 5}});
  env->reset();
  for (int t = 1; t <= 5; ++t) {
    const StepResult r = env->step({double(kUp)});  // into the top wall, forever
    EXPECT_FALSE(r.terminated);
    EXPECT_EQ(r.truncated, t == 5);
  }
  expect_env_error([&] { env->step({0.0}); }, {"WindyGridworld", "reset"});
  EXPECT_EQ(WindyGridworld().options().max_steps, 1000);
}

TEST(WindyGridworld, ObservationIsCoordinatesOptionallyNormalized) {
  WindyGridworld raw;
  EXPECT_EQ(raw.observation_size(), 2);
  EXPECT_EQ(raw.observe({6, 9}), (Observation{6, 9}));
  auto norm = make_env("WindyGridworld", {{"normalize_obs", 1}});
  EXPECT_EQ(norm->reset(), (Observation{0.5, 0.0}));
  WindyGridworldOptions o;
  o.normalize_obs = true;
  EXPECT_EQ(WindyGridworld(o).observe({6, 9}), (Observation{1.0, 1.0}));
}

TEST(WindyGridworld, SameSeedSameTrajectoryAndSaveLoadContinues) {
  auto play = [](WindyGridworld& env, int n) {
    std::vector<double> trace;
    for (int t = 0; t < n; ++t) {
      const StepResult r = env.step({double(t % 4)});
      trace.insert(trace.end(), r.observation.begin(), r.observation.end());
      trace.push_back(r.terminated);
      trace.push_back(r.truncated);
      if (r.done()) env.reset();
    }
    return trace;
  };
  WindyGridworldOptions o;
  o.random_prob = 0.3;
  o.max_steps = 50;
  WindyGridworld a(o), b(o), c(o);
  a.seed(5);
  b.seed(5);
  c.seed(6);
  a.reset();
  b.reset();
  c.reset();
  EXPECT_EQ(play(a, 3000), play(b, 3000));
  EXPECT_NE(play(a, 3000), play(c, 3000));

  const std::string saved = a.save_state();
  const std::vector<double> expected = play(a, 3000);
  WindyGridworld d(o);
  d.seed(123);
  d.load_state(saved);
  EXPECT_EQ(play(d, 3000), expected);
  EXPECT_EQ(d.save_state(), a.save_state());
}

TEST(WindyGridworld, LoadStateRejectsMalformedStrings) {
  WindyGridworld env;
  for (const std::string bad : {"", "CartPole-state-v1 0", "WindyGridworld-state-v1 3 0 0",
                                "WindyGridworld-state-v1 9 0 0 1 0 1 2 3"}) {
    expect_env_error([&] { env.load_state(bad); }, {"WindyGridworld", "load_state"});
  }
}

TEST(WindyGridworld, BadActionsRaiseNamingTheTask) {
  WindyGridworld env;
  expect_env_error([&] { env.step({0.0}); }, {"WindyGridworld", "reset"});
  env.reset();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (const Action& a : std::vector<Action>{{4.0}, {-1.0}, {1.5}, {nan}}) {
    expect_env_error([&] { env.step(a); }, {"WindyGridworld", "action[0]", "[0, 4)"});
  }
  expect_env_error([&] { env.step({}); }, {"WindyGridworld", "1 element"});
  expect_env_error([&] { env.reset_to(kGoal); }, {"WindyGridworld", "goal"});
  expect_env_error([&] { env.reset_to({7, 0}); }, {"WindyGridworld", "off the grid"});
  EXPECT_THROW(windy::transitions({0, 0}, 4, 0.1), std::invalid_argument);
  EXPECT_THROW(windy::transitions({0, 10}, 0, 0.1), std::invalid_argument);
  EXPECT_THROW(windy::transitions({0, 0}, 0, 1.1), std::invalid_argument);
}

TEST(WindyGridworld, BadOptionsRaiseNamingThem) {
  expect_env_error([] { make_env("WindyGridworld", {{"random_prob", 1.2}}); },
                   {"WindyGridworld", "random_prob", "[0, 1]"});
  expect_env_error([] { make_env("WindyGridworld", {{"random_prob", -0.5}}); },
                   {"random_prob"});
  expect_env_error([] { make_env("WindyGridworld", {{"max_steps", 0}}); }, {"max_steps"});
  expect_env_error([] { make_env("WindyGridworld", {{"max_steps", 10.5}}); }, {"max_steps"});
  expect_env_error([] { make_env("WindyGridworld", {{"normalize_obs", 0.5}}); },
                   {"normalize_obs", "0 or 1"});
  expect_env_error([] { make_env("WindyGridworld", {{"neighbour_prob", 0.1}}); },
                   {"WindyGridworld", "neighbour_prob"});
}

TEST(WindyGridworld, IsRegisteredWithItsOptions) {
  bool found = false;
  for (const EnvInfo& info : list_envs()) {
    if (info.name != "WindyGridworld") continue;
    found = true;
    EXPECT_EQ(info.observation_size, 2);
    EXPECT_TRUE(info.action_space.discrete());
    EXPECT_EQ(info.action_space.n, 4);
    EXPECT_EQ(info.default_options.at("random_prob"), 0.1);
    EXPECT_EQ(info.default_options.at("max_steps"), 1000);
    EXPECT_EQ(info.default_options.at("normalize_obs"), 0);
  }
  EXPECT_TRUE(found);
  auto env = make_env("WindyGridworld");
  EXPECT_EQ(env->name(), "WindyGridworld");
  EXPECT_EQ(env->reset(), (Observation{3, 0}));
}

}  // namespace
}  // namespace splinerl::envs
