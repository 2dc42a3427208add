"""The spline ops from Python: gradients (torch.autograd.gradcheck in float64, through our
own backward kernel), agreement with `splinerl spline-eval`, shapes, dtypes and errors."""
import json

import pytest
import torch
from torch.autograd import gradcheck

import splinerl
from conftest import run_cli_json


def random_params(batch, K, dtype=torch.float64, seed=0, requires_grad=False):
    g = torch.Generator().manual_seed(seed)
    p = torch.randn(*batch, 3 * K + 1, generator=g, dtype=dtype)
    return p.requires_grad_(requires_grad)


def unpack(p, K):
    return (p[..., :K], p[..., K:2 * K], p[..., 2 * K:3 * K - 1], p[..., 3 * K - 1], p[..., 3 * K])


TAU = [0.03, 0.2, 0.37, 0.5, 0.61, 0.88, 0.97]

# ---------------------------------------------------------------------------------------
# gradcheck (float64) of every op, in both forms and with the non-default options
# ---------------------------------------------------------------------------------------

OPTION_SETS = [{}, {"scale_map": "softplus"}, {"derivative_scale": "absolute"},
               {"min_bin_width": 0.02, "min_bin_height": 0.01, "boundary_derivative": 0.5}]


@pytest.mark.parametrize("options", OPTION_SETS)
def test_gradcheck_quantiles_packed(options):
    p = random_params((2, 3), 4, requires_grad=True)
    tau = torch.tensor(TAU, dtype=torch.float64, requires_grad=True)
    assert gradcheck(lambda p, t: splinerl.spline_quantiles(p, t, **options), (p, tau))


def test_gradcheck_quantiles_per_row_tau():
    p = random_params((2, 3), 5, seed=1, requires_grad=True)
    g = torch.Generator().manual_seed(2)
    tau = (0.05 + 0.9 * torch.rand(2, 3, 6, generator=g, dtype=torch.float64)).requires_grad_()
    assert gradcheck(splinerl.spline_quantiles, (p, tau))


@pytest.mark.parametrize("options", OPTION_SETS)
def test_gradcheck_mean(options):
    p = random_params((3,), 6, seed=3, requires_grad=True)
    assert gradcheck(lambda p: splinerl.spline_mean(p, **options), (p,))


@pytest.mark.parametrize("alpha", [0.1, 0.5, 1.0])
def test_gradcheck_cvar(alpha):
    p = random_params((2, 2), 5, seed=4, requires_grad=True)
    assert gradcheck(lambda p: splinerl.spline_cvar(p, alpha), (p,))


def test_gradcheck_six_tensor_form():
    K = 4
    parts = [x.detach().clone().requires_grad_() for x in unpack(random_params((2, 3), K, seed=5), K)]
    tau = torch.tensor(TAU, dtype=torch.float64, requires_grad=True)

    def f(w, h, d, a, b, t):
        return splinerl.spline_quantiles((w, h, d, a, b), t)

    assert gradcheck(f, (*parts, tau))
    assert gradcheck(lambda *ps: splinerl.spline_mean(ps), tuple(parts))
    assert gradcheck(lambda *ps: splinerl.spline_cvar(ps, 0.3), tuple(parts))


def test_gradcheck_knots_and_all_outputs():
    p = random_params((2,), 4, seed=6, requires_grad=True)
    tau = torch.tensor(TAU, dtype=torch.float64)

    def f(p):
        o = splinerl.spline_evaluate(p, tau, cvar_alpha=0.25)
        return o.quantiles, o.mean, o.cvar, o.x, o.y, o.d

    assert gradcheck(f, (p,))


def test_gradient_is_our_kernels():
    """The graph holds our one node, not a chain of torch ops."""
    p = random_params((4,), 3, requires_grad=True)
    q = splinerl.spline_quantiles(p, torch.tensor([0.5], dtype=torch.float64))
    assert q.grad_fn.name() == "SplineFunctionBackward"
    assert q.grad_fn.next_functions[0][0].__class__.__name__ == "AccumulateGrad"


def test_float32_gradients_match_float64():
    p64 = random_params((3, 2), 5, seed=7, requires_grad=True)
    p32 = p64.detach().float().requires_grad_()
    tau = torch.tensor(TAU, dtype=torch.float64)
    (splinerl.spline_quantiles(p64, tau).sum() + splinerl.spline_mean(p64).sum()).backward()
    (splinerl.spline_quantiles(p32, tau.float()).sum() + splinerl.spline_mean(p32).sum()).backward()
    assert p32.grad.dtype == torch.float32
    torch.testing.assert_close(p32.grad.double(), p64.grad, rtol=1e-4, atol=1e-5)


