#!/usr/bin/python3
"""The DQN update of bench/bench_dqn.cpp (BM_DqnUpdate), written in PyTorch-Python.

The reference a PyTorch user compares splinerl's DqnAgent::update() with (issue 19), for
every CartPole preset in configs/cartpole/*.toml, at bench_dqn's sizes: a 4-number
observation, 2 actions, a replay buffer preallocated at agent.replay_capacity and filled
with 4,096 transitions (observations N(0, 0.1^2), action i % 2, reward 1, terminal every
50th), batch agent.batch_size (32), the agent.hidden extractor ([128, 128], ReLU), 20
warm-up updates, one thread. Debian's python3-torch runs the very same
libtorch_cpu.so.1.13 as splinerl, so the difference is what each side does around the
kernels. Install it with `bash scripts/install-deps.sh --bench`.

    /usr/bin/python3 bench/python/bench_dqn_update.py                  # every preset
    /usr/bin/python3 bench/python/bench_dqn_update.py --preset spl --updates 3000
    /usr/bin/python3 bench/python/bench_dqn_update.py --check          # parameters, a fit

Prints one line per preset, `python/<preset>: <median> us/update`: the median over
--repeats runs of --updates updates (after --warmup) of one agent. --check prints each
preset's parameter count against the C++ network's (counted from src/heads/*.cpp) and
fits one fixed batch for a few hundred updates (the loss must fall), then exits.

Each update does what src/agents/dqn.cpp and src/agents/critic.cpp do, read from the
preset's [agent] and [head] sections (splinerl's defaults where a key is absent):

- a uniform sample of batch indices into the preallocated replay tensors, as
  src/replay/replay.cpp does;
- the online network's Train pass at the head's training fractions (fixed midpoints, or
  U[0, 1] drawn anew for every row and pass, or FQF's proposed ones), the taken action's
  samples gathered;
- under no_grad, the target network's Target pass (samples at its own training fractions
  and the mean), a* = argmax of that mean (of the online network's Act-pass mean with
  agent.double_q), and the Bellman target r + gamma (1 - terminal) Z'(s', a*);
- the head's loss (quantile Huber, Eq. 7, kappa head.huber_kappa; Huber for the expected
  head; the unrectified MMD for MM), its mean, zero_grad, backward, the gradient norm
  (splinerl's nets::grad_norm: one norm per parameter tensor, a stack, a norm; or
  clip_grad_norm_ when agent.max_grad_norm > 0), Adam (agent.lr, agent.adam_eps) on the
  extractor and the head's main parameters;
- FQF only: the fraction network's loss (the W1 gradient of losses::fqf_fraction, on the
  detached features, with the quantile network evaluated at the proposed inner fractions
  after the main step) and its own RMSProp step (head.fraction_lr);
- the logged statistics: loss.item(), the gradient norm, FQF's fraction loss, the mean,
  min, max and largest absolute value of the Train pass's values, and the head's own
  diagnostics (FQF's smallest fraction gap; NC-QR's scale mean/max/zero share and beta
  mean; NDQFN's baseline mean and spread mean/max; SPL's alpha mean/max and beta mean),
  each as a .item();
- a hard copy of the online network into the target every agent.target_update_interval
  updates (load_state_dict).

The heads (src/heads/*.cpp) are written as a PyTorch user would write them: nn.Linear
layers, the same outputs and shapes, the same passes. SPL uses the spline of
bench/python/bench_update.py (spline_quantiles, spline_mean: splinerl's
distributions/spline.h in PyTorch operators with autograd, checked against `splinerl
spline-eval` by `bench_update.py --check-spline`), on one Linear(F -> A (3K + 1)) viewed
[B, A, 3K + 1] as src/heads/spl.cpp packs it; its Target pass calls spline_quantiles and
spline_mean, each of which rebuilds the knots (splinerl computes both in one kernel call).
Where this differs from the C++ update (none of it changes the arithmetic):

- fixed fractions (QR's midpoints, IQN's 32 mean fractions) and the cosine embedding's
  frequencies pi i are made once (buffers), where the C++ heads make them in every pass;
- actions are stored as int64 (C++ stores them as float and converts each batch);
- the initial weights come from torch.manual_seed(0) with PyTorch's default nn.Linear
  initialization (the same distribution as LibTorch's, not the same draws);
- value statistics are summed in float32 (C++ converts the values to float64 first).
"""

