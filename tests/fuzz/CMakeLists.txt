# libFuzzer targets (issue 20; docs/reliability.md, "Fuzzing"). Configured only with
# -DSPLINERL_FUZZ=ON and clang (scripts/install-deps.sh --fuzz):
#   cmake -S . -B build-fuzz -DSPLINERL_FUZZ=ON -DCMAKE_CXX_COMPILER=clang++-14 \
#         -DSPLINERL_BUILD_TESTS=OFF -DSPLINERL_BUILD_BENCH=OFF -DSPLINERL_PYTHON=OFF
#   cmake --build build-fuzz --target fuzz_env_state   # a few minutes (torch-free)
#   cmake --build build-fuzz --target fuzz_config      # the whole core with clang: long
# Every target is built with ASan and UBSan, so a memory error is a crash libFuzzer keeps.
foreach(t env_state config checkpoint spline_eval)
  add_executable(fuzz_${t} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_${t}.cpp)
  target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
endforeach()
target_link_libraries(fuzz_env_state PRIVATE splinerl_envs)
target_link_libraries(fuzz_config PRIVATE splinerl_core)
splinerl_use_torch(fuzz_config)
target_link_libraries(fuzz_checkpoint PRIVATE splinerl_core)
target_compile_definitions(fuzz_checkpoint PRIVATE SPLINERL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
splinerl_use_torch(fuzz_checkpoint)
# spline-eval's reader is the CLI's own source file, compiled in.
target_sources(fuzz_spline_eval PRIVATE ${PROJECT_SOURCE_DIR}/apps/spline_eval_json.cpp)
target_include_directories(fuzz_spline_eval PRIVATE ${PROJECT_SOURCE_DIR}/apps)
target_link_libraries(fuzz_spline_eval PRIVATE splinerl_core)
splinerl_use_torch(fuzz_spline_eval)

# Short bounded runs as slow tests of this build directory: ctest --test-dir build-fuzz
foreach(t env_state config checkpoint spline_eval)
  add_test(NAME fuzz_${t}_short COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run.sh ${PROJECT_BINARY_DIR} ${t} 60)
  set_tests_properties(fuzz_${t}_short PROPERTIES LABELS slow TIMEOUT 300)
endforeach()
