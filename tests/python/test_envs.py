"""splinerl.make_env: every family's rollout from Python equals `splinerl rollout` for the
same seed, byte for byte; Gymnasium's conventions; errors."""
import numpy as np
import pytest

import splinerl
from conftest import MT19937_64, RolloutPolicy, run_cli


def test_mt19937_64_is_the_standard_one():
    g = MT19937_64(5489)  # the C++ standard: the 10000th output of the default seed
    for _ in range(9999):
        g()
    assert g() == 9981545732273789042


def cli_rollout(task, steps, seed, options):
    args = ["rollout", "--env", task, "--steps", str(steps), "--seed", str(seed)]
    for k, v in options.items():
        args += ["--option", f"{k}={v!r}"]
    lines = run_cli(*args).stdout.splitlines()
    header = lines[0].split(",")
    assert header[:4] == ["step", "reward", "terminated", "truncated"]
    return [line.split(",") for line in lines[1:]], len(header) - 4


def python_rollout(task, steps, seed, options):
    """apps/cmd_rollout.cpp's loop with the Gymnasium API: reset(seed=S), then the same
    random actions, a reset after every ended episode."""
    env = splinerl.make_env(task, **options)
    policy = RolloutPolicy(seed, env.action_space)
    obs, info = env.reset(seed=seed)
    assert isinstance(info, dict) and obs.dtype == np.float64
    rows = []
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(policy())
        rows.append((reward, terminated, truncated, obs))
        if terminated or truncated:
            env.reset()
    return rows


def as_bits(x):
    return np.asarray(x, dtype=np.float64).view(np.uint64)


# A few tasks of each family: classic (CartPole, WindyGridworld, CliffWalking, PointReach),
# Gym-style MuJoCo, and the Bullet-style robots. Short time limits put truncations and
# resets into the 300 steps; noise options are passed through as a user would.
CASES = [
    ("CartPole", 300, 3, {}),
    ("CartPole", 300, 11, {"max_steps": 15, "neighbour_prob": 0.5}),
    ("WindyGridworld", 300, 5, {"max_steps": 40}),
    ("CliffWalking", 200, 2, {}),
    ("PointReach", 100, 4, {"noise": 0.05}),
    ("Hopper", 150, 1, {"max_steps": 60}),
    ("HalfCheetah", 100, 7, {"noise": 0.01, "max_steps": 40}),
    ("InvertedPendulum", 150, 0, {}),
    ("HopperBullet", 150, 2, {"max_steps": 50}),
    ("HalfCheetahBullet", 100, 3, {"max_steps": 45}),
    ("ReacherBullet", 200, 9, {"max_steps": 70}),
]


@pytest.mark.parametrize("task,steps,seed,options", CASES, ids=[f"{c[0]}-{c[2]}" for c in CASES])
def test_rollout_equals_cli_byte_for_byte(task, steps, seed, options):
    cli, obs_size = cli_rollout(task, steps, seed, options)
    ours = python_rollout(task, steps, seed, options)
    assert len(cli) == len(ours) == steps
    ended = 0
    for k, (row, (reward, terminated, truncated, obs)) in enumerate(zip(cli, ours)):
        assert int(row[0]) == k
        assert as_bits(float(row[1])) == as_bits(reward), f"step {k}: reward"
        assert (row[2], row[3]) == (str(int(terminated)), str(int(truncated))), f"step {k}"
        assert obs.shape == (obs_size,)
        assert np.array_equal(as_bits([float(v) for v in row[4:]]), as_bits(obs)), f"step {k}: obs"
        ended += terminated or truncated
    assert ended >= 1  # the comparison went through at least one reset


def test_other_seed_gives_other_rollout():
    """The comparison above can fail: one seed apart, the observations differ."""
    cli, _ = cli_rollout("CartPole", 50, 3, {})
    ours = python_rollout("CartPole", 50, 4, {})
    assert any(float(row[4]) != obs[0] for row, (_, _, _, obs) in zip(cli, ours))


