#!/usr/bin/python3
"""The DDPG and SAC updates of bench/bench_agents.cpp, written in PyTorch-Python.

The reference a PyTorch user compares splinerl with: the same update (same networks, batch,
losses, optimizers, target updates and logged statistics) as splinerl's DdpgAgent::update
and SacAgent::update with the configs/ddpg and configs/sac presets, at the HalfCheetahBullet
sizes (26-number observation, 6-number action), one thread, batches sampled from a replay
buffer of 10,000 random transitions. Debian's python3-torch runs the very same
libtorch_cpu.so.1.13 as splinerl, so the difference is what each side does around the
kernels. Install it with `bash scripts/install-deps.sh --bench`.

    /usr/bin/python3 bench/python/bench_update.py                    # every combination
    /usr/bin/python3 bench/python/bench_update.py --agent ddpg --head spl --updates 3000
    /usr/bin/python3 bench/python/bench_update.py --check-spline build/splinerl

Prints one line per combination: median microseconds per update over --repeats runs of
--updates updates (after --warmup). --check-spline compares this file's spline quantiles
and exact mean with `splinerl spline-eval` on random logits and exits non-zero when they
differ by more than 1e-5.

The SPL head here is the spline of splinerl's distributions/spline.h written with PyTorch
operators (autograd for the backward): Eq. 12-13 knots, Eq. 11 inside a bin, the exact mean
from the closed-form bin integral (an atanh or atan term per bin, a series where the bin is
nearly linear), with splinerl's defaults (minimum width, height and derivative 1e-3, end
derivatives 1e-3, derivatives relative to the range, range exp(alpha)).
"""

import argparse
import json
import math
import statistics
import subprocess
import sys
import time

import torch
import torch.nn as nn
import torch.nn.functional as F

OBS, ACT, FILL = 26, 6, 10000

# ------------------------------------------------------------------------------------------
# Spline quantile function (Eq. 11-13)
# ------------------------------------------------------------------------------------------

MIN_W = MIN_H = MIN_D = BOUND_D = 1e-3
MOMENTS = [1.0, 1 / 6, 1 / 30, 1 / 140, 1 / 630, 1 / 2772, 1 / 12012]  # integral of u^n, u = t(1-t)


def spline_knots(v, K):
    """Packed logits v [..., 3K+1] -> knots x, y in [0, 1] and derivatives d [..., K+1], range, shift."""
    w = MIN_W + (1 - K * MIN_W) * torch.softmax(v[..., :K], -1)
    h = MIN_H + (1 - K * MIN_H) * torch.softmax(v[..., K:2 * K], -1)
    zeros = torch.zeros_like(w[..., :1])
    ones = torch.ones_like(zeros)
    x = torch.cat([zeros, torch.cumsum(w, -1)[..., :-1], ones], -1)  # tau_K = 1 exactly
    y = torch.cat([zeros, torch.cumsum(h, -1)[..., :-1], ones], -1)
    bound = torch.full_like(zeros, BOUND_D)
    d = torch.cat([bound, MIN_D + F.softplus(v[..., 2 * K:3 * K - 1]), bound], -1)
    return x, y, d, torch.exp(v[..., 3 * K - 1]), v[..., 3 * K]


def spline_quantiles(v, K, tau):
    """Quantiles [..., N] at tau [N] of the splines with packed logits v [..., 3K+1]."""
    x, y, d, scale, shift = spline_knots(v, K)
    t = tau.expand(*x.shape[:-1], tau.shape[-1]).contiguous()
    k = torch.searchsorted(x[..., 1:K].contiguous(), t, right=True)  # bin index
    x0, x1 = x.gather(-1, k), x.gather(-1, k + 1)
    y0, y1 = y.gather(-1, k), y.gather(-1, k + 1)
    d0, d1 = d.gather(-1, k), d.gather(-1, k + 1)
    W, H = x1 - x0, y1 - y0
    g = H / W
    th = ((t - x0) / W).clamp(0.0, 1.0)
    u = th * (1 - th)
    f = y0 + H * (g * th * th + d0 * u) / (g + (d0 + d1 - 2 * g) * u)
    return scale.unsqueeze(-1) * f + shift.unsqueeze(-1)


