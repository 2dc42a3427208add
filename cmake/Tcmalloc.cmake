# splinerl_malloc: an interface target that the CLI and the benchmark programs link, so
# that every malloc in them (LibTorch's tensors, autograd nodes, TensorImpls) goes to
# tcmalloc instead of glibc's malloc: about 10 % off a DQN update here, the same bits
# (docs/benchmarks.md, "The allocator"). Not in the libraries, the tests' own binaries or
# the Python module (a PyTorch process keeps its own allocator), and not under ASan or
# the fuzz build (their interceptors replace malloc themselves).
add_library(splinerl_malloc INTERFACE)
set(SPLINERL_MALLOC "glibc")
if(SPLINERL_TCMALLOC AND NOT SPLINERL_SANITIZE AND NOT SPLINERL_FUZZ)
  # Debian's runtime package (libtcmalloc-minimal4) has only the versioned name.
  find_library(SPLINERL_TCMALLOC_LIBRARY NAMES tcmalloc_minimal libtcmalloc_minimal.so.4)
  if(SPLINERL_TCMALLOC_LIBRARY)
    # No symbol of it is referenced: keep it as a dependency even where the linker
    # drops unreferenced libraries (--as-needed).
    target_link_libraries(splinerl_malloc INTERFACE "-Wl,--push-state,--no-as-needed"
                          "${SPLINERL_TCMALLOC_LIBRARY}" "-Wl,--pop-state")
    set(SPLINERL_MALLOC "tcmalloc")
  else()
    message(WARNING "tcmalloc not found (scripts/install-deps.sh installs libtcmalloc-minimal4): "
                    "the CLI uses glibc's malloc, about 10 % slower per update")
  endif()
endif()
message(STATUS "splinerl: malloc of the CLI and benchmarks: ${SPLINERL_MALLOC}")