def test_spaces_and_conventions():
    env = splinerl.make_env("HalfCheetahBullet")
    assert env.observation_space.shape == (26,)
    assert env.action_space.shape == (6,)
    assert np.array_equal(env.action_space.low, -np.ones(6))
    assert np.array_equal(env.action_space.high, np.ones(6))
    assert np.all(np.isinf(env.observation_space.low))
    assert env.options == {"max_steps": 1000.0, "noise": 0.005}
    obs, info = env.reset(seed=0)
    assert obs.shape == (26,) and obs.dtype == np.float64 and info == {}
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert isinstance(reward, float) and isinstance(terminated, bool) and isinstance(truncated, bool)

    cp = splinerl.make_env("CartPole", max_steps=5)
    assert cp.action_space.n == 2 and cp.observation_space.shape == (4,)
    assert cp.reward_range == (1.0, 1.0)
    a, _ = cp.reset(seed=42)
    b, _ = cp.reset(seed=42)
    assert np.array_equal(a, b)  # seeding is reproducible
    steps = 0
    truncated = False
    while not truncated:
        _, _, terminated, truncated, _ = cp.step(np.int64(0) if steps % 2 else 1)
        steps += 1
        assert not terminated or steps < 5
        if terminated:
            break
    assert steps <= 5


def test_state_round_trip():
    env = splinerl.make_env("Hopper")
    env.reset(seed=3)
    for _ in range(5):
        env.step([0.1, -0.2, 0.3])
    state = env.get_state()
    after = [env.step([0.2, 0.0, -0.1])[0] for _ in range(3)]
    env.set_state(state)
    again = [env.step([0.2, 0.0, -0.1])[0] for _ in range(3)]
    assert all(np.array_equal(a, b) for a, b in zip(after, again))


def test_every_registered_task_makes_and_steps():
    names = [e["name"] for e in splinerl.list_envs()]
    assert {"CartPole", "WindyGridworld", "Hopper", "HumanoidBullet"} <= set(names)
    for name in names:
        env = splinerl.make_env(name)
        obs, _ = env.reset(seed=0)
        assert obs.shape == env.observation_space.shape
        out = env.step(env.action_space.sample())
        assert len(out) == 5 and out[0].shape == obs.shape


def test_bad_arguments_raise_with_clear_messages():
    with pytest.raises(ValueError, match=r"unknown environment 'Cartpole' \(known: CartPole,"):
        splinerl.make_env("Cartpole")
    with pytest.raises(ValueError, match=r"CartPole: unknown option 'gravity' \(accepted:"):
        splinerl.make_env("CartPole", gravity=9.8)
    with pytest.raises(TypeError, match="option 'noise' must be a number, got str"):
        splinerl.make_env("Hopper", noise="high")
    env = splinerl.make_env("CartPole")
    with pytest.raises(RuntimeError, match=r"step\(\) called before reset\(\)"):
        env.step(0)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"CartPole: action\[0\] = 2 is not an integer in \[0, 2\)"):
        env.step(2)
    with pytest.raises(TypeError, match="action must be a number or an array of numbers"):
        env.step("left")
    with pytest.raises(ValueError, match=r"seed must be an integer in \[0, 2\^64\)"):
        env.reset(seed=-1)
    hopper = splinerl.make_env("Hopper")
    hopper.reset(seed=0)
    with pytest.raises(ValueError, match="Hopper: action must have 3 elements, got 2"):
        hopper.step([0.0, 0.0])
    with pytest.raises(ValueError, match=r"Hopper: action\[1\] is nan \(must be finite\)"):
        hopper.step([0.0, float("nan"), 0.0])
    assert issubclass(splinerl.EnvError, ValueError) and issubclass(splinerl.EnvError, RuntimeError)


def test_gymnasium_check_env():
    gym = pytest.importorskip("gymnasium")  # not packaged by Debian: skipped where absent
    from gymnasium.utils.env_checker import check_env
    for name in ("CartPole", "WindyGridworld", "Hopper", "HalfCheetahBullet"):
        env = splinerl.make_env(name)
        assert isinstance(env, gym.Env)
        check_env(env, skip_render_check=True)
