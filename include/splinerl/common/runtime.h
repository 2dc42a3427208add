// Process-wide set-up: allocator tuning and thread counts.
#pragma once

namespace splinerl {

// Raises glibc malloc's mmap and trim thresholds so that LibTorch's per-step temporaries
// are reused from the heap instead of being mapped and unmapped on every step
// (1.6-3.5x faster training steps measured on the project machine). Idempotent.
void configure_allocator();

// Sets LibTorch's intra-op thread count (no-op in builds without torch). n >= 1.
void set_threads(int n);

}  // namespace splinerl
