// --one-row for the benchmarks: the spline's forward kernel one row at a time (the reference
// of its four-row groups, splinerl::distributions::detail::set_spline_lanes), for A/B runs
// in one binary. Removes the flag from argv; returns whether it was given.
#pragma once

#include <benchmark/benchmark.h>

#include <cstring>

#include "splinerl/distributions/spline.h"

inline bool take_one_row_flag(int& argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--one-row") != 0) continue;
    splinerl::distributions::detail::set_spline_lanes(false);
    benchmark::AddCustomContext("spline rows", "one at a time (--one-row)");
    for (int k = i; k + 1 < argc; ++k) argv[k] = argv[k + 1];
    --argc;
    return true;
  }
  return false;
}