# ---------------------------------------------------------------------------------------
# The same numbers as the CLI's spline-eval
# ---------------------------------------------------------------------------------------

def cli_eval(parts, tau, **extra):
    w, h, d, a, b = [x.tolist() for x in parts]
    doc = {"width_logits": w, "height_logits": h, "derivative_logits": d, "log_scale": a,
           "shift": b, "tau": tau.tolist(), **extra}
    return run_cli_json("spline-eval", stdin=json.dumps(doc))


def bits(t):
    return t.detach().double().contiguous().view(torch.int64)


@pytest.mark.parametrize("shared_tau", [True, False])
def test_equals_cli_spline_eval(shared_tau):
    K = 5
    p = random_params((2, 3), K, seed=8)
    tau = (torch.tensor(TAU, dtype=torch.float64) if shared_tau
           else torch.rand(2, 3, 4, generator=torch.Generator().manual_seed(9), dtype=torch.float64))
    options = {"min_bin_width": 0.01, "boundary_derivative": 0.1, "quadrature_order": 16}
    cli = cli_eval(unpack(p, K), tau, cvar_alpha=0.3, **options)
    for form in (p, unpack(p, K)):  # packed and six-tensor forms
        o = splinerl.spline_evaluate(form, tau, cvar_alpha=0.3, **options)
        for name in ("quantiles", "slopes", "mean", "cvar", "x", "y", "d"):
            ours = getattr(o, name)
            theirs = torch.tensor(cli[name], dtype=torch.float64)
            assert ours.shape == theirs.shape, name
            # Exactly: the same kernel in float64, and JSON numbers that round-trip.
            assert torch.equal(bits(ours), bits(theirs)), name
        torch.testing.assert_close(splinerl.spline_quantiles(form, tau, **options), o.quantiles,
                                   rtol=0, atol=0)
        torch.testing.assert_close(splinerl.spline_mean(form, **options), o.mean, rtol=0, atol=0)
        torch.testing.assert_close(splinerl.spline_cvar(form, 0.3, **options), o.cvar, rtol=0, atol=0)
    assert cli["options"]["num_bins"] == K


def test_float32_close_to_cli():
    K = 3
    p = random_params((4,), K, seed=10)
    tau = torch.tensor(TAU, dtype=torch.float64)
    cli = cli_eval(unpack(p, K), tau)
    q32 = splinerl.spline_quantiles(p.float(), tau.float())
    assert q32.dtype == torch.float32
    # float32 inputs are rounded before the kernel's double arithmetic, so compare loosely.
    torch.testing.assert_close(q32.double(), torch.tensor(cli["quantiles"], dtype=torch.float64), rtol=1e-5, atol=1e-5)


# ---------------------------------------------------------------------------------------
# Shapes and properties
# ---------------------------------------------------------------------------------------

def test_any_batch_shape_equals_rowwise():
    K = 4
    p = random_params((2, 3, 2), K, seed=11)
    tau = torch.tensor(TAU, dtype=torch.float64)
    q = splinerl.spline_quantiles(p, tau)
    m = splinerl.spline_mean(p)
    assert q.shape == (2, 3, 2, len(TAU)) and m.shape == (2, 3, 2)
    flat = p.reshape(-1, 3 * K + 1)
    for i in range(flat.shape[0]):
        assert torch.equal(splinerl.spline_quantiles(flat[i], tau), q.reshape(-1, len(TAU))[i])
        assert torch.equal(splinerl.spline_mean(flat[i]), m.reshape(-1)[i])
    assert splinerl.spline_quantiles(random_params((), K), tau).shape == (len(TAU),)


