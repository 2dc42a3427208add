cmake_minimum_required(VERSION 3.18)
project(splinerl VERSION 0.1.0 LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(SPLINERL_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(SPLINERL_BUILD_TESTS "Build the GoogleTest suite" ON)
option(SPLINERL_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(SPLINERL_CCACHE "Use ccache when it is installed" ON)
option(SPLINERL_CHECK_BLAS "Fail configuration when BLAS resolves to the reference implementation" ON)
option(SPLINERL_FAST "Build the fast layer (src/fast/) where LibTorch is the version it was written against" ON)
option(SPLINERL_PYTHON "Build the Python module (python/) when python3-torch and pybind11 are found" ON)

option(SPLINERL_FUZZ "Build the libFuzzer targets of tests/fuzz/ (clang; every target instrumented)" OFF)
option(SPLINERL_TCMALLOC "Link the splinerl CLI and the benchmarks with tcmalloc (libtcmalloc-minimal4) when found"
       ON)

include(cmake/Ccache.cmake)
include(cmake/Sanitizers.cmake)
if(SPLINERL_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "SPLINERL_FUZZ needs clang: -DCMAKE_CXX_COMPILER=clang++-14 (scripts/install-deps.sh --fuzz)")
  endif()
  # Coverage for libFuzzer and ASan/UBSan in everything the targets link.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Torch REQUIRED)
find_package(mujoco REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(CLI11 QUIET)
find_package(nlohmann_json REQUIRED)
find_package(fmt REQUIRED)
find_package(Threads REQUIRED)

# The fast layer reproduces LibTorch 1.13's bits (its reductions' orders, its kernels'
# roundings, its autograd's gradient order): on any other LibTorch it stays out, with a
# message, and every run computes with the plain reference (include/splinerl/common/kernels.h).
set(SPLINERL_FAST_TORCH "1.13")
if(SPLINERL_FAST AND Torch_VERSION VERSION_GREATER_EQUAL "${SPLINERL_FAST_TORCH}" AND
   Torch_VERSION VERSION_LESS "1.14")
  set(SPLINERL_FAST_ENABLED ON)
  message(STATUS "splinerl: the fast layer is built (LibTorch ${Torch_VERSION})")
else()
  set(SPLINERL_FAST_ENABLED OFF)
  if(SPLINERL_FAST)
    set(SPLINERL_FAST_NOTE "the fast layer is written for LibTorch ${SPLINERL_FAST_TORCH}.x and this is ${Torch_VERSION}")
  else()
    set(SPLINERL_FAST_NOTE "the fast layer is off (-DSPLINERL_FAST=OFF)")
  endif()
  message(STATUS "splinerl: ${SPLINERL_FAST_NOTE}: every run computes with the reference kernels")
endif()

include(cmake/CheckBlas.cmake)
include(cmake/Tcmalloc.cmake)
if(SPLINERL_PYTHON)
  include(cmake/Python.cmake)  # before any target: it compiles the libraries with -fPIC
endif()

# Warnings for our own code only.
set(SPLINERL_WARNINGS -Wall -Wextra -Wno-unused-parameter)

# --- Precompiled torch header, built once and reused by every torch target ----
add_library(splinerl_pch OBJECT cmake/pch_anchor.cpp)
target_link_libraries(splinerl_pch PUBLIC ${TORCH_LIBRARIES})
target_precompile_headers(splinerl_pch PUBLIC <torch/torch.h>)
function(splinerl_use_torch target)
  target_link_libraries(${target} PUBLIC ${TORCH_LIBRARIES})
  target_precompile_headers(${target} REUSE_FROM splinerl_pch)
endfunction()

add_subdirectory(src)
add_subdirectory(apps)

if(SPLINERL_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(SPLINERL_FUZZ)
  enable_testing()  # the targets' short runs (slow tests of the fuzz build)
  add_subdirectory(tests/fuzz)
endif()
if(SPLINERL_PYTHON_ENABLED)
  add_subdirectory(python)  # `import splinerl`, its pytest suite (tests/python/)
endif()
if(SPLINERL_BUILD_BENCH)
  find_package(benchmark QUIET)
  if(benchmark_FOUND)
    add_subdirectory(bench)
  else()
    message(STATUS "Google Benchmark not found: bench/ is skipped")
  endif()
endif()
