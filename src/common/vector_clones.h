// Internal: SPLINERL_VECTOR_CLONES marks a loop to be compiled also for AVX2, the loader
// choosing the version where the CPU has it (GCC's target_clones, x86-64 only). Only for
// loops whose every element is the same IEEE operations either way (no FMA: their
// translation units are compiled with -ffp-contract=off), so that both give the same bits.
#pragma once

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define SPLINERL_VECTOR_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define SPLINERL_VECTOR_CLONES
#endif