def spline_mean(v, K):
    """The exact integral of the quantile function over [0, 1], [...]."""
    x, y, d, scale, shift = spline_knots(v, K)
    W, H = x[..., 1:] - x[..., :-1], y[..., 1:] - y[..., :-1]
    g = H / W
    d0, d1 = d[..., :-1], d[..., 1:]
    c = d0 + d1 - 2 * g
    series = c.abs() < 1e-2 * g
    # Series in z = c / g near c = 0: G = sum (-z)^n m_n, S = sum_{n>=1} (-z)^(n-1) m_n.
    z = torch.where(series, c / g, torch.zeros_like(c))
    Gs = torch.zeros_like(z)
    for m in reversed(MOMENTS):
        Gs = m - z * Gs
    Ss = torch.zeros_like(z)
    for m in reversed(MOMENTS[1:]):
        Ss = m - z * Ss
    phi_series = 0.5 * Gs + (d0 / g - 1) * Ss
    # Closed form: J0 = integral of 1 / (g + c u); c > 0 an atanh (as log1p), c < 0 an atan.
    # Each branch gets safe arguments where it is not selected, so no NaN reaches a gradient.
    pos = (c > 0) & ~series
    neg = (c < 0) & ~series
    cp = torch.where(pos, c, g)
    Ap = g + 0.25 * cp
    sp = torch.sqrt(cp / Ap)
    J0p = torch.log1p(sp * Ap * (2 + sp) * (0.5 / g)) / (Ap * sp)
    cn = torch.where(neg, c, -g)
    An = g + 0.25 * cn
    sn = torch.sqrt(-cn / An)
    J0n = 2 * torch.atan(0.5 * sn) / (An * sn)
    J0 = torch.where(pos, J0p, J0n)
    cc = torch.where(pos, cp, cn)
    G = g * J0
    phi_closed = 0.5 * G + (d0 - g) * (1 - G) / cc
    phi = torch.where(series, phi_series, phi_closed)
    return scale * (W * (y[..., :-1] + H * phi)).sum(-1) + shift


def check_spline(binary):
    """This file's spline against `splinerl spline-eval` on random logits."""
    torch.manual_seed(0)
    K, rows = 8, 16
    v = torch.randn(rows, 3 * K + 1, dtype=torch.float64) * 2
    v[:, 3 * K - 1] = torch.randn(rows, dtype=torch.float64)
    tau = torch.tensor([0.0, 0.01, 0.1, 0.3, 0.5, 0.77, 0.99, 1.0], dtype=torch.float64)
    request = {"width_logits": v[:, :K].tolist(), "height_logits": v[:, K:2 * K].tolist(),
               "derivative_logits": v[:, 2 * K:3 * K - 1].tolist(), "log_scale": v[:, 3 * K - 1].tolist(),
               "shift": v[:, 3 * K].tolist(), "tau": tau.tolist()}
    out = subprocess.run([binary, "spline-eval"], input=json.dumps(request), capture_output=True, text=True,
                         check=True)
    ref = json.loads(out.stdout)
    q = spline_quantiles(v, K, tau)
    m = spline_mean(v, K)
    dq = (q - torch.tensor(ref["quantiles"], dtype=torch.float64)).abs().max().item()
    dm = (m - torch.tensor(ref["mean"], dtype=torch.float64)).abs().max().item()
    print(f"spline check against {binary} spline-eval: max |quantile difference| {dq:.2e}, "
          f"max |mean difference| {dm:.2e} over {rows} splines (K = {K})")
    return dq < 1e-5 and dm < 1e-5


