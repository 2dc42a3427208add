// Learning test (label `slow`, not in the default suite; run with
// `ctest --test-dir build -L slow` or ./build/tests/test_slow):
// SPL-DQN with the stochastic CartPole preset reaches a running score (Eq. 19) within a
// small budget of episodes, judged on the median over five seeds.
//
// How the threshold was picked: docs/results/learning-test.md records the final running
// scores of seeds 0-4 at this budget, measured with the committed preset. The threshold
// sits well below the median we saw (178.9) and near the worst single seed (104), so the
// test fails on a real regression (an agent that does not learn stays near the running
// score of random play, about 21 at this budget) rather than on noise. About 4 minutes.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

int run(const std::string& args) {
  const std::string cmd = std::string(SPLINERL_BINARY) + " --threads 1 " + args + " > /dev/null 2>&1";
  return WEXITSTATUS(std::system(cmd.c_str()));
}

double final_running_score(const fs::path& dir) {
  std::ifstream in(dir / "summary.json");
  std::stringstream ss;
  ss << in.rdbuf();
  return nlohmann::json::parse(ss.str()).at("final_running_score").get<double>();
}

constexpr int kEpisodes = 300;
constexpr int kSeeds = 5;
// Measured medians: 178.9 (seeds 0-4: 178.9, 177.9, 200.2, 104.0, 200.5). Random play
// scores about 21 at this budget (22-step episodes, Eq. 19 from 0 over 300 episodes).
constexpr double kThreshold = 100.0;

}  // namespace

TEST(Learning, SplDqnCartPoleMedianRunningScore) {
  const fs::path root = fs::temp_directory_path() / ("splinerl_test_learning_" + std::to_string(getpid()));
  fs::remove_all(root);
  std::vector<double> scores;
  for (int seed = 0; seed < kSeeds; ++seed) {
    const fs::path d = root / ("seed" + std::to_string(seed));
    ASSERT_EQ(run(std::string("train --config ") + SPLINERL_SOURCE_DIR + "/configs/cartpole/spl.toml --quiet --episodes " +
                  std::to_string(kEpisodes) + " --seed " + std::to_string(seed) + " --out " + d.string()),
              0);
    scores.push_back(final_running_score(d));
    std::printf("seed %d: final running score %.2f\n", seed, scores.back());
  }
  std::vector<double> sorted = scores;
  std::sort(sorted.begin(), sorted.end());
  const double median = sorted[kSeeds / 2];
  EXPECT_GE(median, kThreshold) << "median final running score over " << kSeeds << " seeds after " << kEpisodes
                                << " episodes";
  fs::remove_all(root);
}
