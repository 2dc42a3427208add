"""splinerl's tasks (src/envs/) with Gymnasium's API conventions.

    env = splinerl.make_env("HopperBullet", noise=0.003)
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

The observations are the very doubles the C++ training loop sees (NumPy float64 arrays):
`splinerl rollout --env TASK --seed S` prints, step for step, what `reset(seed=S)` and the
same actions give here. Termination (a terminal state) and truncation (the task's time
limit, option max_steps) are kept apart as in Gymnasium. Gymnasium is not a dependency:
where it is installed, Env derives from gymnasium.Env and the spaces are gymnasium.spaces
Box and Discrete (so gymnasium.utils.env_checker.check_env applies); without it they are the
small classes below, with the same attributes (shape, dtype, low, high, n, sample, contains,
seed).
"""
import numpy as np

from . import _C

EnvError = _C.EnvError

try:  # optional: use Gymnasium's own base class and spaces where it is installed
    import gymnasium as _gym
except ImportError:  # Debian does not package it
    _gym = None


class Box:
    """A box of real vectors (Gymnasium's spaces.Box, without Gymnasium): low, high, shape."""

    def __init__(self, low, high, shape=None, dtype=np.float64, seed=None):
        self.dtype = np.dtype(dtype)
        shape = tuple(shape) if shape is not None else np.shape(low)
        self.shape = shape
        self.low = np.broadcast_to(np.asarray(low, dtype=self.dtype), shape).copy()
        self.high = np.broadcast_to(np.asarray(high, dtype=self.dtype), shape).copy()
        self._rng = np.random.default_rng(seed)

    def seed(self, seed=None):
        self._rng = np.random.default_rng(seed)
        return [seed]

    def sample(self):
        """Uniform where both bounds are finite, standard normal where neither is."""
        lo, hi = self.low, self.high
        finite = np.isfinite(lo) & np.isfinite(hi)
        x = self._rng.standard_normal(self.shape)
        u = self._rng.uniform(np.where(finite, lo, 0.0), np.where(finite, hi, 1.0))
        return np.where(finite, u, x).astype(self.dtype)

    def contains(self, x):
        x = np.asarray(x)
        return (x.shape == self.shape and bool(np.all(np.isfinite(x) | np.isinf(self.low) | np.isinf(self.high)))
                and bool(np.all(x >= self.low)) and bool(np.all(x <= self.high)))

    __contains__ = contains

    def __repr__(self):
        return f"Box({self.low.min()}, {self.high.max()}, {self.shape}, {self.dtype})"


class Discrete:
    """{0, ..., n-1} (Gymnasium's spaces.Discrete, without Gymnasium)."""

    def __init__(self, n, seed=None):
        self.n = int(n)
        self.start = 0
        self.shape = ()
        self.dtype = np.dtype(np.int64)
        self._rng = np.random.default_rng(seed)

    def seed(self, seed=None):
        self._rng = np.random.default_rng(seed)
        return [seed]

    def sample(self):
        return np.int64(self._rng.integers(self.n))

    def contains(self, x):
        try:
            v = int(x)
        except (TypeError, ValueError):
            return False
        return v == x and 0 <= v < self.n

    __contains__ = contains

    def __repr__(self):
        return f"Discrete({self.n})"


def _spaces(core):
    obs_size = core.observation_size
    a = core.action_space
    if _gym is not None:
        obs = _gym.spaces.Box(-np.inf, np.inf, shape=(obs_size,), dtype=np.float64)
        act = (_gym.spaces.Discrete(a["n"]) if a["kind"] == "discrete"
               else _gym.spaces.Box(a["low"], a["high"], dtype=np.float64))
        return obs, act
    obs = Box(-np.inf, np.inf, shape=(obs_size,))
    act = Discrete(a["n"]) if a["kind"] == "discrete" else Box(a["low"], a["high"])
    return obs, act


_Base = _gym.Env if _gym is not None else object


class Env(_Base):
    """One task. Attributes: name, options (every option with its value),
    observation_space, action_space, reward_range. Methods: reset, step, close,
    get_state/set_state (the C++ save_state/load_state: everything to continue bit for bit)."""

    metadata = {"render_modes": []}
    render_mode = None

    def __init__(self, name, **options):
        if not isinstance(name, str):
            raise TypeError(f"make_env: name must be a str, got {type(name).__name__}")
        opts = {}
        for key, value in options.items():
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
                raise TypeError(f"make_env: option {key!r} must be a number, got {type(value).__name__}")
            opts[key] = float(value)
        self._core = _C.make_env(name, opts)  # EnvError (a ValueError) names a bad name or option
        self.name = name
        info = next(e for e in _C.list_envs() if e["name"] == name)
        self.options = dict(info["default_options"])
        self.options.update(opts)
        self.observation_space, self.action_space = _spaces(self._core)
        rr = self._core.reward_range
        self.reward_range = rr if rr is not None else (-float("inf"), float("inf"))
        self._seeded = False

    def reset(self, *, seed=None, options=None):
        """Starts an episode: (observation, info). seed (an int >= 0) seeds every random
        stream of the task (initial states, transition noise), as `splinerl rollout --seed`
        does; without it the episode continues the task's streams (the first reset of an
        unseeded task seeds it from the OS's entropy, as Gymnasium does)."""
        if options:
            raise ValueError(f"{self.name}: reset() takes no options (set task options in make_env), "
                             f"got {sorted(options)}")
        if seed is not None:
            if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0 or seed >= 2**64:
                raise ValueError(f"{self.name}: seed must be an integer in [0, 2^64), got {seed!r}")
            self._core.seed(int(seed))
            self._seeded = True
        elif not self._seeded:
            self._core.seed(int(np.random.SeedSequence().generate_state(1, np.uint64)[0]))
            self._seeded = True
        if _gym is not None:
            super().reset(seed=seed)  # Gymnasium's np_random (the spaces' sampling is theirs)
        return self._core.reset(), {}

    def step(self, action):
        """(observation, reward, terminated, truncated, info). A discrete action is an int
        in [0, n); a box action a sequence of action_space.shape[0] finite numbers (values
        outside [low, high] are clipped by the task, as documented in docs/envs.md)."""
        obs, reward, terminated, truncated = self._core.step(action)
        return obs, reward, terminated, truncated, {}

    def render(self):
        return None

    def close(self):
        pass

    def get_state(self):
        return self._core.save_state()

    def set_state(self, state):
        self._core.load_state(state)

    def __repr__(self):
        return f"<splinerl.Env {self.name} obs={self.observation_space.shape} act={self.action_space}>"


def make_env(name, **options):
    """The task `name` (as `splinerl envs` lists them) with these options (numbers; every
    option not given keeps its default). Unknown names and options raise splinerl.EnvError,
    a ValueError whose message lists what is known."""
    return Env(name, **options)


def list_envs():
    """Every task: a list of dicts with name, observation_size, action_space (kind, n, low,
    high), summary and default_options."""
    return _C.list_envs()
