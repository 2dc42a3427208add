"""splinerl.nn.SplineQuantileHead in a user's own training loop: quantile regression of a
known conditional distribution, measured by the 1-Wasserstein distance to the truth."""
import math

import pytest
import torch

import splinerl
from splinerl.nn import SplineQuantileHead

# Two contexts (one-hot features), two known return distributions:
#   context 0: Normal(1, 0.5^2);  context 1: 2 + Exponential(1) (skewed, bounded below).
def sample_returns(context, g):
    normal = 1.0 + 0.5 * torch.randn(context.shape, generator=g, dtype=torch.float64)
    expo = 2.0 - torch.log1p(-torch.rand(context.shape, generator=g, dtype=torch.float64))
    return torch.where(context == 0, normal, expo)


def true_quantiles(tau):
    return torch.stack([1.0 + 0.5 * math.sqrt(2.0) * torch.erfinv(2 * tau - 1), 2.0 - torch.log1p(-tau)])


def train(seed, steps=1500, N=32, batch=256):
    torch.manual_seed(seed)
    g = torch.Generator().manual_seed(1000 + seed)
    head = SplineQuantileHead(2, num_actions=1, num_bins=8).double()
    opt = torch.optim.Adam(head.parameters(), lr=0.02)
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda i: 0.02 ** (i / steps))  # to 4e-4
    tau = (2 * torch.arange(N, dtype=torch.float64) + 1) / (2 * N)  # Eq. 14's midpoints
    for _ in range(steps):
        context = torch.randint(0, 2, (batch,), generator=g)
        z = sample_returns(context, g)                                     # [B]
        q = head(torch.nn.functional.one_hot(context, 2).double(), tau)[:, 0]  # [B, N]
        u = z[:, None] - q                                                  # [B, N]
        loss = (u * (tau - (u < 0).double())).mean()                        # the pinball loss
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
    return head


def w1(head):
    """W1 = integral over tau of |F^-1(tau) - G^-1(tau)|, midpoint rule on 2000 fractions
    (the tails beyond them add under 0.01 for these distributions)."""
    M = 2000
    tau = (2 * torch.arange(M, dtype=torch.float64) + 1) / (2 * M)
    with torch.no_grad():
        q = head(torch.eye(2, dtype=torch.float64), tau)[:, 0]  # [2, M]
    return (q - true_quantiles(tau)).abs().mean(dim=1)


# Measured W1 per context over seeds 0-5 (1,500 Adam steps, batch 256, 2026-12-18): context
# 0 (normal) 0.016-0.030, context 1 (exponential) 0.049-0.077 (its unbounded upper tail is
# what a spline with a small end slope fits worst). The bound leaves 1.5x room over the
# worst seed. For scale: a constant quantile function at each context's mean is at
# W1 0.40 and 0.74, and untrained heads were at 0.18-1.5 and 1.3-2.4.
W1_BOUND = 0.12


@pytest.mark.parametrize("seed", [0, 1])
def test_head_learns_a_known_distribution(seed):
    d = w1(train(seed))
    assert bool((d < W1_BOUND).all()), f"W1 per context {d.tolist()} (bound {W1_BOUND})"


def test_head_shapes_mean_cvar_and_float32():
    head = SplineQuantileHead(5, num_actions=3, num_bins=4)
    x = torch.randn(7, 5)
    tau = torch.tensor([0.1, 0.5, 0.9])
    q = head(x, tau)
    assert q.shape == (7, 3, 3) and q.dtype == torch.float32
    assert bool((q[..., 1:] >= q[..., :-1]).all())
    assert head.mean(x).shape == (7, 3) and head.cvar(x, 0.2).shape == (7, 3)
    assert bool((head.cvar(x, 0.2) <= head.mean(x) + 1e-6).all())
    assert head(torch.randn(2, 4, 5), tau).shape == (2, 4, 3, 3)  # any leading shape
    assert head.params(x).shape == (7, 3, 13)
    head.mean(x).sum().backward()
    assert head.linear.weight.grad is not None and head.linear.weight.grad.abs().sum() > 0
    assert "num_bins=4" in repr(head)


def test_head_matches_the_op_on_its_linear_output():
    head = SplineQuantileHead(4, num_actions=2, num_bins=3, min_bin_width=0.01).double()
    x = torch.randn(5, 4, dtype=torch.float64)
    tau = torch.tensor([0.25, 0.75], dtype=torch.float64)
    p = head.linear(x).view(5, 2, 10)
    assert torch.equal(head(x, tau), splinerl.spline_quantiles(p, tau, min_bin_width=0.01))


def test_head_bad_arguments():
    with pytest.raises(ValueError, match="num_bins must be an integer >= 1, got 0"):
        SplineQuantileHead(4, 2, 0)
    with pytest.raises(TypeError, match="unknown spline option"):
        SplineQuantileHead(4, 2, 3, min_width=0.1)
    head = SplineQuantileHead(4, 2, 3)
    with pytest.raises(ValueError, match=r"features must have shape \[..., 4\], got \[3, 5\]"):
        head(torch.randn(3, 5), torch.tensor([0.5]))
