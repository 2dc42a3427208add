# Detects what the Python module (python/) needs: Debian's /usr/bin/python3 with its
# python3-torch (the same LibTorch 1.13 we link), the Python headers and pybind11. Sets
# SPLINERL_PYTHON_ENABLED; when something is missing it says what and the module is
# skipped (the library, the CLI and the C++ tests build as before).
#
# The module is a shared object that links the static libraries splinerl_core and
# splinerl_envs, so they (and the precompiled torch header every target reuses) are
# compiled with -fPIC. -fno-semantic-interposition keeps GCC's inlining what it is without
# -fPIC; floating-point results do not depend on either flag.
set(SPLINERL_PYTHON_EXECUTABLE /usr/bin/python3 CACHE FILEPATH
    "The Python the module is built for (Debian's, where python3-torch is installed)")
set(SPLINERL_PYTHON_ENABLED OFF)

function(_splinerl_python_skip why)
  message(STATUS "splinerl: Python module skipped: ${why} "
                 "(bash scripts/install-deps.sh installs it; -DSPLINERL_PYTHON=OFF silences this)")
endfunction()

if(NOT EXISTS ${SPLINERL_PYTHON_EXECUTABLE})
  _splinerl_python_skip("${SPLINERL_PYTHON_EXECUTABLE} not found")
  return()
endif()
execute_process(
  COMMAND ${SPLINERL_PYTHON_EXECUTABLE} -c
          "import os, torch; print(torch.__version__); print(os.path.realpath(os.path.join(os.path.dirname(torch.__file__), 'lib', 'libtorch_cpu.so')))"
  RESULT_VARIABLE _py_rc OUTPUT_VARIABLE _py_out ERROR_QUIET TIMEOUT 60)
if(NOT _py_rc EQUAL 0)
  _splinerl_python_skip("${SPLINERL_PYTHON_EXECUTABLE} cannot import torch (Debian: python3-torch)")
  return()
endif()
string(REPLACE "\n" ";" _py_out "${_py_out}")
list(GET _py_out 0 _py_torch_version)
list(GET _py_out 1 _py_torch_cpu)
find_library(SPLINERL_TORCH_CPU_LIBRARY torch_cpu PATHS ${TORCH_INSTALL_PREFIX}/lib NO_CACHE)
get_filename_component(_our_torch_cpu "${SPLINERL_TORCH_CPU_LIBRARY}" REALPATH)
if(NOT _our_torch_cpu STREQUAL _py_torch_cpu)
  _splinerl_python_skip("Python's torch ${_py_torch_version} runs on ${_py_torch_cpu}, not on the "
                        "LibTorch we link (${_our_torch_cpu}); tensors could not be shared")
  return()
endif()
find_library(SPLINERL_TORCH_PYTHON_LIBRARY torch_python PATHS ${TORCH_INSTALL_PREFIX}/lib)
if(NOT SPLINERL_TORCH_PYTHON_LIBRARY)
  _splinerl_python_skip("libtorch_python.so not found (Debian: libtorch-dev)")
  return()
endif()
set(PYTHON_EXECUTABLE ${SPLINERL_PYTHON_EXECUTABLE})
find_package(pybind11 2.6 CONFIG QUIET)
if(NOT pybind11_FOUND)
  _splinerl_python_skip("pybind11 not found (Debian: pybind11-dev)")
  return()
endif()
if(NOT PYTHON_INCLUDE_DIRS AND NOT Python_INCLUDE_DIRS)
  _splinerl_python_skip("the Python headers were not found (Debian: python3-dev)")
  return()
endif()
execute_process(COMMAND ${SPLINERL_PYTHON_EXECUTABLE} -c "import pytest"
                RESULT_VARIABLE _py_pytest_rc OUTPUT_QUIET ERROR_QUIET TIMEOUT 60)
set(SPLINERL_PYTEST_FOUND OFF)
if(_py_pytest_rc EQUAL 0)
  set(SPLINERL_PYTEST_FOUND ON)
elseif(SPLINERL_BUILD_TESTS)
  message(STATUS "splinerl: pytest not found (Debian: python3-pytest): tests/python/ is not registered")
endif()

add_compile_options(-fPIC -fno-semantic-interposition)
set(SPLINERL_PYTHON_ENABLED ON)
message(STATUS "splinerl: Python module for ${SPLINERL_PYTHON_EXECUTABLE} "
               "(torch ${_py_torch_version}, pybind11 ${pybind11_VERSION}) -> build/python/splinerl")
