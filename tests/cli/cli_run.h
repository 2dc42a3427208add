// Helpers shared by the end-to-end tests: run the built splinerl binary, read a file.
#pragma once

#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace splinerl::testing {

struct Result {
  int code;            // exit status
  std::string output;  // stdout and stderr together
};

// Runs `splinerl --threads 1 ARGS` (the binary this build made) and captures its output.
inline Result run(const std::string& args) {
  const std::string cmd = std::string(SPLINERL_BINARY) + " --threads 1 " + args + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return {-1, "popen failed"};
  std::string out;
  char buf[4096];
  while (size_t n = fread(buf, 1, sizeof buf, p)) out.append(buf, n);
  const int status = pclose(p);
  return {WEXITSTATUS(status), out};
}

inline std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace splinerl::testing