import argparse
import copy
import math
import os
import statistics
import sys
import time
import tomllib

import torch
import torch.nn as nn
import torch.nn.functional as F

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_update import spline_mean, spline_quantiles  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PRESETS = ["dqn", "qr", "iqn", "fqf", "ncqr", "mm", "ndqfn", "spl", "spl1", "ndqfn1", "spl-rnd", "ndqfn-uni"]
OBS, ACTIONS, FILL = 4, 2, 4096

# splinerl's defaults (include/splinerl/config/agent_config.h, include/splinerl/heads/head.h)
AGENT_DEFAULTS = dict(gamma=0.99, lr=1e-3, adam_eps=1e-8, batch_size=32, replay_capacity=100000,
                      learning_starts=1000, train_every=1, target_update_interval=100, target_update_tau=0.0,
                      max_grad_norm=0.0, double_q=False, risk="mean", risk_after=0, hidden=[128, 128],
                      activation="relu")
HEAD_DEFAULTS = dict(kind="spl", num_quantiles=8, num_bins=8, fractions="default", mean="default", huber_kappa=1.0,
                     embedding_dim=64, mean_fractions=32, fraction_lr=2.5e-9, min_fraction_width=0.0,
                     initial_spread=0.0, float64=False, shift="start")


def load_preset(name):
    with open(os.path.join(ROOT, "configs", "cartpole", name + ".toml"), "rb") as f:
        cfg = tomllib.load(f)
    agent = {**AGENT_DEFAULTS, **cfg.get("agent", {})}
    head = {**HEAD_DEFAULTS, **cfg.get("head", {})}
    # What this reference does not implement (no CartPole preset uses it).
    assert agent["activation"] == "relu" and agent["risk"] == "mean", name
    assert head["mean"] == "default" and head["shift"] == "start" and not head["float64"], name
    assert head["initial_spread"] == 0 and not cfg.get("head", {}).get("spline"), name
    return agent, head


# ------------------------------------------------------------------------------------------
# Losses (src/losses/losses.cpp)
# ------------------------------------------------------------------------------------------


def quantile_huber(pred, taus, target, kappa):
    """Eq. 7: pred [B, N] at taus [B|1, N], target [B, M]; mean over targets, sum over quantiles."""
    delta = target.unsqueeze(1) - pred.unsqueeze(2)  # [B, N, M]
    abs_delta = delta.abs()
    huber = torch.where(abs_delta <= kappa, 0.5 * delta * delta, kappa * (abs_delta - 0.5 * kappa))
    weight = (taus.unsqueeze(2) - (delta.detach() < 0).float()).abs()
    return (weight * huber).mean(2).sum(1)


def mmd_unrectified(pred, target):
    """MMD with the kernel -|x - y| between samples pred [B, N] and target [B, M] -> [B]."""
    def kernel_mean(a, b):
        return -(a.unsqueeze(2) - b.unsqueeze(1)).abs().mean((1, 2))
    return kernel_mean(pred, pred) + kernel_mean(target, target) - 2 * kernel_mean(pred, target)


# ------------------------------------------------------------------------------------------
# Heads (src/heads/*.cpp): features [B, F] -> a distribution for each of A actions
# ------------------------------------------------------------------------------------------


class Samples:
    """One pass's output: values [B, A, N] at taus [B|1, N], the mean [B, A] (Target and Act
    passes), FQF's proposed fractions, and the head's diagnostics (tensors, Train pass)."""

    def __init__(self, values=None, taus=None, mean=None, fractions=None, diagnostics=None):
        self.values, self.taus, self.mean, self.fractions = values, taus, mean, fractions
        self.diagnostics = diagnostics or {}


