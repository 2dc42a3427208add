// splinerl command-line entry point: allocator and thread set-up, then the subcommand.
#include <malloc.h>

#include <algorithm>
#include <cstdio>
#include <exception>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include <c10/util/Exception.h>

#include "command.h"
#include "splinerl/common/kernels.h"
#include "splinerl/common/runtime.h"
#include "splinerl/common/strings.h"

namespace splinerl::cli {
GlobalOptions& global_options() {
  static GlobalOptions g;
  return g;
}
std::vector<Command>& commands() {
  static std::vector<Command> c;
  return c;
}
}  // namespace splinerl::cli

int main(int argc, char** argv) {
  // Before anything computes: the same CPU kernels on every x86-64 machine (runtime.h).
  splinerl::pin_cpu_kernels(argc, argv);
  // LibTorch's per-step temporaries would otherwise be mmapped and unmapped every step.
  splinerl::configure_allocator();

  CLI::App app{"splinerl: distributional reinforcement learning with monotonic splines"};
  app.require_subcommand(1);
  auto& g = splinerl::cli::global_options();
  app.add_option("--threads", g.threads, "LibTorch intra-op threads")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  bool native_kernels = false;  // read by pin_cpu_kernels() before parsing; declared here for --help
  app.add_flag("--native-kernels", native_kernels,
               "Use the CPU's own OpenBLAS/ATen kernels instead of the pinned AVX2 ones (faster on some "
               "machines; the bytes of a run then depend on the CPU). Same as SPLINERL_NATIVE_KERNELS=1");
  app.add_flag("--reference-kernels", g.reference_kernels,
               "Compute with the plain reference implementation (LibTorch operations, autograd) instead of the "
               "fast layer; a new run records it as run.kernels = \"reference\"");
  app.fallthrough();

  std::function<int()> action;
  auto& cmds = splinerl::cli::commands();
  std::sort(cmds.begin(), cmds.end(), [](const auto& a, const auto& b) { return a.name < b.name; });
  for (auto& c : cmds) {
    CLI::App* sub = app.add_subcommand(c.name, c.description);
    auto run = std::make_shared<std::function<int()>>(c.setup(*sub));
    sub->callback([&action, run] { action = *run; });
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::RequiredError& e) {
    // CLI11 reads a mistyped command as a missing one; name the word it did not know.
    for (int i = 1; i < argc; ++i) {
      const std::string word = argv[i];
      if (word.empty() || word[0] == '-') {
        if (word == "--threads") ++i;  // its value
        continue;
      }
      std::vector<std::string> known;
      for (const auto& c : cmds) known.push_back(c.name);
      // A known command: the missing piece is one of its own required options.
      if (std::find(known.begin(), known.end(), word) != known.end()) break;
      std::cerr << "splinerl: error: unknown command '" << word << "' (commands: " << splinerl::join(known, ", ")
                << "; see splinerl --help)\n";
      return 2;
    }
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  splinerl::set_threads(g.threads);
  if (g.reference_kernels) splinerl::use_kernels(splinerl::Kernels::Reference);
  try {
    return action ? action() : 0;
  } catch (const c10::Error& e) {
    // LibTorch's own errors carry a C++ backtrace in what(); the message alone is enough.
    std::cerr << "splinerl: error: " << e.what_without_backtrace() << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "splinerl: error: " << e.what() << "\n";
    return 1;
  }
}
