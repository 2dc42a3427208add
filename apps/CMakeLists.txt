# The splinerl CLI: main.cpp plus one file per subcommand (cmd_*.cpp), each of which
# registers itself (see command.h).
file(GLOB SPLINERL_APP_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(splinerl ${SPLINERL_APP_SOURCES})
target_compile_options(splinerl PRIVATE ${SPLINERL_WARNINGS})
target_link_libraries(splinerl PRIVATE splinerl_core CLI11::CLI11 splinerl_malloc)
target_compile_definitions(splinerl PRIVATE SPLINERL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
splinerl_use_torch(splinerl)
set_target_properties(splinerl PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
