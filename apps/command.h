// Subcommands register themselves here; main.cpp builds the CLI from the list.
#pragma once

#include <unistd.h>

#include <CLI/CLI.hpp>
#include <climits>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

namespace splinerl::cli {

// Options shared by every subcommand (set in main.cpp before the subcommand runs).
struct GlobalOptions {
  int threads = 1;                 // LibTorch intra-op threads (--threads)
  bool reference_kernels = false;  // the plain reference instead of the fast layer (--reference-kernels)
};
GlobalOptions& global_options();

struct Command {
  std::string name;
  std::string description;
  // Adds options to `sub` and returns the action to run once parsing succeeded.
  // The action returns the process exit code.
  std::function<std::function<int()>(CLI::App& sub)> setup;
};

std::vector<Command>& commands();

// A check for whole-number options: "--episodes: must be >= 1, got 0" (CLI11's own
// PositiveNumber prints its range up to the largest double).
inline CLI::Validator at_least(long long lo) {
  return CLI::Validator(
      [lo](std::string& text) -> std::string {
        long long v = 0;
        size_t used = 0;
        try {
          v = std::stoll(text, &used);
        } catch (const std::out_of_range&) {
          // Beyond long long: fine when positive (the option's own type then decides).
          if (!text.empty() && text[0] != '-') return {};
          return "must be >= " + std::to_string(lo) + ", got " + text;
        } catch (const std::exception&) {
          used = 0;
        }
        if (used == 0 || used != text.size()) return "must be a whole number, got '" + text + "'";
        if (v < lo) return "must be >= " + std::to_string(lo) + ", got " + text;
        return {};
      },
      ">= " + std::to_string(lo));
}

// The path of the running splinerl executable (for commands that start training children).
inline std::string self_executable() {
  char buf[PATH_MAX];
  const ssize_t n = readlink("/proc/self/exe", buf, sizeof(buf) - 1);
  if (n <= 0) throw std::runtime_error("cannot find the splinerl executable (/proc/self/exe)");
  buf[n] = '\0';
  return buf;
}

struct RegisterCommand {
  explicit RegisterCommand(Command c) { commands().push_back(std::move(c)); }
};

}  // namespace splinerl::cli