def midpoints(n):
    return ((torch.arange(n, dtype=torch.float32) + 0.5) / n).unsqueeze(0)  # [1, n]


class Head(nn.Module):
    """Shared parts: the quantile Huber loss, no auxiliary network, one regime of fractions."""

    def __init__(self, cfg, regime="uniform"):
        super().__init__()
        self.N, self.kappa = cfg["num_quantiles"], cfg["huber_kappa"]
        self.random = (regime if cfg["fractions"] == "default" else cfg["fractions"]) == "random"
        self.register_buffer("uniform_taus", midpoints(self.N), persistent=False)

    def training_taus(self, batch):
        return torch.rand(batch, self.N) if self.random else self.uniform_taus

    def loss(self, pred, taus, target):
        return quantile_huber(pred, taus, target, self.kappa)

    def auxiliary_parameters(self):
        return []

    def main_parameters(self):
        aux = {id(p) for p in self.auxiliary_parameters()}
        return [p for p in self.parameters() if id(p) not in aux]


class ExpectedHead(Head):
    def __init__(self, cfg, f, a):
        super().__init__(cfg)
        self.out = nn.Linear(f, a)

    def forward(self, x, pass_):
        q = self.out(x)
        return Samples(q.unsqueeze(-1), mean=q)

    def loss(self, pred, taus, target):
        return F.huber_loss(pred, target, reduction="none", delta=self.kappa).sum(1)


class QrHead(Head):
    def __init__(self, cfg, f, a):
        super().__init__(cfg)
        self.A = a
        self.out = nn.Linear(f, a * self.N)

    def forward(self, x, pass_):
        v = self.out(x).view(x.shape[0], self.A, self.N)
        return Samples(v, self.uniform_taus, mean=None if pass_ == "train" else v.mean(-1))


class MmHead(QrHead):
    """N unordered particles per action (Eq. 9), the unrectified MMD loss."""

    def loss(self, pred, taus, target):
        return mmd_unrectified(pred, target)


class NcqrHead(Head):
    """Eq. 8: theta_i = ReLU(alpha) cumsum(softmax(Omega))_i + beta."""

    def __init__(self, cfg, f, a):
        super().__init__(cfg)
        self.A = a
        self.logits = nn.Linear(f, a * self.N)
        self.scale = nn.Linear(f, a * 2)

    def forward(self, x, pass_):
        B = x.shape[0]
        iota = torch.softmax(self.logits(x).view(B, self.A, self.N), -1).cumsum(-1)
        ab = self.scale(x).view(B, self.A, 2)
        alpha, beta = F.relu(ab[..., 0]), ab[..., 1]
        v = alpha.unsqueeze(-1) * iota + beta.unsqueeze(-1)
        if pass_ != "train":
            return Samples(v, self.uniform_taus, mean=v.mean(-1))
        alpha, beta = alpha.detach(), beta.detach()
        diag = {"scale_mean": alpha.mean(), "scale_max": alpha.max(), "scale_zero": (alpha == 0).float().mean(),
                "beta_mean": beta.mean()}
        return Samples(v, self.uniform_taus, diagnostics=diag)


class CosineQuantileNet(nn.Module):
    """IQN's and FQF's value network: features * ReLU(Linear(cos(pi i tau))) -> a value per action."""

    def __init__(self, embedding_dim, f, a):
        super().__init__()
        self.embed = nn.Linear(embedding_dim, f)
        self.out = nn.Linear(f, a)
        self.register_buffer("freqs", torch.arange(embedding_dim, dtype=torch.float32) * math.pi, persistent=False)

    def forward(self, x, taus):  # x [B, F], taus [B|1, T] -> [B, A, T]
        phi = F.relu(self.embed(torch.cos(taus.unsqueeze(-1) * self.freqs)))  # [B|1, T, F]
        return self.out(x.unsqueeze(1) * phi).permute(0, 2, 1)


