#include "splinerl/common/runtime.h"

#include <malloc.h>

namespace splinerl {

void configure_allocator() {
  // glibc caps M_MMAP_THRESHOLD at 32 MiB on 64-bit systems: allocations below it come
  // from the heap. Freed heap memory is not trimmed back to the OS until 1 GiB sits free.
  constexpr int kMmapThreshold = 32 * 1024 * 1024;
  constexpr int kTrimThreshold = 1 << 30;
  mallopt(M_MMAP_THRESHOLD, kMmapThreshold);
  mallopt(M_TRIM_THRESHOLD, kTrimThreshold);
}

}  // namespace splinerl
