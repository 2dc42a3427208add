"""The spline quantile function (paper Section 3.1-3.2, Eq. 10-13) as PyTorch operations.

Every function runs splinerl's fused C++ kernel (src/distributions/spline.cpp) on the
caller's tensors, without a copy, and attaches one autograd node whose backward is the
kernel's analytic gradient, so `loss.backward()` and `torch.autograd.grad` work as for any
torch operation. CPU tensors, float32 or float64 (arithmetic in double inside), any batch
shape.

Parameters come in either of two forms:
  packed:  one tensor params [..., 3K+1] holding, along its last dimension, the K width
           logits, the K height logits, the K-1 inner-derivative logits, log_scale (alpha)
           and shift (beta): a linear layer's output viewed as [batch..., actions, 3K+1];
  unpacked: a tuple (width_logits [..., K], height_logits [..., K],
           derivative_logits [..., K-1], log_scale [...], shift [...]), which with tau makes
           the "six-tensor form" of the C++ API; each receives its own gradient.
Options (keyword-only, the C++ SplineOptions; defaults from spline_default_options()):
  min_bin_width, min_bin_height, min_derivative, boundary_derivative, quadrature_order,
  scale_map ("exp": Eq. 13's exp(alpha), or "softplus"), derivative_scale ("range" or
  "absolute"). Bad arguments raise ValueError with the C++ message, which names the argument.
"""
import numbers
from collections import namedtuple

import torch

from . import _C

SplineOutputs = namedtuple("SplineOutputs", ["quantiles", "slopes", "mean", "cvar", "x", "y", "d"])
SplineOutputs.__doc__ = """What spline_evaluate returns; an output not asked for is None.
    quantiles [..., N]  F^{-1}(tau) (Eq. 11), differentiable
    slopes    [..., N]  dF^{-1}/dtau at tau (not differentiable)
    mean      [...]     the exact integral of F^{-1} over [0, 1], differentiable
    cvar      [...]     lower-tail CVaR (1/a) * integral over [0, a], differentiable
    x, y, d   [..., K+1] the knots: fractions tau_k, values q_k, derivatives dq/dtau"""

_OPTION_NAMES = ("min_bin_width", "min_bin_height", "min_derivative", "boundary_derivative",
                 "quadrature_order", "scale_map", "derivative_scale")
_DEFAULTS = dict(_C.spline_default_options())


def spline_default_options():
    """The C++ SplineOptions defaults, as a dict."""
    return dict(_DEFAULTS)


def _options(kwargs):
    unknown = sorted(set(kwargs) - set(_OPTION_NAMES))
    if unknown:
        raise TypeError(f"spline: unknown option(s) {', '.join(unknown)} "
                        f"(known: {', '.join(_OPTION_NAMES)})")
    out = dict(_DEFAULTS)
    out.update(kwargs)
    return out


def _check_tensor(t, name):
    if not isinstance(t, torch.Tensor):
        raise TypeError(f"spline: {name} must be a torch.Tensor, got {type(t).__name__}")
    return t


def _dtype_of(params):
    return params.dtype if isinstance(params, torch.Tensor) else params[0].dtype


def _as_tau(tau, params, name="tau"):
    """tau as a tensor of the parameters' dtype: a tensor is taken as it is (its dtype is
    checked by the kernel); a Python float or a list of floats is converted."""
    if isinstance(tau, torch.Tensor):
        return tau
    dtype = _dtype_of(params) if _is_tensorish(params) else torch.float64
    try:
        return torch.as_tensor(tau, dtype=dtype).reshape(-1)
    except (TypeError, ValueError, RuntimeError) as e:
        raise TypeError(f"spline: {name} must be a tensor or a sequence of numbers: {e}") from None


def _is_tensorish(params):
    if isinstance(params, torch.Tensor):
        return True
    return isinstance(params, (tuple, list)) and len(params) > 0 and isinstance(params[0], torch.Tensor)


def _forward(params, tau, *, mean, cvar_alpha, slopes, knots, options):
    opts = _options(options)
    if cvar_alpha is not None:
        cvar_alpha = float(cvar_alpha)
    if isinstance(params, torch.Tensor):
        out = _C.spline_forward(params, tau, mean=mean, cvar_alpha=cvar_alpha, slopes=slopes,
                                knots=knots, **opts)
    elif isinstance(params, (tuple, list)):
        if len(params) != 5:
            raise TypeError("spline: params must be one tensor [..., 3K+1] or a tuple of five "
                            "tensors (width_logits, height_logits, derivative_logits, log_scale, "
                            f"shift), got a {type(params).__name__} of {len(params)}")
        names = ("width_logits", "height_logits", "derivative_logits", "log_scale", "shift")
        parts = [_check_tensor(p, n) for p, n in zip(params, names)]
        out = _C.spline_forward_unpacked(*parts, tau, mean=mean, cvar_alpha=cvar_alpha,
                                         slopes=slopes, knots=knots, **opts)
    else:
        raise TypeError("spline: params must be a torch.Tensor [..., 3K+1] or a tuple of five "
                        f"tensors, got {type(params).__name__}")
    return SplineOutputs(*out)


def spline_quantiles(params, tau, **options):
    """F^{-1}(tau) [..., N]: the quantile function (Eq. 11) at fractions tau in [0, 1],
    broadcastable to [..., N] (e.g. [N] shared by the batch)."""
    tau = _check_tensor(_as_tau(tau, params), "tau")
    return _forward(params, tau, mean=False, cvar_alpha=None, slopes=False, knots=False,
                    options=options).quantiles


def spline_mean(params, **options):
    """The exact mean [...]: the integral of F^{-1} over [0, 1] (closed form per bin)."""
    tau = torch.empty(0, dtype=_dtype_of(params) if _is_tensorish(params) else torch.float64)
    return _forward(params, tau, mean=True, cvar_alpha=None, slopes=False, knots=False,
                    options=options).mean


def spline_cvar(params, alpha, **options):
    """The lower-tail CVaR at level alpha in (0, 1] [...]: (1/alpha) * the integral of F^{-1}
    over [0, alpha] (the mean of the worst alpha of returns; alpha = 1 is the mean)."""
    if isinstance(alpha, bool) or not isinstance(alpha, numbers.Real):
        raise TypeError(f"spline: alpha must be a number in (0, 1], got {type(alpha).__name__}")
    tau = torch.empty(0, dtype=_dtype_of(params) if _is_tensorish(params) else torch.float64)
    return _forward(params, tau, mean=False, cvar_alpha=alpha, slopes=False, knots=False,
                    options=options).cvar


def spline_evaluate(params, tau=None, *, mean=True, cvar_alpha=None, slopes=True, knots=True,
                    **options):
    """Everything the kernel computes in one pass (as `splinerl spline-eval` prints it):
    a SplineOutputs of quantiles and slopes at tau (empty when tau is None), the mean, the
    CVaR at cvar_alpha when given, and the knots x, y, d."""
    if tau is None:
        tau = torch.empty(0, dtype=_dtype_of(params) if _is_tensorish(params) else torch.float64)
    tau = _check_tensor(_as_tau(tau, params), "tau")
    return _forward(params, tau, mean=mean, cvar_alpha=cvar_alpha, slopes=slopes, knots=knots,
                    options=options)


def pack_spline_params(width_logits, height_logits, derivative_logits, log_scale, shift):
    """The packed [..., 3K+1] layout from the five parameter tensors (differentiable)."""
    return torch.cat([width_logits, height_logits, derivative_logits, log_scale.unsqueeze(-1),
                      shift.unsqueeze(-1)], dim=-1)