class IqnHead(Head):
    def __init__(self, cfg, f, a):
        super().__init__(cfg, regime="random")
        self.net = CosineQuantileNet(cfg["embedding_dim"], f, a)
        self.register_buffer("mean_taus", midpoints(cfg["mean_fractions"]), persistent=False)

    def forward(self, x, pass_):
        s = Samples()
        if pass_ != "act":
            s.taus = self.training_taus(x.shape[0])
            s.values = self.net(x, s.taus)
        if pass_ != "train":
            s.mean = self.net(x, self.mean_taus).mean(-1)
        return s


class FqfHead(Head):
    """Fractions proposed per state (softmax, cumsum) from the detached features; values at
    their midpoints through the cosine embedding; the proposal has its own loss and RMSProp."""

    def __init__(self, cfg, f, a):
        super().__init__(cfg)
        self.min_width = cfg["min_fraction_width"]
        self.proposal = nn.Linear(f, self.N)
        self.net = CosineQuantileNet(cfg["embedding_dim"], f, a)

    def propose(self, x):  # [B, N + 1]: 0 = tau_0 < ... < tau_N = 1
        p = torch.softmax(self.proposal(x.detach()), -1)
        if self.min_width > 0:
            p = self.min_width + (1 - self.min_width * self.N) * p
        inner = p.cumsum(-1)[:, :-1]
        return torch.cat([torch.zeros(x.shape[0], 1), inner, torch.ones(x.shape[0], 1)], -1)

    def forward(self, x, pass_):
        fractions = self.propose(x)
        f = fractions.detach()
        taus = 0.5 * (f[:, :-1] + f[:, 1:])
        values = self.net(x, taus)
        if pass_ == "train":
            return Samples(values, taus, fractions=fractions,
                           diagnostics={"fraction_gap_min": (f[:, 1:] - f[:, :-1]).min()})
        return Samples(values, taus, mean=(values * (f[:, 1:] - f[:, :-1]).unsqueeze(1)).sum(-1))

    def auxiliary_parameters(self):
        return list(self.proposal.parameters())

    def auxiliary_loss(self, x, actions, train):
        """FQF's W1 gradient for the proposed fractions (losses::fqf_fraction) -> [B]."""
        idx = actions.view(-1, 1, 1)
        hats = train.values.detach().gather(1, idx.expand(-1, 1, self.N)).squeeze(1)
        with torch.no_grad():
            at_inner = self.net(x, train.fractions.detach()[:, 1:-1])
            inner = at_inner.gather(1, idx.expand(-1, 1, self.N - 1)).squeeze(1)
        grad = 2 * inner - hats[:, 1:] - hats[:, :-1]
        return (grad * train.fractions[:, 1:-1]).sum(1)


class NdqfnHead(Head):
    """A piecewise-linear quantile function on K uniform knots: a baseline plus K softplus
    increments; the exact mean by trapezoids."""

    def __init__(self, cfg, f, a):
        super().__init__(cfg, regime="random")
        self.A, self.K = a, cfg["num_bins"]
        self.out = nn.Linear(f, a * (self.K + 1))

    def interpolate(self, y, t):  # knots y [B, A, K + 1] at t [B|1, T] -> [B, A, T]
        pos = t * self.K
        lo = pos.floor().clamp(0, self.K - 1)
        frac = (pos - lo).unsqueeze(1)
        idx = lo.long().unsqueeze(1).expand(y.shape[0], self.A, t.shape[-1])
        y0, y1 = y.gather(-1, idx), y.gather(-1, idx + 1)
        return y0 + frac * (y1 - y0)

    def forward(self, x, pass_):
        o = self.out(x).view(x.shape[0], self.A, self.K + 1)
        base = o[..., :1]
        y = torch.cat([base, base + F.softplus(o[..., 1:]).cumsum(-1)], -1)
        s = Samples()
        if pass_ == "train":
            yd = y.detach()
            spread = yd[..., -1] - yd[..., 0]
            s.diagnostics = {"baseline_mean": yd[..., 0].mean(), "spread_mean": spread.mean(),
                             "spread_max": spread.max()}
        if pass_ != "act":
            s.taus = self.training_taus(x.shape[0])
            s.values = self.interpolate(y, s.taus)
        if pass_ != "train":
            s.mean = 0.5 * (y[..., :-1] + y[..., 1:]).mean(-1)
        return s


