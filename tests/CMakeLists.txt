find_package(GTest REQUIRED)
include(GoogleTest)

# One test executable per folder under tests/. Labels: unit (fast, default suite),
# integration (runs the CLI; default suite), slow (left out of the default suite).
function(splinerl_test_dir dir label uses_torch)
  file(GLOB _src CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/*.cpp)
  if(NOT _src)
    return()
  endif()
  set(target test_${dir})
  add_executable(${target} ${_src})
  target_compile_options(${target} PRIVATE ${SPLINERL_WARNINGS})
  target_include_directories(${target} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${target} PRIVATE
      SPLINERL_BINARY="${PROJECT_BINARY_DIR}/splinerl"
      SPLINERL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  if(uses_torch)
    target_link_libraries(${target} PRIVATE splinerl_core GTest::gtest GTest::gtest_main)
    splinerl_use_torch(${target})
  else()
    target_link_libraries(${target} PRIVATE splinerl_envs GTest::gtest GTest::gtest_main)
  endif()
  gtest_discover_tests(${target} DISCOVERY_MODE PRE_TEST PROPERTIES LABELS ${label}
                       DISCOVERY_TIMEOUT 60)
endfunction()

splinerl_test_dir(envs unit OFF)         # CartPole, Windy Gridworld, gridworld analytics
splinerl_test_dir(common unit OFF)       # torch-free helpers: reading run logs back
splinerl_test_dir(mujoco unit OFF)       # the MuJoCo tasks and noise wrapper
splinerl_test_dir(core unit ON)          # spline, losses, heads, agents, config
splinerl_test_dir(cli integration ON)    # the splinerl binary, end to end
splinerl_test_dir(slow slow ON)          # learning tests; not in the default suite

# The malloc the CLI links (cmake/Tcmalloc.cmake), for the test that checks it.
set_source_files_properties(cli/test_kernels.cpp PROPERTIES COMPILE_DEFINITIONS SPLINERL_MALLOC="${SPLINERL_MALLOC}")

# The CLI tests run the binary: build it first even when only test_cli is asked for.
foreach(_t test_cli test_slow)
  if(TARGET ${_t})
    add_dependencies(${_t} splinerl)
  endif()
endforeach()

# The analysis scripts' own checks (Debian's python3-numpy, from scripts/install-deps.sh).
add_test(NAME gridworld_projected_dp_self_test
         COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/scripts/gridworld_projected_dp.py --self-test)
set_tests_properties(gridworld_projected_dp_self_test PROPERTIES LABELS unit TIMEOUT 300)

# Shell scripts under scripts/, tested on hand-made inputs.
add_test(NAME snapshot_study_script_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/snapshot_study_test.sh ${PROJECT_SOURCE_DIR})
set_tests_properties(snapshot_study_script_test PROPERTIES LABELS unit TIMEOUT 60)
add_test(NAME analysis_scripts_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/analysis_scripts_test.sh ${PROJECT_SOURCE_DIR})
set_tests_properties(analysis_scripts_test PROPERTIES LABELS unit TIMEOUT 120)

# `splinerl sweep --slurm` against a real one-node Slurm started by the test (slurm-wlm and
# munge: scripts/install-deps.sh --cluster; root). About 20 s; slow for what it needs.
add_test(NAME slurm_sweep_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/slurm_sweep_test.sh ${PROJECT_BINARY_DIR}/splinerl
                 ${PROJECT_SOURCE_DIR})
set_tests_properties(slurm_sweep_test PROPERTIES LABELS slow TIMEOUT 600)

# Fault injection: DQN+SPL, DDPG+SPL and SAC+QR runs killed with SIGKILL at 20 random
# instants each and resumed, against runs never interrupted (about 5 minutes).
add_test(NAME kill_resume_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/kill_resume_test.sh ${PROJECT_BINARY_DIR}/splinerl
                 ${PROJECT_SOURCE_DIR} 20)
set_tests_properties(kill_resume_test PROPERTIES LABELS slow TIMEOUT 1800)

# The committed gridworld study docs/results/gridworld-huber-fixed-point/qr-kappa0.1-seed0
# (written before the sweep engine existed) retrained and reanalyzed by this build: its
# analysis files and episodes byte for byte (about 2 minutes).
add_test(NAME gridworld_reproduce_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/gridworld_reproduce_test.sh ${PROJECT_BINARY_DIR}/splinerl
                 ${PROJECT_SOURCE_DIR})
set_tests_properties(gridworld_reproduce_test PROPERTIES LABELS slow TIMEOUT 1200)

# Disk full (a tmpfs too small for the log, then for the checkpoints) and a read-only run
# directory: clear errors naming the path, whole rows, an exact resume once space is freed.
# About 5 s; needs root to mount the tmpfs and is skipped (exit 77) without it.
add_test(NAME disk_full_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/disk_full_test.sh ${PROJECT_BINARY_DIR}/splinerl
                 ${PROJECT_SOURCE_DIR})
set_tests_properties(disk_full_test PROPERTIES LABELS unit TIMEOUT 120 SKIP_RETURN_CODE 77)
