// write_prefix_atomic (common/files.h): how `train --resume` cuts episodes.csv back to the
// rows its checkpoint covers, in constant memory.
#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "splinerl/common/files.h"

namespace fs = std::filesystem;

namespace {

fs::path fresh(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("splinerl_files_test_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

std::string contents(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

void put(const fs::path& p, const std::string& text) { std::ofstream(p, std::ios::binary) << text; }

}  // namespace

TEST(WritePrefixAtomic, KeepsThePrefixAndAppends) {
  const fs::path d = fresh("prefix");
  const fs::path f = d / "log.csv";
  put(f, "a,b\n1,2\n3,4\n5,");
  splinerl::write_prefix_atomic(f, 8);
  EXPECT_EQ(contents(f), "a,b\n1,2\n");
  splinerl::write_prefix_atomic(f, 7, "\n");
  EXPECT_EQ(contents(f), "a,b\n1,2\n");
  splinerl::write_prefix_atomic(f, 0, "x");
  EXPECT_EQ(contents(f), "x");
  EXPECT_FALSE(fs::exists(d / "log.csv.tmp"));
  fs::remove_all(d);
}

TEST(WritePrefixAtomic, LongerThanTheBufferIsCopiedWhole) {
  const fs::path d = fresh("long");
  const fs::path f = d / "log.csv";
  std::string text;
  for (int i = 0; text.size() < (size_t(3) << 20) + 12345; ++i) text += std::to_string(i) + ",row\n";
  put(f, text);
  splinerl::write_prefix_atomic(f, text.size() - 7);
  EXPECT_EQ(contents(f), text.substr(0, text.size() - 7));
  fs::remove_all(d);
}

TEST(WritePrefixAtomic, ShorterFileIsRefusedAndKept) {
  const fs::path d = fresh("short");
  const fs::path f = d / "log.csv";
  put(f, "a,b\n1,2\n");
  try {
    splinerl::write_prefix_atomic(f, 100);
    FAIL() << "a prefix longer than the file was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(f.string()), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("shorter than 100 bytes"), std::string::npos) << e.what();
  }
  EXPECT_EQ(contents(f), "a,b\n1,2\n");
  EXPECT_FALSE(fs::exists(d / "log.csv.tmp"));
  EXPECT_THROW(splinerl::write_prefix_atomic(d / "missing.csv", 1), std::runtime_error);
  fs::remove_all(d);
}
