# splinerl_envs: environments, no torch (envs stand apart; DESIGN.md).
file(GLOB_RECURSE SPLINERL_ENV_SOURCES CONFIGURE_DEPENDS
     ${CMAKE_CURRENT_SOURCE_DIR}/envs/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/common/*.cpp)
add_library(splinerl_envs STATIC ${SPLINERL_ENV_SOURCES})
target_include_directories(splinerl_envs PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_compile_options(splinerl_envs PRIVATE ${SPLINERL_WARNINGS})
target_compile_definitions(splinerl_envs PUBLIC SPLINERL_MODEL_DIR="${PROJECT_SOURCE_DIR}/models")
if(SPLINERL_FAST_ENABLED)
  target_compile_definitions(splinerl_envs PUBLIC SPLINERL_FAST_KERNELS)
else()
  target_compile_definitions(splinerl_envs PRIVATE SPLINERL_FAST_KERNELS_NOTE="${SPLINERL_FAST_NOTE}")
endif()
target_link_libraries(splinerl_envs PUBLIC mujoco::mujoco fmt::fmt nlohmann_json::nlohmann_json Threads::Threads ${CMAKE_DL_LIBS})

# splinerl_core: everything that needs tensors.
set(SPLINERL_TORCH_DIRS distributions losses heads nets agents replay train experiments config)
set(SPLINERL_CORE_SOURCES)
foreach(dir ${SPLINERL_TORCH_DIRS})
  file(GLOB_RECURSE _s CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/*.cpp)
  list(APPEND SPLINERL_CORE_SOURCES ${_s})
endforeach()
add_library(splinerl_core STATIC ${SPLINERL_CORE_SOURCES})
target_include_directories(splinerl_core PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_compile_options(splinerl_core PRIVATE ${SPLINERL_WARNINGS})
# nets/grouped.cpp calls BLAS's sgemm directly, as ATen does (the same library: Debian's
# libblas.so alternative, OpenBLAS after scripts/install-deps.sh).
find_library(SPLINERL_BLAS NAMES blas REQUIRED)
target_link_libraries(splinerl_core PUBLIC splinerl_envs tomlplusplus::tomlplusplus ${SPLINERL_BLAS})
splinerl_use_torch(splinerl_core)

# The optimizer and loss loops must round where LibTorch rounds (*_kernels.cpp): no
# multiply-add fused by the compiler, sqrt without errno (so that it vectorizes); torch-free,
# so no precompiled header.
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/nets/optim_kernels.cpp
                            ${CMAKE_CURRENT_SOURCE_DIR}/nets/actor_kernels.cpp
                            ${CMAKE_CURRENT_SOURCE_DIR}/losses/loss_kernels.cpp
                            ${CMAKE_CURRENT_SOURCE_DIR}/heads/ndqfn_kernels.cpp
                            ${CMAKE_CURRENT_SOURCE_DIR}/heads/ncqr_kernels.cpp
                            ${CMAKE_CURRENT_SOURCE_DIR}/heads/cosine_kernels.cpp PROPERTIES
  COMPILE_OPTIONS "-ffp-contract=off;-fno-math-errno"
  SKIP_PRECOMPILE_HEADERS ON)
# The loss loops select between computed values (where(...)); -fno-trapping-math lets the
# compiler vectorize such selects (without it, a possible trap in the side not taken keeps
# each one a branch). Values and roundings are unchanged (QuantileHuber.Fused*, Huber.Fused*
# and Mmd.Fused* compare them bit for bit with ATen).
set_property(SOURCE ${CMAKE_CURRENT_SOURCE_DIR}/losses/loss_kernels.cpp APPEND PROPERTY COMPILE_OPTIONS
             "-fno-trapping-math")
