// Learning test (label `slow`, not in the default suite; run with
// `ctest --test-dir build -L slow` or ./build/tests/test_slow):
// SPL-DQN with the stochastic CartPole preset reaches a running score (Eq. 19) within a
// small budget of episodes, judged on the median over five seeds.
//
// How the threshold was picked: docs/results/learning-test.md records the running scores
// of seeds 0-4 at this budget, measured with the committed preset (a target copy every
// 1,000 updates since 1404019). The threshold sits well below the median we saw (86.4) and
// well above random play's running score at this budget (about 21), so the test fails on a
// real regression (an agent that does not learn) rather than on noise. About 2 minutes.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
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

// The stdout of `splinerl ARGS` (the binary this build made).
std::string output_of(const std::string& args) {
  const std::string cmd = std::string(SPLINERL_BINARY) + " --threads 1 " + args + " 2>/dev/null";
  std::string out;
  if (FILE* p = popen(cmd.c_str(), "r")) {
    std::array<char, 4096> buf;
    while (size_t n = fread(buf.data(), 1, buf.size(), p)) out.append(buf.data(), n);
    pclose(p);
  }
  return out;
}

nlohmann::json summary(const fs::path& dir) {
  std::ifstream in(dir / "summary.json");
  std::stringstream ss;
  ss << in.rdbuf();
  return nlohmann::json::parse(ss.str());
}

double final_running_score(const fs::path& dir) { return summary(dir).at("final_running_score").get<double>(); }

constexpr int kEpisodes = 300;
constexpr int kSeeds = 5;
// Measured at 1404019: median 86.4 (seeds 0-4: 86.4, 109.8, 97.2, 16.6, 57.1; seed 3 has
// not learned yet at 300 episodes and ends the 800 at 138.5). Random play scores about 21
// at this budget (22-step episodes, Eq. 19 from 0 over 300 episodes). Before 1404019 (a
// copy every 100 updates) the median was 178.9 and the threshold 100.
constexpr double kThreshold = 50.0;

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

// The value watch's learning test (docs/results/cartpole-spl-divergence/): SPL, SPL1 and QR
// with their CartPole presets, 800 episodes (Table 2) on seeds 0-2. Every run's critic,
// asked at 5 start states (`splinerl values`), predicts values within 1.5 x the bound
// 1 / (1 - 0.99) = 100 that CartPole's rewards put on every value, and the median final
// running score of each preset reaches kFinalThreshold; no value seen during training
// (summary.json's max_q_absmax, the largest |value| of any update's batch) exceeds twice the
// bound. Measured at 1404019 (docs/results/cartpole-spl-divergence/, the fixed-* runs):
// largest values during training SPL 57/143/85, SPL1 85/98/114, QR 78/63/93 (seeds 0/1/2),
// start-state values 52-67 (SPL); final running scores SPL 101/170/152, SPL1 203/205/220,
// QR 257/193/346. kFinalThreshold is two thirds of SPL's median, five times random play's
// 21. With the presets as they were (a target copy every 100 updates) SPL's and SPL1's
// values reached 1e3-8e9 on every seed and QR's start-state values 109-174. About 10
// minutes on the 2-core machine.
constexpr int kFullEpisodes = 800;
constexpr double kValueBound = 1.5 * 100.0;
constexpr double kFinalThreshold = 100.0;

TEST(Learning, CartPoleValuesStayWithinTheBound) {
  const fs::path root = fs::temp_directory_path() / ("splinerl_test_values_" + std::to_string(getpid()));
  fs::remove_all(root);
  for (const std::string preset : {"spl", "spl1", "qr"}) {
    std::vector<double> scores;
    for (int seed = 0; seed < 3; ++seed) {
      const fs::path d = root / (preset + "-seed" + std::to_string(seed));
      ASSERT_EQ(run(std::string("train --config ") + SPLINERL_SOURCE_DIR + "/configs/cartpole/" + preset +
                    ".toml --quiet --episodes " + std::to_string(kFullEpisodes) + " --seed " + std::to_string(seed) +
                    " --out " + d.string()),
                0);
      scores.push_back(final_running_score(d));
      const double seen = summary(d).at("max_q_absmax").get<double>();
      EXPECT_LE(seen, 2.0 * 100.0) << preset << " seed " << seed << ": largest |value| during training";
      const nlohmann::json v = nlohmann::json::parse(output_of("values --json --states 5 --run " + d.string()));
      const double lo = v.at("min").get<double>(), hi = v.at("max").get<double>();
      std::printf("%s seed %d: final running score %.1f, values at start states %.2f to %.2f\n", preset.c_str(), seed,
                  scores.back(), lo, hi);
      EXPECT_LE(hi, kValueBound) << preset << " seed " << seed;
      EXPECT_GE(lo, -0.5 * kValueBound) << preset << " seed " << seed;
    }
    std::sort(scores.begin(), scores.end());
    EXPECT_GE(scores[1], kFinalThreshold) << preset << ": median final running score over 3 seeds";
  }
  fs::remove_all(root);
}
