// Process-wide set-up: allocator tuning, thread counts, and a graceful stop on signals.
#pragma once

#include <atomic>

namespace splinerl {

// Raises glibc malloc's mmap and trim thresholds so that LibTorch's per-step temporaries
// are reused from the heap instead of being mapped and unmapped on every step
// (1.6-3.5x faster training steps measured on the project machine). Idempotent.
void configure_allocator();

// Sets LibTorch's intra-op thread count (no-op in builds without torch). n >= 1.
void set_threads(int n);

// Graceful stop. After install_stop_handlers(), the first SIGINT or SIGTERM is only
// recorded: stop_flag() holds its number (0 until then), and long loops that watch it
// (train, study) finish what they are doing, save, and return. A second signal more than
// kStopGraceSeconds after the first gets its default action (the process ends at once);
// one sooner is taken for the same request (a Ctrl-C that reached a whole process group
// and the SIGTERM a parent forwards). The handlers do not restart interrupted system
// calls, so a blocking waitpid() returns EINTR and its caller can look at the flag.
constexpr double kStopGraceSeconds = 2.0;
void install_stop_handlers();
const std::atomic<int>& stop_flag();

}  // namespace splinerl
