// The pieces of the extension module splinerl._C, one per file; module.cpp calls them.
#pragma once

#include <pybind11/pybind11.h>

namespace splinerl::python {

// spline_forward / spline_forward_unpacked: the fused spline kernel as autograd ops
// (spline_ops.cpp).
void bind_spline(pybind11::module_& m);
// Env, make_env, list_envs: the task registry (envs.cpp; no torch).
void bind_envs(pybind11::module_& m);
// load_run: a run directory's config and policy (runs.cpp).
void bind_runs(pybind11::module_& m);

}  // namespace splinerl::python