class SplHead(Head):
    """SPL-DQN: the Knots Logit and Bin Scale Networks as one Linear(F -> A (3K + 1)), viewed
    [B, A, 3K + 1] (3K - 1 knot logits, then alpha, beta), through bench_update.py's spline."""

    def __init__(self, cfg, f, a):
        super().__init__(cfg)
        self.A, self.K = a, cfg["num_bins"]
        self.out = nn.Linear(f, a * (3 * self.K + 1))

    def forward(self, x, pass_):
        K = self.K
        v = self.out(x).view(x.shape[0], self.A, 3 * K + 1)
        if pass_ == "act":
            return Samples(mean=spline_mean(v, K))
        taus = self.training_taus(x.shape[0])
        query = taus.unsqueeze(1) if self.random else taus[0]  # [B, 1, N] or [N]
        s = Samples(spline_quantiles(v, K, query), taus)
        if pass_ == "train":
            alpha, beta = v[..., 3 * K - 1].detach(), v[..., 3 * K].detach()
            s.diagnostics = {"alpha_mean": alpha.mean(), "alpha_max": alpha.max(), "beta_mean": beta.mean()}
        else:
            s.mean = spline_mean(v, K)
        return s


HEADS = {"expected": ExpectedHead, "qr": QrHead, "iqn": IqnHead, "fqf": FqfHead, "ncqr": NcqrHead, "mm": MmHead,
         "ndqfn": NdqfnHead, "spl": SplHead}


# ------------------------------------------------------------------------------------------
# The agent (src/agents/dqn.cpp, src/agents/critic.cpp, src/replay/replay.cpp)
# ------------------------------------------------------------------------------------------


def mlp(sizes):
    layers = []
    for a, b in zip(sizes[:-1], sizes[1:]):
        layers += [nn.Linear(a, b), nn.ReLU()]
    return nn.Sequential(*layers)


class QNetwork(nn.Module):
    def __init__(self, hidden, head_cfg):
        super().__init__()
        self.body = mlp([OBS] + list(hidden))
        self.head = HEADS[head_cfg["kind"]](head_cfg, hidden[-1], ACTIONS)

    def forward(self, obs, pass_):
        return self.head(self.body(obs), pass_)


class Replay:
    """Preallocated tensors; a batch is a uniform sample of indices into the filled part."""

    def __init__(self, capacity):
        self.obs = torch.zeros(capacity, OBS)
        self.next_obs = torch.zeros(capacity, OBS)
        self.actions = torch.zeros(capacity, dtype=torch.long)
        self.rewards = torch.zeros(capacity)
        self.terminated = torch.zeros(capacity)
        self.capacity, self.size, self.pos = capacity, 0, 0

    def add(self, obs, action, reward, next_obs, terminated):
        i = self.pos
        self.obs[i], self.actions[i], self.rewards[i] = obs, action, reward
        self.next_obs[i], self.terminated[i] = next_obs, float(terminated)
        self.pos = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, n):
        i = torch.randint(0, self.size, (n,))
        return self.obs[i], self.actions[i], self.rewards[i], self.next_obs[i], self.terminated[i]


def grad_norm(params):
    """splinerl's nets::grad_norm: the L2 norm of all gradients."""
    norms = [p.grad.norm() for p in params if p.grad is not None]
    return torch.stack(norms).norm().item() if norms else 0.0


