"""CPU kernels: what `import splinerl` does about OpenBLAS's and ATen's kernel choice.

The splinerl CLI pins both at start (src/common/runtime.cpp, pin_cpu_kernels): OpenBLAS to
its Haswell kernels and ATen to ATEN_CPU_CAPABILITY=avx2, unless the environment sets
either (its value is kept) or SPLINERL_NATIVE_KERNELS=1, so that one seed gives the same
bytes on any x86-64 CPU with AVX2 and FMA. Importing splinerl applies the same rule, with
one limit: ATen reads ATEN_CPU_CAPABILITY once, at the first operation that dispatches to a
CPU kernel. `import torch` alone does not, so the pin takes effect when splinerl is imported
before any tensor arithmetic; after it, ATen keeps the kernels it chose, and splinerl warns
when those differ from the CLI's. Setting the variables before Python starts always works:

    OPENBLAS_CORETYPE=Haswell ATEN_CPU_CAPABILITY=avx2 python3 ...

None of this matters for the spline ops and the tasks (our own double-precision code, the
same bits under any kernels); it matters for comparing a loaded policy's or critic's numbers
with the CLI's byte for byte (matrix products, activations).
"""
import os
import warnings

import torch

from . import _C

_NAMES = {"NO AVX": "default", "DEFAULT": "default", "AVX2": "avx2", "AVX512": "avx512"}
_state = {}


def _aten_in_use():
    """The capability ATen dispatches to, as torch reports it ("default", "avx2", ...)."""
    for line in torch.__config__.show().splitlines():
        if "CPU capability usage:" in line:
            name = line.split(":", 1)[1].strip()
            return _NAMES.get(name.upper(), name.lower())
    return "unknown"


def _pin_at_import():
    chosen = dict(_C.pin_cpu_kernels())
    chosen["aten_in_use"] = _aten_in_use()
    chosen["openblas"] = _C.openblas_core()
    _state.update(chosen)
    wanted = chosen["aten"]
    if chosen["mode"] != "native" and wanted not in ("native", chosen["aten_in_use"]):
        warnings.warn(
            f"splinerl: ATen already runs its {chosen['aten_in_use']} kernels (a torch operation "
            f"ran before `import splinerl`), not the {wanted} kernels the splinerl CLI would use "
            f"here (ATEN_CPU_CAPABILITY={wanted}); "
            "a loaded policy's numbers may then differ from the CLI's in the last bits. Import "
            f"splinerl first, or start Python with ATEN_CPU_CAPABILITY={wanted}.",
            RuntimeWarning, stacklevel=3)


def cpu_kernels():
    """The kernels in use, as a dict: mode ("pinned", "environment" or "native", as the CLI
    records it in summary.json), openblas (OpenBLAS's core), aten (ATEN_CPU_CAPABILITY as
    set), aten_in_use (what ATen dispatches to), note."""
    return dict(_state)
