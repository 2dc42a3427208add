// Process-wide set-up: allocator tuning, thread counts, and a graceful stop on signals.
#pragma once

#include <atomic>
#include <string>

namespace splinerl {

// Raises glibc malloc's mmap and trim thresholds so that LibTorch's per-step temporaries
// are reused from the heap instead of being mapped and unmapped on every step
// (1.6-3.5x faster training steps measured on the project machine). Idempotent.
void configure_allocator();
// "tcmalloc" when the process's malloc is tcmalloc's (the CLI and the benchmarks link it:
// cmake/Tcmalloc.cmake), "glibc" otherwise. configure_allocator's thresholds matter only
// for glibc's; tcmalloc keeps freed memory in its own caches.
std::string malloc_in_use();

// CPU kernels. OpenBLAS and LibTorch (ATen) choose their matrix and vector kernels for the
// CPU at run time, so one seed gives other bytes on another CPU family (an Intel AVX-512
// Xeon gets OpenBLAS's SkylakeX and ATen's AVX-512 kernels where an AMD EPYC gets Haswell
// and AVX2). pin_cpu_kernels(), called first in main, pins both to the AVX2+FMA kernels
// (OPENBLAS_CORETYPE=Haswell, ATEN_CPU_CAPABILITY=avx2), which every x86-64 CPU with AVX2
// and FMA runs, unless
//   - the environment sets OPENBLAS_CORETYPE or ATEN_CPU_CAPABILITY: its value is kept (a
//     machine may set one on purpose, to avoid kernels that are faulty on its processor),
//     and the other is still pinned;
//   - the user opts out: SPLINERL_NATIVE_KERNELS=1 in the environment, or --native-kernels;
//   - the CPU lacks AVX2 or FMA (the pinned kernels could not run): native, with a note.
// OpenBLAS reads its variable when it loads, before main: its core is chosen again in the
// process through OpenBLAS's dynamic-architecture entry points (gotoblas_dynamic_quit and
// _init, found with dlsym), before any BLAS call. ATen reads its variable at its first
// dispatch, after main starts. The choice is exported to child processes (sweeps, studies).
struct CpuKernels {
  std::string openblas = "unknown";  // OpenBLAS's core in use (openblas_get_corename), "none" without OpenBLAS
  std::string aten = "native";       // ATEN_CPU_CAPABILITY as set for this process
  std::string mode = "native";       // pinned | environment | native
  std::string note;                  // what the environment set, or why native
};
void pin_cpu_kernels(int argc, char** argv);
const CpuKernels& cpu_kernels();
// The OpenBLAS core in use now, asked of OpenBLAS itself.
std::string openblas_core_now();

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
