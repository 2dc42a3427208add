// The kernels switch: see include/splinerl/common/kernels.h.
#include "splinerl/common/kernels.h"

#include <atomic>

namespace splinerl {
namespace {

#ifdef SPLINERL_FAST_KERNELS
constexpr bool kBuilt = true;
#else
constexpr bool kBuilt = false;
#endif

std::atomic<Kernels>& choice() {
  static std::atomic<Kernels> k{kBuilt ? Kernels::Fast : Kernels::Reference};
  return k;
}

}  // namespace

Kernels kernels() { return choice().load(std::memory_order_relaxed); }

void use_kernels(Kernels k) { choice().store(kBuilt ? k : Kernels::Reference, std::memory_order_relaxed); }

bool fast_kernels_built() { return kBuilt; }

std::string fast_kernels_note() {
#ifdef SPLINERL_FAST_KERNELS
  return "";
#elif defined(SPLINERL_FAST_KERNELS_NOTE)
  return SPLINERL_FAST_KERNELS_NOTE;
#else
  return "the fast layer is not built";
#endif
}

const char* kernels_name(Kernels k) { return k == Kernels::Fast ? "fast" : "reference"; }

}  // namespace splinerl
