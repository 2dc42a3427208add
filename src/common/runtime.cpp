#include "splinerl/common/runtime.h"

#include <malloc.h>

#include <time.h>

#include <csignal>
#include <cstdint>

namespace splinerl {

void configure_allocator() {
  // glibc caps M_MMAP_THRESHOLD at 32 MiB on 64-bit systems: allocations below it come
  // from the heap. Freed heap memory is not trimmed back to the OS until 1 GiB sits free.
  constexpr int kMmapThreshold = 32 * 1024 * 1024;
  constexpr int kTrimThreshold = 1 << 30;
  mallopt(M_MMAP_THRESHOLD, kMmapThreshold);
  mallopt(M_TRIM_THRESHOLD, kTrimThreshold);
}

namespace {

std::atomic<int> g_stop{0};
std::atomic<int64_t> g_first_ns{0};  // CLOCK_MONOTONIC time of the first signal
static_assert(std::atomic<int>::is_always_lock_free && std::atomic<int64_t>::is_always_lock_free,
              "the stop flag is set in a signal handler");

int64_t monotonic_ns() {
  timespec t{};
  clock_gettime(CLOCK_MONOTONIC, &t);  // async-signal-safe
  return static_cast<int64_t>(t.tv_sec) * 1000000000 + t.tv_nsec;
}

extern "C" void on_stop_signal(int sig) {
  const int64_t now = monotonic_ns();
  int none = 0;
  if (g_stop.compare_exchange_strong(none, sig)) {
    g_first_ns.store(now);
    return;
  }
  if (static_cast<double>(now - g_first_ns.load()) < kStopGraceSeconds * 1e9) return;  // the same request
  // Asked again: stop now. signal() and raise() are async-signal-safe.
  std::signal(sig, SIG_DFL);
  std::raise(sig);
}

}  // namespace

void install_stop_handlers() {
  struct sigaction sa {};
  sa.sa_handler = on_stop_signal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = 0;  // no SA_RESTART: a blocking wait returns EINTR
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

const std::atomic<int>& stop_flag() { return g_stop; }

}  // namespace splinerl