# ------------------------------------------------------------------------------------------
# Networks and heads (the presets' critics have one output distribution: the action is an input)
# ------------------------------------------------------------------------------------------


def mlp(sizes):
    layers = []
    for a, b in zip(sizes[:-1], sizes[1:]):
        layers += [nn.Linear(a, b), nn.ReLU()]
    return nn.Sequential(*layers)


class ExpectedHead(nn.Module):
    def __init__(self, f, n):
        super().__init__()
        self.out = nn.Linear(f, 1)

    def train_values(self, x):  # [B, 1]
        return self.out(x)

    target_values = train_values

    def mean(self, x):  # [B]
        return self.out(x).squeeze(-1)

    def loss(self, pred, target):  # Huber, kappa 1
        return F.huber_loss(pred, target, reduction="none", delta=1.0).sum(1)


def quantile_huber(pred, taus, target):
    """Eq. 7: pred [B, N] at taus [N], target [B, M]; mean over targets, sum over quantiles."""
    delta = target.detach().unsqueeze(1) - pred.unsqueeze(2)
    a = delta.abs()
    huber = torch.where(a <= 1.0, 0.5 * delta * delta, a - 0.5)
    weight = (taus.view(1, -1, 1) - (delta.detach() < 0).float()).abs()
    return (weight * huber).mean(2).sum(1)


class QrHead(nn.Module):
    def __init__(self, f, n):
        super().__init__()
        self.out = nn.Linear(f, n)
        self.taus = (torch.arange(n, dtype=torch.float32) + 0.5) / n

    def train_values(self, x):
        return self.out(x)

    target_values = train_values

    def mean(self, x):
        return self.out(x).mean(-1)

    def loss(self, pred, target):
        return quantile_huber(pred, self.taus, target)


class SplHead(nn.Module):
    def __init__(self, f, n, K=32):
        super().__init__()
        self.K = K
        self.out = nn.Linear(f, 3 * K + 1)  # knot logits and (alpha, beta) in one layer
        self.taus = (torch.arange(n, dtype=torch.float32) + 0.5) / n

    def train_values(self, x):
        return spline_quantiles(self.out(x), self.K, self.taus)

    target_values = train_values

    def mean(self, x):
        return spline_mean(self.out(x), self.K)

    def loss(self, pred, target):
        return quantile_huber(pred, self.taus, target)


HEADS = {"expected": ExpectedHead, "qr": QrHead, "spl": SplHead}


class Critic(nn.Module):
    def __init__(self, head, hidden):
        super().__init__()
        self.body = mlp([OBS + ACT] + hidden)
        self.head = HEADS[head](hidden[-1], 32)

    def features(self, obs, act):
        return self.body(torch.cat([obs, act], 1))


def grad_norm(params):
    return torch.norm(torch.stack([p.grad.norm() for p in params if p.grad is not None])).item()


def soft_update(target, online, tau):
    with torch.no_grad():
        for t, o in zip(target.parameters(), online.parameters()):
            t.mul_(1 - tau).add_(o, alpha=tau)


def value_summary(v):
    v = v.detach()
    return v.mean().item(), v.min().item(), v.max().item()


class Replay:
    def __init__(self, gen):
        self.obs = torch.randn(FILL, OBS, generator=gen)
        self.next_obs = torch.randn(FILL, OBS, generator=gen)
        self.act = torch.rand(FILL, ACT, generator=gen) * 2 - 1
        self.rew = torch.randn(FILL, generator=gen)
        self.done = (torch.arange(FILL) % 200 == 199).float()
        self.gen = gen

    def sample(self, n):
        i = torch.randint(0, FILL, (n,), generator=self.gen)
        return self.obs[i], self.act[i], self.rew[i], self.next_obs[i], self.done[i]


# ------------------------------------------------------------------------------------------
# DDPG (configs/ddpg/*.toml; Algorithm 1)
# ------------------------------------------------------------------------------------------


