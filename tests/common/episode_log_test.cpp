// Reading episodes.csv back: the windows of a learning curve, the early-episode count, the
// last loss, older logs without the loss columns, and bad lines named by file and line.
#include "splinerl/common/episode_log.h"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <string>

namespace splinerl {
namespace {

const std::string kHeader =
    "episode,steps,return,running_score,epsilon,total_steps,updates,loss,grad_norm,max_grad_norm\n";

// Five episodes with a time limit of 200: the first two hit it before any update, the
// third has no update either, then two episodes with updates.
const std::string kLog = kHeader +
                         "1,200,-200,-2,0.3,200,0,0,0,0\n"
                         "2,200,-200,-3.98,0.3,400,0,0,0,0\n"
                         "3,50,-50,-4.4,0.3,450,0,0,0,0\n"
                         "4,20,-20,-4.5,0.3,470,10,3.5,7,9\n"
                         "5,16,-16,-4.6,0.3,486,26,2.5,6,8\n";

TEST(EpisodeLog, WindowsAverageTheirEpisodes) {
  const EpisodeLogSummary s = summarize_episode_log(kLog, "episodes.csv", 2, 200, 100);
  EXPECT_EQ(s.episodes, 5);
  ASSERT_EQ(s.windows.size(), 3u);  // 2 + 2 + 1
  const EpisodeWindow& a = s.windows[0];
  EXPECT_EQ(a.first_episode, 1);
  EXPECT_EQ(a.last_episode, 2);
  EXPECT_EQ(a.episodes, 2);
  EXPECT_DOUBLE_EQ(a.mean_return, -200.0);
  EXPECT_DOUBLE_EQ(a.before_limit, 0.0);
  EXPECT_TRUE(std::isnan(a.mean_loss)) << "no update in the window";
  const EpisodeWindow& b = s.windows[1];
  EXPECT_EQ(b.first_episode, 3);
  EXPECT_EQ(b.last_episode, 4);
  EXPECT_DOUBLE_EQ(b.mean_return, -35.0);
  EXPECT_DOUBLE_EQ(b.mean_steps, 35.0);
  EXPECT_DOUBLE_EQ(b.before_limit, 1.0);
  EXPECT_DOUBLE_EQ(b.mean_loss, 3.5) << "only episode 4 had updates";
  const EpisodeWindow& c = s.windows[2];
  EXPECT_EQ(c.first_episode, 5);
  EXPECT_EQ(c.last_episode, 5);
  EXPECT_EQ(c.episodes, 1);
  EXPECT_DOUBLE_EQ(c.mean_return, -16.0);
  EXPECT_DOUBLE_EQ(c.mean_loss, 2.5);
  EXPECT_DOUBLE_EQ(s.final_loss, 2.5);
  EXPECT_DOUBLE_EQ(s.final_grad_norm, 6.0);
}

TEST(EpisodeLog, CountsTheEarlyEpisodesBeforeTheLimit) {
  const EpisodeLogSummary three = summarize_episode_log(kLog, "episodes.csv", 10, 200, 3);
  EXPECT_EQ(three.early_episodes, 3);
  EXPECT_EQ(three.early_before_limit, 1);  // episode 3 only
  ASSERT_EQ(three.windows.size(), 1u);
  EXPECT_EQ(three.windows[0].episodes, 5);
  EXPECT_DOUBLE_EQ(three.windows[0].mean_loss, 3.0);  // (3.5 + 2.5) / 2
  // A lower limit: episode 3's 50 steps reach it too.
  const EpisodeLogSummary all = summarize_episode_log(kLog, "episodes.csv", 1, 50, 100);
  EXPECT_EQ(all.early_episodes, 5);
  EXPECT_EQ(all.early_before_limit, 2);
  EXPECT_EQ(all.windows.size(), 5u);
}

TEST(EpisodeLog, OlderLogsWithoutLossColumns) {
  const std::string old = "episode,steps,return,running_score\n1,200,-200,-2\n2,30,-30,-2.27\n";
  const EpisodeLogSummary s = summarize_episode_log(old, "old.csv", 5, 200, 100);
  ASSERT_EQ(s.windows.size(), 1u);
  EXPECT_DOUBLE_EQ(s.windows[0].mean_return, -115.0);
  EXPECT_TRUE(std::isnan(s.windows[0].mean_loss));
  EXPECT_EQ(s.final_loss, 0.0);
}

TEST(EpisodeLog, BadInputNamesTheFileLineAndColumn) {
  try {
    summarize_episode_log(kHeader + "1,200,-200,-2,0.3,200,0,0,0,0\n2,2x0,-200,-3,0.3,400,0,0,0,0\n", "run/episodes.csv",
                          1, 200, 100);
    FAIL() << "a bad number was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "run/episodes.csv, line 3: steps is '2x0', not a number");
  }
  try {
    summarize_episode_log(kHeader + "1,200\n", "run/episodes.csv", 1, 200, 100);
    FAIL() << "a short line was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("line 2: 2 column(s)"), std::string::npos) << e.what();
  }
  EXPECT_THROW(summarize_episode_log(kLog, "episodes.csv", 0, 200, 100), std::invalid_argument);
}

}  // namespace
}  // namespace splinerl