class DqnAgent:
    def __init__(self, agent_cfg, head_cfg):
        self.cfg = agent_cfg
        self.online = QNetwork(agent_cfg["hidden"], head_cfg)
        self.target = copy.deepcopy(self.online)
        self.target.requires_grad_(False)
        self.main_params = list(self.online.body.parameters()) + self.online.head.main_parameters()
        self.optimizer = torch.optim.Adam(self.main_params, lr=agent_cfg["lr"], eps=agent_cfg["adam_eps"])
        aux = self.online.head.auxiliary_parameters()
        self.aux_optimizer = torch.optim.RMSprop(aux, lr=head_cfg["fraction_lr"]) if aux else None
        self.replay = Replay(agent_cfg["replay_capacity"])
        self.updates = 0

    def observe(self, obs, action, reward, next_obs, terminated):
        self.replay.add(obs, action, reward, next_obs, terminated)

    @torch.no_grad()
    def td_target(self, rewards, terminated, next_obs):
        nxt = self.target(next_obs, "target")
        chooser = self.online(next_obs, "act").mean if self.cfg["double_q"] else nxt.mean
        B, _, M = nxt.values.shape
        best = chooser.argmax(1).view(B, 1, 1).expand(B, 1, M)
        z = nxt.values.gather(1, best).squeeze(1)
        return rewards.unsqueeze(1) + self.cfg["gamma"] * (1 - terminated).unsqueeze(1) * z

    def update(self, batch=None):
        obs, actions, rewards, next_obs, terminated = batch or self.replay.sample(self.cfg["batch_size"])
        B = obs.shape[0]
        head = self.online.head
        features = self.online.body(obs)
        train = head(features, "train")
        N = train.values.shape[-1]
        pred = train.values.gather(1, actions.view(B, 1, 1).expand(B, 1, N)).squeeze(1)
        target = self.td_target(rewards, terminated, next_obs)

        loss = head.loss(pred, train.taus, target).mean()
        self.optimizer.zero_grad()
        loss.backward()
        if self.cfg["max_grad_norm"] > 0:
            norm = nn.utils.clip_grad_norm_(self.main_params, self.cfg["max_grad_norm"]).item()
        else:
            norm = grad_norm(self.main_params)
        self.optimizer.step()
        stats = {"loss": loss.item(), "grad_norm": norm}

        if self.aux_optimizer is not None:
            aux_loss = head.auxiliary_loss(features.detach(), actions, train).mean()
            self.aux_optimizer.zero_grad()
            aux_loss.backward()
            self.aux_optimizer.step()
            stats["aux_loss"] = aux_loss.item()

        values = train.values.detach()
        stats["q_mean"] = values.mean().item()
        stats["q_min"] = values.min().item()
        stats["q_max"] = values.max().item()
        stats["q_absmax"] = values.abs().max().item()
        for name, value in train.diagnostics.items():
            stats[name] = value.item()

        self.updates += 1
        if self.cfg["target_update_tau"] > 0:
            with torch.no_grad():
                for t, o in zip(self.target.parameters(), self.online.parameters()):
                    t.mul_(1 - self.cfg["target_update_tau"]).add_(o, alpha=self.cfg["target_update_tau"])
        elif self.updates % self.cfg["target_update_interval"] == 0:
            self.target.load_state_dict(self.online.state_dict())
        return stats


def make_agent(preset):
    torch.manual_seed(0)
    agent = DqnAgent(*load_preset(preset))
    for i in range(FILL):  # bench_dqn.cpp's replay contents
        agent.observe(0.1 * torch.randn(OBS), i % 2, 1.0, 0.1 * torch.randn(OBS), i % 50 == 0)
    return agent


# ------------------------------------------------------------------------------------------
# Checks and timing
# ------------------------------------------------------------------------------------------

