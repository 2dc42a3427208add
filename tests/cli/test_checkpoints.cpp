// Damaged and foreign checkpoints (issue 20): truncated at random offsets, empty, random
// bytes, one flipped bit, another preset's, another agent's, one without the checksum
// trailer (an older version's), each refused by `train --resume` with a message naming the
// file and the problem, before anything in the run directory changes; the same for `eval`.
#include <gtest/gtest.h>

#include "cli/cli_run.h"
#include "splinerl/common/files.h"

#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

using splinerl::testing::Result;
using splinerl::testing::run;
using splinerl::testing::slurp;

fs::path temp(const std::string& name) { return splinerl::testing::fresh_dir("ckpt_" + name); }

void put(const fs::path& p, const std::string& bytes) {
  std::ofstream(p, std::ios::binary | std::ios::trunc) << bytes;
}

// Every file of a run directory with its bytes (the lock file aside).
std::map<std::string, std::string> files_of(const fs::path& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.is_regular_file() && e.path().filename() != ".lock") out[fs::relative(e.path(), dir).string()] = slurp(e.path());
  }
  return out;
}

const std::string kPresets = std::string(SPLINERL_SOURCE_DIR) + "/configs/";

}  // namespace

TEST(Checkpoints, DamagedOrForeignCheckpointsAreRefusedAndTheRunIsUntouched) {
  const fs::path base = temp("base");
  const std::string short_run = " --episodes 6 --set agent.learning_starts=32 --set run.checkpoint_interval=3 --quiet";
  Result r = run("train --config " + kPresets + "cartpole/qr.toml" + short_run + " --out " + base.string());
  ASSERT_EQ(r.code, 0) << r.output;
  const fs::path other_preset = temp("spl");
  r = run("train --config " + kPresets + "cartpole/spl.toml" + short_run + " --out " + other_preset.string());
  ASSERT_EQ(r.code, 0) << r.output;
  const fs::path other_agent = temp("ddpg");
  r = run("train --config " + kPresets + "ddpg/qr.toml --set run.env=PointReach --steps 300 "
          "--set agent.learning_starts=100 --set agent.random_steps=100 --set agent.replay_capacity=1000 "
          "--set run.checkpoint_interval=100 --quiet --out " + other_agent.string());
  ASSERT_EQ(r.code, 0) << r.output;
  // The same run's checkpoint resumes (the check refuses nothing that is fine).
  {
    const fs::path ok = temp("ok");
    fs::copy(base, ok, fs::copy_options::recursive);
    r = run("train --resume --episodes 7 --quiet --out " + ok.string());
    EXPECT_EQ(r.code, 0) << r.output;
    fs::remove_all(ok);
  }

  const std::string good = slurp(base / "checkpoints" / "latest.pt");
  ASSERT_GT(good.size(), 1000u);
  const unsigned seed = std::random_device{}();
  std::mt19937 rng(seed);
  SCOPED_TRACE("damage seed " + std::to_string(seed) + " (replay with it)");
  struct Case {
    std::string what, bytes, expect;
  };
  std::vector<Case> cases;
  for (int i = 0; i < 4; ++i) {
    const size_t at = std::uniform_int_distribution<size_t>(1, good.size() - 1)(rng);
    cases.push_back({"truncated at " + std::to_string(at), good.substr(0, at), ""});
  }
  cases.push_back({"empty", "", "is empty (0 bytes)"});
  std::string noise(good.size(), '\0');
  for (char& c : noise) c = static_cast<char>(rng());
  cases.push_back({"random bytes", noise, "has no checksum trailer"});
  for (int i = 0; i < 3; ++i) {
    std::string flipped = good;
    const size_t at = std::uniform_int_distribution<size_t>(0, good.size() - 1)(rng);
    flipped[at] = static_cast<char>(flipped[at] ^ (1 << (rng() % 8)));
    cases.push_back({"bit flipped at byte " + std::to_string(at), flipped, ""});
  }
  cases.push_back({"without its trailer (an older version's)", good.substr(0, good.size() - 24),
                   "has no checksum trailer"});
  {
    // Damaged inside its archive, with a checksum that matches (as if written so by a
    // writer other than splinerl): fuzz_checkpoint's first find, kept in its corpus (its
    // first byte picks the fuzz target's run; the trailer is added here). LibTorch's reader
    // raises TorchScript's own error, whose text starts with a newline; the refusal must
    // still name the file and say what.
    std::string archive =
        slurp(std::string(SPLINERL_SOURCE_DIR) + "/tests/fuzz/corpus/checkpoint/regression-torchscript-error-unnamed").substr(1);
    cases.push_back({"damaged inside, with a valid checksum",
                     archive + splinerl::checkpoint_trailer(archive.size(), splinerl::hash_bytes(archive.data(), archive.size())),
                     "is unreadable: Unknown type name"});
  }
  cases.push_back({"another preset's", slurp(other_preset / "checkpoints" / "latest.pt"),
                   "belongs to a run with another configuration: it has"});
  cases.push_back({"another agent's", slurp(other_agent / "checkpoints" / "latest.pt"),
                   "belongs to a run with another configuration: it has"});

  for (const auto& c : cases) {
    SCOPED_TRACE(c.what);
    const fs::path d = temp("case");
    fs::copy(base, d, fs::copy_options::recursive);
    put(d / "checkpoints" / "latest.pt", c.bytes);
    const auto before = files_of(d);
    r = run("train --resume --episodes 9 --quiet --out " + d.string());
    EXPECT_EQ(r.code, 1) << r.output;
    EXPECT_NE(r.output.find("checkpoint " + (d / "checkpoints" / "latest.pt").string()), std::string::npos)
        << "names the file: " << r.output;
    if (!c.expect.empty()) {
      EXPECT_NE(r.output.find(c.expect), std::string::npos) << r.output;
    } else {
      // Truncated or flipped: the trailer is gone, or its length or hash does not match.
      EXPECT_TRUE(r.output.find("has no checksum trailer") != std::string::npos ||
                  r.output.find("is damaged") != std::string::npos)
          << r.output;
    }
    EXPECT_EQ(files_of(d), before) << "the run directory changed";
    if (c.what == "empty" || c.what.rfind("bit flipped", 0) == 0 || c.what == "another agent's" ||
        c.what.rfind("damaged inside", 0) == 0) {
      const Result e = run("eval --run " + d.string() + " --episodes 1");  // eval reads it the same way
      EXPECT_EQ(e.code, 1) << e.output;
      EXPECT_NE(e.output.find("checkpoint " + (d / "checkpoints" / "latest.pt").string()), std::string::npos)
          << e.output;
    }
    fs::remove_all(d);
  }
  for (const auto& d : {base, other_preset, other_agent}) fs::remove_all(d);
}
