// Whether n floats hold a NaN (issue 19's loops: where one appears, the ATen operation the
// loop follows is run instead, since which NaN a sum keeps, sign and payload, depends on
// the operands' order in the machine code).
#pragma once

#include <cstdint>

namespace splinerl {

inline bool has_nan(const float* p, int64_t n) {
  bool nan = false;
  for (int64_t i = 0; i < n; ++i) nan |= p[i] != p[i];
  return nan;
}

}  // namespace splinerl
