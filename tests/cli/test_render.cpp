// `splinerl render` end to end (OSMesa and ffmpeg, from scripts/install-deps.sh): a random
// policy on a named task, and a trained run's evaluation policy on the run's own task.
#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <string>

#include "cli/cli_run.h"

namespace fs = std::filesystem;

namespace {

using splinerl::testing::Result;
using splinerl::testing::run;

fs::path fresh_dir(const std::string& name) {
  fs::path d = fs::temp_directory_path() / ("splinerl_test_render_" + name + "_" + std::to_string(getpid()));
  fs::remove_all(d);
  return d;
}

// The frame count render reports on stderr ("wrote N frames").
int frames_of(const std::string& output) {
  const auto at = output.find("wrote ");
  return at == std::string::npos ? -1 : std::stoi(output.substr(at + 6));
}

}  // namespace

// A DDPG run on InvertedPendulumBullet renders its policy on its own task: a video is
// written with one frame per step plus the first. Asking for another task, for a best
// checkpoint the run does not have, or rendering a non-MuJoCo run, is refused with the
// reason. (That the frames show the policy's actions is not checked here; the policy is
// the agent's act(Evaluate), the same call `eval` uses.)
TEST(Render, TrainedRunsPolicyOnItsOwnTask) {
  const fs::path d = fresh_dir("run"), video = fresh_dir("video").concat(".mp4"),
                 random = fresh_dir("random").concat(".mp4");
  const std::string train = std::string("train --quiet --config ") + SPLINERL_SOURCE_DIR +
                            "/configs/ddpg/qr.toml --set run.env=InvertedPendulumBullet --set run.steps=600"
                            " --set agent.learning_starts=200 --set agent.random_steps=200 --set agent.actor_hidden=[16]"
                            " --set agent.critic_hidden=[16] --set head.num_quantiles=4 --set run.eval_interval=0";
  ASSERT_EQ(run(train + " --out " + d.string()).code, 0);
  Result r = run("render --run " + d.string() + " --out " + video.string() + " --steps 60 --width 64 --height 48");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("the evaluation policy of " + d.string() + " (latest checkpoint"), std::string::npos) << r.output;
  const int frames = frames_of(r.output);
  EXPECT_GE(frames, 2) << r.output;
  EXPECT_LE(frames, 61) << r.output;
  ASSERT_TRUE(fs::exists(video));
  EXPECT_GT(fs::file_size(video), 0u);
  r = run("render --env InvertedPendulumBullet --out " + random.string() + " --steps 60 --width 64 --height 48");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_GE(frames_of(r.output), 2) << r.output;

  r = run("render --run " + d.string() + " --env Hopper --out " + video.string());
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("differs from the run's task InvertedPendulumBullet"), std::string::npos) << r.output;
  r = run("render --run " + d.string() + " --checkpoint best --out " + video.string());
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("run.eval_interval"), std::string::npos) << r.output;

  const fs::path cart = fresh_dir("cartpole");
  ASSERT_EQ(run(std::string("train --quiet --config ") + SPLINERL_SOURCE_DIR +
                "/configs/cartpole/qr.toml --episodes 2 --set agent.learning_starts=10 --out " + cart.string())
                .code,
            0);
  r = run("render --run " + cart.string() + " --out " + video.string());
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("'CartPole' is not a MuJoCo task"), std::string::npos) << r.output;
  for (const auto& p : {d, video, random, cart}) fs::remove_all(p);
}
