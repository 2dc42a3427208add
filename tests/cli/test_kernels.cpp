// CPU kernel pinning (README "Reproducibility"): a run reproduces a committed result byte
// for byte on any x86-64 CPU with AVX2 and FMA; the kernels a run used are recorded; the
// environment's choice is kept and said; --native-kernels opts out; a resume under other
// kernels warns.
#include <gtest/gtest.h>

#include "cli/cli_run.h"

#include <filesystem>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

namespace fs = std::filesystem;

namespace {

using splinerl::testing::Result;
using splinerl::testing::run;
using splinerl::testing::slurp;

fs::path fresh(const std::string& name) { return splinerl::testing::fresh_dir("kernels_" + name); }

// The first `lines` lines of `text`, each cut to its first `columns` cells.
std::string head(const std::string& text, size_t lines, size_t columns) {
  std::istringstream in(text);
  std::string out, line;
  for (size_t i = 0; i < lines && std::getline(in, line); ++i) {
    size_t at = 0;
    for (size_t c = 0; c < columns && at != std::string::npos; ++c) at = line.find(',', at + (c ? 1 : 0));
    out += line.substr(0, at) + "\n";
  }
  return out;
}

// The environment of each run here: none of the variables that choose kernels (this
// project's machines set OPENBLAS_CORETYPE=Haswell; the tests want splinerl's own choice).
const std::string kClean =
    "-u OPENBLAS_CORETYPE -u ATEN_CPU_CAPABILITY -u SPLINERL_PINNED_KERNELS -u SPLINERL_NATIVE_KERNELS";

nlohmann::json kernels_of(const fs::path& run_dir) {
  return nlohmann::json::parse(slurp(run_dir / "summary.json")).at("cpu_kernels");
}

bool cpu_has_avx2_fma() {
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
}

}  // namespace

// docs/results/gridworld/runs/spl/seed0 was trained on an AMD EPYC machine whose native
// kernels are the pinned ones; on an Intel AVX-512 machine the native kernels gave other
// bytes from the first update on. Its first 20 episodes (the 10 columns it has) must come
// out the same here, whatever this machine's CPU.
TEST(Kernels, ARunReproducesTheCommittedGridworldRunByteForByte) {
  if (!cpu_has_avx2_fma()) GTEST_SKIP() << "this CPU lacks AVX2 or FMA: the pinned kernels cannot run";
  const fs::path d = fresh("gridworld");
  const Result r = run("train --quiet --config " + std::string(SPLINERL_SOURCE_DIR) +
                       "/configs/gridworld/spl.toml --seed 0 --episodes 20 --out " + d.string(),
                       kClean);
  ASSERT_EQ(r.code, 0) << r.output;
  const std::string ref =
      slurp(fs::path(SPLINERL_SOURCE_DIR) / "docs/results/gridworld/runs/spl/seed0/episodes.csv");
  ASSERT_FALSE(ref.empty());
  EXPECT_EQ(head(slurp(d / "episodes.csv"), 21, 10), head(ref, 21, 10));
  const auto k = kernels_of(d);
  EXPECT_EQ(k.at("in_use"), "OpenBLAS Haswell, ATen avx2") << k.dump();
  EXPECT_EQ(k.at("mode"), "pinned") << k.dump();

  // OpenBLAS chooses its core as it loads, before main: where it chose another one (here
  // Sandybridge, through a variable splinerl takes for its own, as a CPU of another family
  // would choose SkylakeX), splinerl chooses again in the process, and the bytes are the
  // same.
  const fs::path again = fresh("gridworld_again");
  const Result r2 = run("train --quiet --config " + std::string(SPLINERL_SOURCE_DIR) +
                            "/configs/gridworld/spl.toml --seed 0 --episodes 20 --out " + again.string(),
                        kClean + " OPENBLAS_CORETYPE=Sandybridge SPLINERL_PINNED_KERNELS=openblas");
  ASSERT_EQ(r2.code, 0) << r2.output;
  EXPECT_EQ(kernels_of(again).at("in_use"), "OpenBLAS Haswell, ATen avx2");
  EXPECT_EQ(slurp(again / "episodes.csv"), slurp(d / "episodes.csv"));
  fs::remove_all(d);
  fs::remove_all(again);
}

TEST(Kernels, TheEnvironmentsChoiceIsKeptAndSaidAndNativeIsAnOptOut) {
  if (!cpu_has_avx2_fma()) GTEST_SKIP() << "this CPU lacks AVX2 or FMA";
  const std::string train = " train --quiet --config " + std::string(SPLINERL_SOURCE_DIR) +
                            "/configs/cartpole/qr.toml --episodes 2 --out ";
  const fs::path a = fresh("env");
  // Sandybridge: OpenBLAS's AVX kernels, which any AVX2 CPU also runs.
  Result r = run(train + a.string(), kClean + " OPENBLAS_CORETYPE=Sandybridge");
  ASSERT_EQ(r.code, 0) << r.output;
  auto k = kernels_of(a);
  EXPECT_EQ(k.at("mode"), "environment") << k.dump();
  EXPECT_EQ(k.at("in_use"), "OpenBLAS Sandybridge, ATen avx2") << "ATen is still pinned: " << k.dump();
  EXPECT_NE(k.at("note").get<std::string>().find("OPENBLAS_CORETYPE=Sandybridge"), std::string::npos) << k.dump();

  const fs::path b = fresh("native");
  r = run("--native-kernels" + train + b.string(), kClean);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(kernels_of(b).at("mode"), "native");
  const fs::path c = fresh("native_env");
  r = run(train + c.string(), kClean + " SPLINERL_NATIVE_KERNELS=1");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(kernels_of(c).at("mode"), "native");

  // A run checkpointed under other kernels and resumed under the pinned ones says so.
  const fs::path e = fresh("resume");
  r = run(train + e.string(), kClean + " ATEN_CPU_CAPABILITY=default");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(kernels_of(e).at("in_use"), "OpenBLAS Haswell, ATen default");
  r = run("train --resume --episodes 3 --quiet --out " + e.string(), kClean);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("was written with the CPU kernels OpenBLAS Haswell, ATen default; this process uses "
                          "OpenBLAS Haswell, ATen avx2"),
            std::string::npos)
      << r.output;
  for (const auto& d : {a, b, c, e}) fs::remove_all(d);
}

// The CLI runs with the malloc its build links (cmake/Tcmalloc.cmake: tcmalloc unless
// turned off or under a sanitizer), and summary.json says which. Fails if the link drops
// tcmalloc (a linker that leaves out unreferenced libraries) or the report is wrong.
TEST(Runtime, SummaryNamesTheMallocTheBinaryRunsWith) {
  const fs::path d = fresh("malloc");
  const Result r = run(" train --quiet --config " + std::string(SPLINERL_SOURCE_DIR) +
                       "/configs/cartpole/qr.toml --episodes 1 --out " + d.string());
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(nlohmann::json::parse(slurp(d / "summary.json")).at("malloc"), SPLINERL_MALLOC);
  fs::remove_all(d);
}
