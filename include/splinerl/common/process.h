// Child processes the experiments wait for (plot scripts).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace splinerl {

// Runs `binary args...` to its end and returns its exit status, or 128 + the signal that
// ended it. Its stdout and stderr are appended to `log` when one is given, else shared with
// ours. The child stays in our process group, so a Ctrl-C reaches it too. Raises
// std::runtime_error naming `binary` when it cannot be started.
int run_process(const std::string& binary, const std::vector<std::string>& args,
                const std::filesystem::path& log = {});

}  // namespace splinerl
