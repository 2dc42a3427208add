// Which implementation computes. Every computation has one plain implementation in LibTorch
// operations, with autograd for its backward: the reference, written for reading, what a
// newcomer edits. The fast layer (src/fast/) replaces pieces of it behind this one switch:
// loops that give LibTorch 1.13's bits with fewer operations, fused autograd nodes, the
// spline's kernel, the optimizers over flat buffers, a population's batched updates. Each
// fast piece is tested against the plain one it replaces (bit for bit where it says so).
//   run.kernels = "fast" | "reference" (the config), --reference-kernels (the CLI)
// The fast layer is built only against the LibTorch it was written for (CMake checks the
// version); elsewhere every run computes with the reference, and says so.
#pragma once

#include <string>

namespace splinerl {

enum class Kernels { Fast, Reference };

// The process-wide choice: Fast by default where the fast layer is built, else Reference.
Kernels kernels();
inline bool fast_kernels() { return kernels() == Kernels::Fast; }
// Chooses for the whole process (set it before computing: a module built under one choice
// may keep state of that choice, as the fast optimizers do). Asking for Fast where the fast
// layer is not built keeps Reference; fast_kernels_note() then says why.
void use_kernels(Kernels k);
bool fast_kernels_built();
// Why the fast layer is not built (the LibTorch version), or empty.
std::string fast_kernels_note();
const char* kernels_name(Kernels k);  // "fast", "reference"

// For tests: the choice for the scope's life.
class KernelsScope {
 public:
  explicit KernelsScope(Kernels k) : saved_(kernels()) { use_kernels(k); }
  ~KernelsScope() { use_kernels(saved_); }
  KernelsScope(const KernelsScope&) = delete;
  KernelsScope& operator=(const KernelsScope&) = delete;

 private:
  Kernels saved_;
};

}  // namespace splinerl
