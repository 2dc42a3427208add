#include "splinerl/common/runtime.h"

#include <dlfcn.h>
#include <malloc.h>

#include <time.h>

#include <csignal>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <iostream>

namespace splinerl {

void configure_allocator() {
  // glibc caps M_MMAP_THRESHOLD at 32 MiB on 64-bit systems: allocations below it come
  // from the heap. Freed heap memory is not trimmed back to the OS until 1 GiB sits free.
  constexpr int kMmapThreshold = 32 * 1024 * 1024;
  constexpr int kTrimThreshold = 1 << 30;
  mallopt(M_MMAP_THRESHOLD, kMmapThreshold);
  mallopt(M_TRIM_THRESHOLD, kTrimThreshold);
}

std::string malloc_in_use() {
  // tcmalloc exports its entry points under tc_ names beside the malloc it replaces.
  return dlsym(RTLD_DEFAULT, "tc_malloc") ? "tcmalloc" : "glibc";
}

namespace {

CpuKernels g_kernels;

}  // namespace

std::string openblas_core_now() {
  using CoreName = char* (*)();
  auto name = reinterpret_cast<CoreName>(dlsym(RTLD_DEFAULT, "openblas_get_corename"));
  if (!name) return "none";
  const char* n = name();
  return n ? n : "unknown";
}

const CpuKernels& cpu_kernels() { return g_kernels; }

void pin_cpu_kernels(int argc, char** argv) {
  constexpr const char* kBlas = "Haswell";
  constexpr const char* kAten = "avx2";
  const char* native_env = std::getenv("SPLINERL_NATIVE_KERNELS");
  bool native = native_env && *native_env && std::strcmp(native_env, "0") != 0;
  for (int i = 1; i < argc && !native; ++i) native = std::strcmp(argv[i], "--native-kernels") == 0;
  const char* have_blas = std::getenv("OPENBLAS_CORETYPE");
  const char* have_aten = std::getenv("ATEN_CPU_CAPABILITY");
  // A child of a pinned splinerl (a sweep's run) inherits the pins; they are still ours.
  const char* ours = std::getenv("SPLINERL_PINNED_KERNELS");
  const bool blas_ours = ours && std::strstr(ours, "openblas");
  const bool aten_ours = ours && std::strstr(ours, "aten");
  if (native) {
    setenv("SPLINERL_NATIVE_KERNELS", "1", 1);  // children too
    g_kernels.mode = "native";
    g_kernels.note = "native kernels asked for (--native-kernels or SPLINERL_NATIVE_KERNELS=1)";
  } else {
    __builtin_cpu_init();
    if (!__builtin_cpu_supports("avx2") || !__builtin_cpu_supports("fma")) {
      g_kernels.mode = "native";
      g_kernels.note = "this CPU lacks AVX2 or FMA, which the pinned kernels need";
    } else {
      std::string set_by_env, pinned;
      if (have_aten && *have_aten && !aten_ours) {
        set_by_env += std::string("ATEN_CPU_CAPABILITY=") + have_aten;
      } else {
        setenv("ATEN_CPU_CAPABILITY", kAten, 1);
        pinned += "aten";
      }
      if (have_blas && *have_blas && !blas_ours) {
        set_by_env += std::string(set_by_env.empty() ? "" : ", ") + "OPENBLAS_CORETYPE=" + have_blas;
      } else {
        setenv("OPENBLAS_CORETYPE", kBlas, 1);
        pinned += pinned.empty() ? "openblas" : ",openblas";
        // OpenBLAS chose its core when it loaded; choose again, before any BLAS call.
        using Fn = void (*)();
        auto quit = reinterpret_cast<Fn>(dlsym(RTLD_DEFAULT, "gotoblas_dynamic_quit"));
        auto init = reinterpret_cast<Fn>(dlsym(RTLD_DEFAULT, "gotoblas_dynamic_init"));
        if (quit && init && openblas_core_now() != kBlas) {
          quit();
          init();
        }
      }
      if (!pinned.empty()) setenv("SPLINERL_PINNED_KERNELS", pinned.c_str(), 1);
      g_kernels.mode = set_by_env.empty() ? "pinned" : "environment";
      if (!set_by_env.empty()) g_kernels.note = "kept from the environment: " + set_by_env;
    }
  }
  const char* aten = std::getenv("ATEN_CPU_CAPABILITY");
  g_kernels.aten = aten && *aten ? aten : "native";
  g_kernels.openblas = openblas_core_now();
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
