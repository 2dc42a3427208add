"""splinerl from Python: the monotonic spline quantile function (SPL-DQN, Eq. 10-13) as
PyTorch autograd operations, the project's tasks with Gymnasium's conventions, and trained
runs with their logs.

    import torch, splinerl
    q = splinerl.spline_quantiles(params, tau)      # params [..., 3K+1], tau [N]
    head = splinerl.nn.SplineQuantileHead(64, 2, 8)
    env = splinerl.make_env("CartPole")
    run = splinerl.load_run("runs/spl-1")

See docs/python.md. torch is imported first: the extension links the LibTorch that
Debian's python3-torch runs on, and shares its tensors without a copy.
"""
import torch  # noqa: F401  (before _C: it loads the LibTorch _C links)

from . import _C
from ._kernels import cpu_kernels, _pin_at_import
from ._spline import (SplineOutputs, pack_spline_params, spline_cvar, spline_default_options,
                      spline_evaluate, spline_mean, spline_quantiles)
from .envs import Box, Discrete, Env, EnvError, list_envs, make_env
from .runs import Run, load_run
from . import nn

__version__ = "0.1.0"

__all__ = [
    "spline_quantiles", "spline_mean", "spline_cvar", "spline_evaluate", "SplineOutputs",
    "pack_spline_params", "spline_default_options", "nn", "make_env", "list_envs", "Env",
    "EnvError", "Box", "Discrete", "load_run", "Run", "cpu_kernels",
]

_pin_at_import()