# The C++ networks' parameter counts at these sizes (4 inputs, [128, 128], A = 2), from
# src/nets/mlp.cpp and src/heads/*.cpp: extractor (4 + 1) 128 + (128 + 1) 128 = 17,152, plus
# expected Linear(128, A); qr and mm Linear(128, A N); ncqr Linear(128, A N) and
# Linear(128, 2A); ndqfn Linear(128, A (K + 1)); spl Linear(128, A (3K + 1)); iqn
# Linear(E, 128) and Linear(128, A); fqf those and the proposal Linear(128, N).
def cpp_parameter_count(head):
    A, N, K, E, F_ = ACTIONS, head["num_quantiles"], head["num_bins"], head["embedding_dim"], 128
    lin = lambda i, o: (i + 1) * o  # noqa: E731
    body = lin(OBS, 128) + lin(128, 128)
    k = head["kind"]
    extra = {"expected": lin(F_, A), "qr": lin(F_, A * N), "mm": lin(F_, A * N),
             "ncqr": lin(F_, A * N) + lin(F_, 2 * A), "ndqfn": lin(F_, A * (K + 1)), "spl": lin(F_, A * (3 * K + 1)),
             "iqn": lin(E, F_) + lin(F_, A), "fqf": lin(E, F_) + lin(F_, A) + lin(F_, N)}[k]
    return body + extra


def check(presets, fit_updates):
    ok = True
    for p in presets:
        agent_cfg, head_cfg = load_preset(p)
        assert agent_cfg["hidden"] == [128, 128]
        agent = make_agent(p)
        n_py = sum(t.numel() for t in agent.online.parameters())
        n_cpp = cpp_parameter_count(head_cfg)
        # A fixed batch, fitted with the target network never copied (a fixed target): the loss must fall.
        torch.manual_seed(1)
        batch = agent.replay.sample(agent_cfg["batch_size"])
        agent.cfg = {**agent.cfg, "target_update_interval": 10 ** 9}
        first = [agent.update(batch)["loss"] for _ in range(10)]
        for _ in range(fit_updates - 20):
            agent.update(batch)
        last = [agent.update(batch)["loss"] for _ in range(10)]
        a, b = statistics.mean(first), statistics.mean(last)
        good = n_py == n_cpp and b < a
        ok &= good
        print(f"{p}: parameters {n_py} (C++ {n_cpp}); loss on one fixed batch, mean of updates 1-10 {a:.4g}, "
              f"{fit_updates - 9}-{fit_updates} {b:.4g} {'ok' if good else 'FAIL'}", flush=True)
    return ok


def bench(preset, updates, warmup, repeats):
    agent = make_agent(preset)
    for _ in range(warmup):
        agent.update()
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(updates):
            agent.update()
        runs.append((time.perf_counter() - t0) / updates * 1e6)
    return statistics.median(runs), runs


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--preset", choices=PRESETS, help="one preset (default: all)")
    p.add_argument("--updates", type=int, default=2000)
    p.add_argument("--warmup", type=int, default=20)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--check", action="store_true",
                   help="compare parameter counts with the C++ networks, fit one fixed batch, and exit")
    p.add_argument("--fit-updates", type=int, default=300, help="updates of --check's fit (default 300)")
    args = p.parse_args()
    if args.updates < 1 or args.repeats < 1 or args.warmup < 0 or args.fit_updates < 30:
        p.error("--updates and --repeats must be >= 1, --warmup >= 0, --fit-updates >= 30")
    torch.set_num_threads(args.threads)
    presets = [args.preset] if args.preset else PRESETS
    if args.check:
        sys.exit(0 if check(presets, args.fit_updates) else 1)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} thread(s), {args.updates} updates x {args.repeats}")
    for preset in presets:
        med, runs = bench(preset, args.updates, args.warmup, args.repeats)
        print(f"python/{preset}: {med:.1f} us/update (runs: {', '.join(f'{r:.1f}' for r in runs)})", flush=True)


if __name__ == "__main__":
    main()
