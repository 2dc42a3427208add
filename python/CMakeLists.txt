# The Python package `splinerl` (cmake/Python.cmake decides whether it is built): the
# extension module _C (pybind11; links splinerl_core and shares tensors with Debian's
# python3-torch) beside the package's Python files, assembled in build/python/splinerl so
# that PYTHONPATH=build/python imports it. `cmake --install build --component python`
# copies it into the system's Python (SPLINERL_PYTHON_INSTALL_DIR).
set(SPLINERL_PYTHON_PACKAGE_DIR ${PROJECT_BINARY_DIR}/python/splinerl)

pybind11_add_module(splinerl_python MODULE NO_EXTRAS
                    src/module.cpp src/spline_ops.cpp src/envs.cpp src/runs.cpp)
set_target_properties(splinerl_python PROPERTIES
                      OUTPUT_NAME _C
                      LIBRARY_OUTPUT_DIRECTORY ${SPLINERL_PYTHON_PACKAGE_DIR})
target_compile_options(splinerl_python PRIVATE ${SPLINERL_WARNINGS})
# torch/extension.h's own definitions (as torch.utils.cpp_extension passes them).
target_compile_definitions(splinerl_python PRIVATE TORCH_API_INCLUDE_EXTENSION_H TORCH_EXTENSION_NAME=_C)
target_link_libraries(splinerl_python PRIVATE splinerl_core ${TORCH_LIBRARIES} ${SPLINERL_TORCH_PYTHON_LIBRARY})

# The pure-Python half, copied next to _C whenever it changes.
file(GLOB SPLINERL_PY_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/splinerl/*.py)
set(_py_outputs)
foreach(_src ${SPLINERL_PY_SOURCES})
  get_filename_component(_name ${_src} NAME)
  add_custom_command(OUTPUT ${SPLINERL_PYTHON_PACKAGE_DIR}/${_name}
                     COMMAND ${CMAKE_COMMAND} -E copy_if_different ${_src} ${SPLINERL_PYTHON_PACKAGE_DIR}/${_name}
                     DEPENDS ${_src} VERBATIM)
  list(APPEND _py_outputs ${SPLINERL_PYTHON_PACKAGE_DIR}/${_name})
endforeach()
add_custom_target(splinerl_python_files ALL DEPENDS ${_py_outputs})
add_dependencies(splinerl_python splinerl_python_files)

execute_process(COMMAND ${SPLINERL_PYTHON_EXECUTABLE} -c "import sysconfig; print(sysconfig.get_path('platlib'))"
                OUTPUT_VARIABLE _py_platlib OUTPUT_STRIP_TRAILING_WHITESPACE)
set(SPLINERL_PYTHON_INSTALL_DIR ${_py_platlib} CACHE PATH
    "Where `cmake --install build --component python` puts the package splinerl")
install(DIRECTORY ${SPLINERL_PYTHON_PACKAGE_DIR} DESTINATION ${SPLINERL_PYTHON_INSTALL_DIR}
        COMPONENT python EXCLUDE_FROM_ALL PATTERN __pycache__ EXCLUDE)

# tests/python/: pytest, one ctest test per file, in the default suite, each with its own
# temporary directory (ctest -j runs them side by side). The tests compare with the CLI; the
# package pins the CPU kernels at import by the CLI's own rule (docs/python.md, "CPU
# kernels"), so the environment is left as it is.
if(SPLINERL_BUILD_TESTS AND SPLINERL_PYTEST_FOUND)
  file(GLOB _py_tests CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/tests/python/test_*.py)
  foreach(_t ${_py_tests})
    get_filename_component(_name ${_t} NAME_WE)
    add_test(NAME python_${_name}
             COMMAND ${SPLINERL_PYTHON_EXECUTABLE} -m pytest -q -p no:cacheprovider
                     --basetemp=${PROJECT_BINARY_DIR}/pytest-${_name} ${_t}
             WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}/tests/python)
    set_tests_properties(python_${_name} PROPERTIES
        LABELS "integration;python" TIMEOUT 300
        ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;SPLINERL_BINARY=${PROJECT_BINARY_DIR}/splinerl;SPLINERL_SOURCE_DIR=${PROJECT_SOURCE_DIR};PYTHONDONTWRITEBYTECODE=1")
  endforeach()
endif()
