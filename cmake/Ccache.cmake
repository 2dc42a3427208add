# Uses ccache when present. A cold cache behaves like a plain compiler; the sloppiness
# settings let ccache cache translation units compiled against the precompiled header.
if(SPLINERL_CCACHE AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  find_program(SPLINERL_CCACHE_PROGRAM ccache)
  if(SPLINERL_CCACHE_PROGRAM)
    set(CMAKE_CXX_COMPILER_LAUNCHER
        ${CMAKE_COMMAND} -E env
        CCACHE_SLOPPINESS=pch_defines,time_macros,include_file_mtime,include_file_ctime
        CCACHE_MAXSIZE=5G
        ${SPLINERL_CCACHE_PROGRAM})
    message(STATUS "splinerl: compiling through ccache (${SPLINERL_CCACHE_PROGRAM})")
  endif()
endif()