class Ddpg:
    def __init__(self, head):
        hidden = [400, 300]
        self.actor = nn.Sequential(mlp([OBS] + hidden), nn.Linear(hidden[-1], ACT), nn.Tanh())
        self.target_actor = nn.Sequential(mlp([OBS] + hidden), nn.Linear(hidden[-1], ACT), nn.Tanh())
        self.target_actor.load_state_dict(self.actor.state_dict())
        self.critic, self.target_critic = Critic(head, hidden), Critic(head, hidden)
        self.target_critic.load_state_dict(self.critic.state_dict())
        for p in list(self.target_actor.parameters()) + list(self.target_critic.parameters()):
            p.requires_grad_(False)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=1e-4)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=1e-3, weight_decay=1e-2)
        self.replay = Replay(torch.Generator().manual_seed(1))

    def update(self):
        obs, act, rew, next_obs, done = self.replay.sample(64)
        # Critic: the head's loss towards r + gamma (1 - done) Z'(s', mu'(s')).
        feats = self.critic.features(obs, act)
        pred = self.critic.head.train_values(feats)
        with torch.no_grad():
            tc = self.target_critic
            nxt = tc.head.target_values(tc.features(next_obs, self.target_actor(next_obs)))
            target = rew.unsqueeze(1) + 0.99 * (1 - done).unsqueeze(1) * nxt
        loss = self.critic.head.loss(pred, target).mean()
        self.critic_opt.zero_grad()
        loss.backward()
        norm = grad_norm(self.critic.parameters())
        self.critic_opt.step()
        stats = [loss.item(), norm, *value_summary(pred)]
        # Actor: maximize the critic's mean at (s, mu(s)).
        q = self.critic.head.mean(self.critic.features(obs, self.actor(obs)))
        actor_loss = -q.mean()
        self.actor_opt.zero_grad()
        actor_loss.backward()
        self.actor_opt.step()
        stats.append(actor_loss.item())
        soft_update(self.target_critic, self.critic, 0.001)
        soft_update(self.target_actor, self.actor, 0.001)
        return stats


# ------------------------------------------------------------------------------------------
# SAC (configs/sac/*.toml, agent.variant = "paper": Algorithms 4-6, a value network V)
# ------------------------------------------------------------------------------------------


class GaussianActor(nn.Module):
    def __init__(self, hidden):
        super().__init__()
        self.body = mlp([OBS] + hidden)
        self.mu = nn.Linear(hidden[-1], ACT)
        self.log_std = nn.Linear(hidden[-1], ACT)

    def sample(self, obs):
        h = self.body(obs)
        mu, log_std = self.mu(h), self.log_std(h).clamp(-20, 2)
        eps = torch.randn_like(mu)
        u = mu + log_std.exp() * eps
        log_normal = (-0.5 * eps.pow(2) - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)
        correction = (2 * (math.log(2) - u - F.softplus(-2 * u))).sum(-1)  # log(1 - tanh(u)^2)
        return torch.tanh(u), log_normal - correction


