"""What `import splinerl` does about the CPU kernels (splinerl/_kernels.py): the CLI's rule,
and a warning when ATen had already chosen others. Each case in a fresh interpreter."""
import json
import os
import subprocess
import sys

import pytest


def fresh_python(code, **env):
    e = dict(os.environ)
    for k in ("ATEN_CPU_CAPABILITY", "SPLINERL_NATIVE_KERNELS", "SPLINERL_PINNED_KERNELS"):
        e.pop(k, None)
    e.update(env)
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=e, timeout=120)
    assert p.returncode == 0, p.stderr
    return p


def avx2_fma():
    with open("/proc/cpuinfo") as f:
        flags = f.read()
    return " avx2" in flags and " fma" in flags


REPORT = "import json, splinerl; print(json.dumps(splinerl.cpu_kernels()))"


@pytest.mark.skipif(not avx2_fma(), reason="the pinned kernels need AVX2 and FMA")
def test_import_pins_aten_as_the_cli_does():
    k = json.loads(fresh_python(REPORT).stdout)
    assert k["mode"] in ("pinned", "environment")  # environment: OPENBLAS_CORETYPE kept
    assert k["aten"] == "avx2" and k["aten_in_use"] == "avx2"


def test_native_kernels_opt_out():
    k = json.loads(fresh_python(REPORT, SPLINERL_NATIVE_KERNELS="1").stdout)
    assert k["mode"] == "native" and "native kernels asked for" in k["note"]


def test_warns_when_aten_chose_before_import():
    # ATEN_CPU_CAPABILITY set too late (after a torch operation): ATen keeps what it chose.
    code = ("import os, torch; torch.ones(3).add(1); os.environ['ATEN_CPU_CAPABILITY'] = 'default'\n"
            "import warnings; warnings.simplefilter('always')\n" + REPORT)
    p = fresh_python(code)
    k = json.loads(p.stdout)
    assert k["aten"] == "default" and k["aten_in_use"] != "default"
    assert "RuntimeWarning" in p.stderr and "not the default kernels the splinerl CLI would use" in p.stderr
