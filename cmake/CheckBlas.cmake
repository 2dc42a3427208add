# LibTorch on Debian links the system libblas.so.3, which the alternatives system may point
# at the reference BLAS (about 10x slower here). Refuse to build against it.
if(SPLINERL_CHECK_BLAS)
  find_library(SPLINERL_BLAS_SO NAMES libblas.so.3 blas PATHS /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE})
  if(SPLINERL_BLAS_SO)
    get_filename_component(_blas_real "${SPLINERL_BLAS_SO}" REALPATH)
    if(_blas_real MATCHES "/blas/libblas" OR NOT _blas_real MATCHES "openblas|mkl|blis")
      message(FATAL_ERROR
        "splinerl: libblas.so.3 resolves to ${_blas_real}, the reference BLAS. "
        "Run scripts/install-deps.sh (it installs libopenblas0-openmp and selects it), "
        "or configure with -DSPLINERL_CHECK_BLAS=OFF to build anyway.")
    endif()
    message(STATUS "splinerl: BLAS is ${_blas_real}")
  endif()
endif()
