"""A trained run directory from Python: its config, policy, critic and logs.

    run = splinerl.load_run("runs/spl-1")            # checkpoints/latest.pt; or "best"
    run.config["agent"]["lr"]                         # the resolved config.toml, as a dict
    run.episodes["return"], run.episodes["running_score"]   # episodes.csv as NumPy
    a = run.act(obs)                                  # the evaluation policy (greedy)
    q = run.quantiles(obs, taus=np.linspace(0.05, 0.95, 19))  # [B, A, T] critic quantiles

The config and the policy come from the same library code as `splinerl eval`, `quantiles`
and `values` (train::load_run): the checkpoint's checksum is verified, and a missing or
damaged run is refused with the C++ message.
"""
import csv
import json
import os
import tomllib

import numpy as np
import torch

from . import _C
from .envs import make_env

# Columns of the logs that hold whole numbers (trainer.h); every other column is float64.
_INTEGER_COLUMNS = {"episode", "steps", "total_steps", "updates"}


def read_csv_log(path):
    """A CSV log of a run (episodes.csv, eval.csv) as a NumPy structured array, one field per
    column: int64 for the counters (episode, steps, total_steps, updates), float64 for the
    rest, each number exactly as written (the trainer writes them with round-trip
    precision). Raises ValueError naming the file, line and column of a cell that is not a
    number."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        raise ValueError(f"{path}: empty file (expected a header line)")
    header = rows[0]
    types = [np.int64 if name in _INTEGER_COLUMNS else np.float64 for name in header]
    data = np.zeros(len(rows) - 1, dtype=[(name, t) for name, t in zip(header, types)])
    for i, row in enumerate(rows[1:]):
        if len(row) != len(header):
            raise ValueError(f"{path}, line {i + 2}: {len(row)} cells, but the header has {len(header)}")
        for name, t, cell in zip(header, types, row):
            try:
                data[i][name] = int(cell) if t is np.int64 else float(cell)
            except ValueError:
                raise ValueError(f"{path}, line {i + 2}: {name} is {cell!r}, not a number") from None
    return data


class Run:
    """A loaded run (see load_run). Attributes:
        dir          the run directory
        checkpoint   "latest" or "best"
        episode      the episode the checkpoint was written at
        config       the resolved configuration (config.toml as the library reads it), a dict
        config_toml  the same as TOML text
        env_name, env_options   the task and its options (make_env() builds it)
        episodes     episodes.csv as a NumPy structured array (read_csv_log)
        evals        eval.csv likewise, or None for runs without evaluations
        summary      summary.json as a dict, or None for a run still training or cut off
    """

    def __init__(self, run_dir, checkpoint, core):
        self.dir = os.fspath(run_dir)
        self.checkpoint = checkpoint
        self._core = core
        self.episode = core.episode
        self.config_toml = core.config_toml
        self.config = tomllib.loads(self.config_toml)
        self.env_name = core.env_name
        self.env_options = dict(core.env_options)
        self.agent = core.agent_name
        self.discount = core.discount
        self.episodes = read_csv_log(os.path.join(self.dir, "episodes.csv"))
        evals = os.path.join(self.dir, "eval.csv")
        self.evals = read_csv_log(evals) if os.path.exists(evals) else None
        summary = os.path.join(self.dir, "summary.json")
        self.summary = None
        if os.path.exists(summary):
            with open(summary) as f:
                self.summary = json.load(f)

    # -- the policy -----------------------------------------------------------------------
    def act(self, obs, explore=False):
        """The policy's action for one observation: an int for a discrete task, a float64
        array for a continuous one. explore=False (the default) is the evaluation policy
        that `splinerl eval` runs (greedy; DDPG's actor without noise; SAC's mean action)."""
        obs = np.asarray(obs, dtype=np.float64)
        if obs.ndim != 1:
            raise ValueError(f"act: obs must be one observation (1-D), got shape {obs.shape}")
        a = self._core.act(obs.tolist(), bool(explore))
        return int(a[0]) if self._core.discrete else np.asarray(a, dtype=np.float64)

    @property
    def policy(self):
        """The evaluation policy as a function obs -> action (self.act)."""
        return self.act

    # -- the critic -----------------------------------------------------------------------
    def _obs_batch(self, obs):
        x = torch.as_tensor(np.asarray(obs, dtype=np.float64))
        single = x.dim() == 1
        return (x.unsqueeze(0) if single else x), single

    def _actions(self, actions, batch):
        if actions is None:
            return None
        if self._core.discrete:
            raise ValueError(f"actions are for runs with continuous actions; {self.env_name} has "
                             f"{self._core.num_actions} discrete actions, all of which are returned")
        a = torch.as_tensor(np.asarray(actions, dtype=np.float64))
        return a.unsqueeze(0) if a.dim() == 1 else a

    def quantiles(self, obs, taus, actions=None):
        """The critic's quantile functions at fractions taus [T] for observations [B, obs]
        (or one observation [obs]): a float64 array [B, A, T] over the discrete actions, or
        [B, 1, T] for a continuous run at `actions` [B, action_dim] (default: the
        evaluation policy's action). One observation gives [A, T]."""
        x, single = self._obs_batch(obs)
        t = torch.as_tensor(np.asarray(taus, dtype=np.float64).reshape(-1))
        if t.numel() and (t.min() < 0 or t.max() > 1):
            raise ValueError("quantiles: taus must lie in [0, 1]")
        q = self._core.quantile_function(x, self._actions(actions, x.shape[0]), t)
        q = q.to(torch.float64).numpy()
        return q[0] if single else q

    def values(self, obs, actions=None):
        """The critic's means (what the greedy policy maximizes under agent.risk = mean):
        [B, A] (or [A] for one observation)."""
        x, single = self._obs_batch(obs)
        v = self._core.values(x, self._actions(actions, x.shape[0])).to(torch.float64).numpy()
        return v[0] if single else v

    def make_env(self):
        """The run's task with the run's options (seed it with reset(seed=...))."""
        return make_env(self.env_name, **self.env_options)

    def __repr__(self):
        return (f"<splinerl.Run {self.dir!r} {self.agent} on {self.env_name}, {self.checkpoint} "
                f"checkpoint at episode {self.episode}, {len(self.episodes)} episodes logged>")


def load_run(run_dir, checkpoint="latest", risk=None):
    """Loads a run directory written by `splinerl train`: checkpoint "latest" (the policy at
    the end) or "best" (the best evaluation during training, runs with run.eval_interval >
    0). risk ("mean", "cvar:A", "wang:ETA"), when given, replaces the run's agent.risk, as
    `splinerl eval --risk` does. Returns a Run."""
    if checkpoint not in ("latest", "best"):
        raise ValueError(f"load_run: checkpoint must be 'latest' or 'best', got {checkpoint!r}")
    path = os.fspath(run_dir)
    if not os.path.isdir(path):
        raise FileNotFoundError(f"load_run: no run directory at {path}")
    core = _C.load_run(path, checkpoint, "" if risk is None else str(risk))
    return Run(path, checkpoint, core)
