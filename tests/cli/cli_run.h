// Helpers shared by the end-to-end tests: run the built splinerl binary, read a file.
#pragma once

#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <functional>
#include <thread>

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

// Runs `splinerl --threads 1 ARGS` (the binary this build made) and captures its output;
// `env` (e.g. "A=1 B=2") is put before it in the environment.
inline Result run(const std::string& args, const std::string& env = "") {
  const std::string cmd = (env.empty() ? "" : "env " + env + " ") + std::string(SPLINERL_BINARY) + " --threads 1 " +
                          args + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return {-1, "popen failed"};
  std::string out;
  char buf[4096];
  while (size_t n = fread(buf, 1, sizeof buf, p)) out.append(buf, n);
  const int status = pclose(p);
  return {WEXITSTATUS(status), out};
}

// Starts `splinerl --threads 1 ARGS` without waiting, its output to `log`; returns its pid
// (the shell execs the binary, so signals sent to the pid reach splinerl itself).
inline pid_t start(const std::string& args, const std::filesystem::path& log) {
  const std::string cmd = "exec " + std::string(SPLINERL_BINARY) + " --threads 1 " + args + " > '" + log.string() +
                          "' 2>&1";
  const char* argv[] = {"/bin/sh", "-c", cmd.c_str(), nullptr};
  pid_t pid = -1;
  if (posix_spawn(&pid, "/bin/sh", nullptr, nullptr, const_cast<char**>(argv), environ) != 0) return -1;
  return pid;
}

// Waits for `pid`; its exit status, or 128 + the signal that killed it.
inline int wait_exit(pid_t pid) {
  int status = 0;
  while (waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) return -1;
  }
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

// Polls `ready` every 5 ms for up to `seconds`; whether it became true.
inline bool wait_until(const std::function<bool()>& ready, double seconds) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < end) {
    if (ready()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return ready();
}

// An empty path under the temp directory for one test's files, named after the test and
// this process (so that tests running side by side never share one); removed if present.
inline std::filesystem::path fresh_dir(const std::string& name) {
  const std::filesystem::path d =
      std::filesystem::temp_directory_path() / ("splinerl_test_" + name + "_" + std::to_string(getpid()));
  std::filesystem::remove_all(d);
  return d;
}

inline std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace splinerl::testing
