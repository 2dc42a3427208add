// splinerl._C: the compiled half of the Python package `splinerl` (python/splinerl/ is the
// other half; it imports torch before this module so that both use one LibTorch).
#include <c10/util/Exception.h>
#include <pybind11/pybind11.h>

#include <cstdlib>
#include <string>

#include "bindings.h"
#include "splinerl/common/runtime.h"

namespace py = pybind11;

PYBIND11_MODULE(_C, m) {
  m.doc() = "splinerl's C++ library: spline kernel, tasks, runs (use the package `splinerl`)";
  // LibTorch's errors (TORCH_CHECK) as RuntimeError with their message, without the C++
  // backtrace; the spline ops turn their own argument errors into ValueError first.
  py::register_local_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const c10::Error& e) {
      PyErr_SetString(PyExc_RuntimeError, e.what_without_backtrace());
    }
  });
  splinerl::python::bind_spline(m);
  splinerl::python::bind_envs(m);
  splinerl::python::bind_runs(m);

  // The CLI pins OpenBLAS's and ATen's CPU kernels at start (common/runtime.h). The same
  // rule, run when the package is imported: splinerl/__init__.py checks what took effect.
  m.def(
      "pin_cpu_kernels",
      [] {
        splinerl::pin_cpu_kernels(0, nullptr);
        const auto& k = splinerl::cpu_kernels();
        py::dict d;
        d["mode"] = k.mode;
        d["openblas"] = k.openblas;
        d["aten"] = k.aten;
        d["note"] = k.note;
        return d;
      },
      "Pins OpenBLAS to Haswell and sets ATEN_CPU_CAPABILITY=avx2 as the splinerl CLI does "
      "(unless the environment sets them or SPLINERL_NATIVE_KERNELS=1); returns what was chosen");
  m.def("openblas_core", &splinerl::openblas_core_now, "The OpenBLAS core in use now");
}