class Sac:
    def __init__(self, head):
        hidden = [256, 256]
        self.actor = GaussianActor(hidden)
        self.critics = [Critic(head, hidden) for _ in range(2)]
        self.value = nn.Sequential(mlp([OBS] + hidden), nn.Linear(hidden[-1], 1))
        self.target_value = nn.Sequential(mlp([OBS] + hidden), nn.Linear(hidden[-1], 1))
        self.target_value.load_state_dict(self.value.state_dict())
        for p in self.target_value.parameters():
            p.requires_grad_(False)
        self.log_alpha = torch.zeros(1, requires_grad=True)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=3e-3)
        self.critic_opts = [torch.optim.Adam(c.parameters(), lr=3e-3) for c in self.critics]
        self.value_opt = torch.optim.Adam(self.value.parameters(), lr=3e-3)
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=3e-3)
        self.target_entropy = -float(ACT)
        self.replay = Replay(torch.Generator().manual_seed(1))

    def min_mean(self, obs, act):
        return torch.min(*[c.head.mean(c.features(obs, act)) for c in self.critics])

    def update(self):
        obs, act, rew, next_obs, done = self.replay.sample(64)
        alpha = self.log_alpha.exp().item()
        # Value network towards min_i E[Z_i(s, a~pi)] - alpha log pi (Algorithm 4 line 10).
        with torch.no_grad():
            a, logp = self.actor.sample(obs)
            v_target = self.min_mean(obs, a) - alpha * logp
        value_loss = 0.5 * (self.value(obs).squeeze(-1) - v_target).pow(2).mean()
        self.value_opt.zero_grad()
        value_loss.backward()
        self.value_opt.step()
        # Critics towards r + gamma (1 - done) V'(s') (line 11).
        with torch.no_grad():
            target = rew.unsqueeze(1) + 0.99 * (1 - done).unsqueeze(1) * self.target_value(next_obs)
        stats = []
        for i, (c, opt) in enumerate(zip(self.critics, self.critic_opts)):
            pred = c.head.train_values(c.features(obs, act))
            loss = c.head.loss(pred, target).mean()
            opt.zero_grad()
            loss.backward()
            norm = grad_norm(c.parameters())
            opt.step()
            stats.append(loss.item())
            if i == 0:
                stats += [norm, *value_summary(pred)]
        # Policy through the updated critics (line 12), then the temperature.
        a, logp = self.actor.sample(obs)
        actor_loss = (alpha * logp - self.min_mean(obs, a)).mean()
        self.actor_opt.zero_grad()
        actor_loss.backward()
        self.actor_opt.step()
        alpha_loss = -(self.log_alpha * (logp.detach() + self.target_entropy)).mean()
        self.alpha_opt.zero_grad()
        alpha_loss.backward()
        self.alpha_opt.step()
        soft_update(self.target_value, self.value, 0.005)
        stats += [value_loss.item(), actor_loss.item(), -logp.detach().mean().item()]
        return stats


AGENTS = {"ddpg": Ddpg, "sac": Sac}
COMBOS = [("ddpg", "expected"), ("ddpg", "qr"), ("ddpg", "spl"), ("sac", "expected"), ("sac", "qr"), ("sac", "spl")]


def bench(agent, head, updates, warmup, repeats):
    torch.manual_seed(0)
    a = AGENTS[agent](head)
    for _ in range(warmup):
        a.update()
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(updates):
            a.update()
        runs.append((time.perf_counter() - t0) / updates * 1e6)
    return statistics.median(runs), runs


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--agent", choices=sorted(AGENTS))
    p.add_argument("--head", choices=sorted(HEADS))
    p.add_argument("--updates", type=int, default=2000)
    p.add_argument("--warmup", type=int, default=100)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--check-spline", metavar="SPLINERL", help="compare the spline with SPLINERL spline-eval and exit")
    args = p.parse_args()
    if args.check_spline:
        sys.exit(0 if check_spline(args.check_spline) else 1)
    if args.updates < 1 or args.repeats < 1 or args.warmup < 0:
        p.error("--updates and --repeats must be >= 1, --warmup >= 0")
    torch.set_num_threads(args.threads)
    combos = [(g, h) for g, h in COMBOS if (args.agent in (None, g)) and (args.head in (None, h))]
    if not combos:
        p.error(f"no benchmark for agent {args.agent} with head {args.head}")
    print(f"torch {torch.__version__}, {torch.get_num_threads()} thread(s), {args.updates} updates x {args.repeats}")
    for agent, head in combos:
        med, runs = bench(agent, head, args.updates, args.warmup, args.repeats)
        print(f"python/{agent}/{head}: {med:.1f} us/update (runs: {', '.join(f'{r:.1f}' for r in runs)})", flush=True)


if __name__ == "__main__":
    main()
