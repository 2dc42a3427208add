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
option(SPLINERL_PYTHON "Build the Python module (python/) when python3-torch and pybind11 are found" ON)

include(cmake/Ccache.cmake)
include(cmake/Sanitizers.cmake)

find_package(Torch REQUIRED)
find_package(mujoco REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(CLI11 QUIET)
find_package(nlohmann_json REQUIRED)
find_package(fmt REQUIRED)
find_package(Threads REQUIRED)

include(cmake/CheckBlas.cmake)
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
