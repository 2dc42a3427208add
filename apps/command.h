// Subcommands register themselves here; main.cpp builds the CLI from the list.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <string>
#include <vector>

namespace splinerl::cli {

// Options shared by every subcommand (set in main.cpp before the subcommand runs).
struct GlobalOptions {
  int threads = 1;  // LibTorch intra-op threads (--threads)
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

struct RegisterCommand {
  explicit RegisterCommand(Command c) { commands().push_back(std::move(c)); }
};

}  // namespace splinerl::cli