def test_monotone_boundaries_and_mean():
    K = 8
    p = random_params((16,), K, seed=12)
    tau = torch.linspace(0, 1, 2001, dtype=torch.float64)
    q = splinerl.spline_quantiles(p, tau)
    assert bool((q[:, 1:] > q[:, :-1]).all())  # strictly increasing: no quantile crossing
    alpha, beta = p[:, 3 * K - 1], p[:, 3 * K]
    torch.testing.assert_close(q[:, 0], beta, rtol=0, atol=1e-12)  # q(0) = beta
    torch.testing.assert_close(q[:, -1], beta + alpha.exp(), rtol=1e-12, atol=1e-12)  # Eq. 13
    # The exact mean against the trapezoid rule on the fine grid.
    torch.testing.assert_close(splinerl.spline_mean(p), torch.trapezoid(q, tau), rtol=1e-6, atol=1e-6)
    # CVaR at 1 is the mean; at a small level it is below the mean.
    torch.testing.assert_close(splinerl.spline_cvar(p, 1.0), splinerl.spline_mean(p), rtol=1e-9, atol=1e-9)
    assert bool((splinerl.spline_cvar(p, 0.1) < splinerl.spline_mean(p)).all())


def test_shares_memory_and_grad_flows_to_a_view():
    base = torch.randn(6, 13, dtype=torch.float64, requires_grad=True)
    p = base.view(2, 3, 13)  # a linear layer's output viewed as [B, A, 3K+1]
    splinerl.spline_mean(p).sum().backward()
    assert base.grad is not None and base.grad.shape == (6, 13)
    assert bool(base.grad[:, :-1].abs().sum() > 0)
    torch.testing.assert_close(base.grad[:, -1], torch.ones(6, dtype=torch.float64))  # dmean/dbeta = 1


# ---------------------------------------------------------------------------------------
# Errors: ValueError / TypeError with the C++ message
# ---------------------------------------------------------------------------------------

BAD = [
    (lambda: splinerl.spline_quantiles(torch.zeros(3, 5, dtype=torch.float64), [0.5]),
     ValueError, r"params must have shape \[..., 3K\+1\]"),
    (lambda: splinerl.spline_quantiles(torch.zeros(3, 7, dtype=torch.float64), [1.5]),
     ValueError, r"tau must lie in \[0, 1\], found 1.5"),
    (lambda: splinerl.spline_quantiles(torch.zeros(3, 7, dtype=torch.float64),
                                       torch.tensor([0.5], dtype=torch.float32)),
     ValueError, r"tau has dtype Float but the spline parameters have Double"),
    (lambda: splinerl.spline_quantiles(torch.zeros(3, 7, dtype=torch.int64), [0.5]),
     ValueError, r"params must be float32 or float64"),
    (lambda: splinerl.spline_mean(torch.tensor([[0.0, 1.0, float("nan"), 0.0, 0.0, 0.0, 0.0]])),
     ValueError, r"params must be finite, found nan at flat index 2 \(height logit 0 of row 0\)"),
    (lambda: splinerl.spline_cvar(torch.zeros(7, dtype=torch.float64), 0.0),
     ValueError, r"cvar_alpha must be in \(0, 1\], got 0"),
    (lambda: splinerl.spline_mean(torch.zeros(7, dtype=torch.float64), min_bin_width=0.6),
     ValueError, r"min_bin_width must be in \(0, 1/K\)"),
    (lambda: splinerl.spline_mean(torch.zeros(7, dtype=torch.float64), scale_map="log"),
     ValueError, r"scale_map must be 'exp' or 'softplus', got 'log'"),
    (lambda: splinerl.spline_mean(torch.zeros(7, dtype=torch.float64), min_width=0.1),
     TypeError, r"unknown option\(s\) min_width"),
    (lambda: splinerl.spline_mean([torch.zeros(2)] * 3),
     TypeError, r"a tuple of five tensors"),
    (lambda: splinerl.spline_quantiles((torch.zeros(2, 3), torch.zeros(2, 3), torch.zeros(2, 1),
                                        torch.zeros(2), torch.zeros(2)), torch.tensor([0.5])),
     ValueError, r"derivative_logits must have shape \[2, 2\] \(\[..., K-1\]\), got \[2, 1\]"),
    (lambda: splinerl.spline_mean("params"), TypeError, r"must be a torch.Tensor"),
]


@pytest.mark.parametrize("call,exc,message", BAD)
def test_bad_arguments_raise_with_the_cpp_message(call, exc, message):
    with pytest.raises(exc, match=message):
        call()


def test_second_backward_is_refused():
    p = random_params((2,), 3, requires_grad=True)
    m = splinerl.spline_mean(p).sum()
    m.backward()
    with pytest.raises(RuntimeError, match="backward through the graph a second time"):
        m.backward()
