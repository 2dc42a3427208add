"""splinerl.load_run on a run trained in the test: its logs exactly as written, its config,
and its policy and critic equal to what the CLI's `quantiles` prints."""
import csv
import json
import os
import shutil
import tomllib

import numpy as np
import pytest

import splinerl
from conftest import SOURCE_DIR, run_cli, run_cli_json


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A tiny SPL-DQN CartPole run: 12 episodes, updates from step 64, evaluations every 4
    episodes (so it has eval.csv and checkpoints/best.pt). About 2 s."""
    out = tmp_path_factory.mktemp("runs") / "spl"
    run_cli("train", "--config", os.path.join(SOURCE_DIR, "configs", "cartpole", "spl.toml"),
            "--seed", "3", "--set", "run.episodes=12", "--set", "run.eval_interval=4",
            "--set", "run.eval_episodes=2", "--set", "run.checkpoint_interval=4",
            "--set", "agent.learning_starts=64", "--out", str(out))
    return out


def read_csv_by_hand(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def test_logs_exactly_as_written(run_dir):
    run = splinerl.load_run(run_dir)
    header, rows = read_csv_by_hand(run_dir / "episodes.csv")
    assert list(run.episodes.dtype.names) == header
    assert len(run.episodes) == len(rows) == 12
    for name in header:
        column = run.episodes[name]
        written = [row[header.index(name)] for row in rows]
        if name in ("episode", "steps", "total_steps", "updates"):
            assert column.dtype == np.int64
            assert column.tolist() == [int(v) for v in written], name
        else:
            assert column.dtype == np.float64
            # Every bit: the parsed text is the number the trainer wrote.
            assert np.array_equal(column.view(np.uint64),
                                  np.array([float(v) for v in written]).view(np.uint64)), name
    assert run.episodes["updates"][-1] > 0  # the run did learn something
    eh, erows = read_csv_by_hand(run_dir / "eval.csv")
    assert list(run.evals.dtype.names) == eh and len(run.evals) == len(erows) == 3
    assert run.evals["mean_return"].tolist() == [float(r[eh.index("mean_return")]) for r in erows]
    with open(run_dir / "summary.json") as f:
        assert run.summary == json.load(f)


def test_config_is_the_resolved_one(run_dir):
    run = splinerl.load_run(run_dir)
    with open(run_dir / "config.toml", "rb") as f:
        assert run.config == tomllib.load(f)
    assert run.config["run"]["episodes"] == 12 and run.config["head"]["kind"] == "spl"
    assert run.env_name == "CartPole" and run.agent == "dqn" and run.episode == 12
    assert run.env_options["neighbour_prob"] == 0.05
    assert abs(run.discount - 0.99) < 1e-15


@pytest.mark.parametrize("checkpoint", ["latest", "best"])
def test_policy_and_critic_equal_the_cli(run_dir, checkpoint):
    run = splinerl.load_run(run_dir, checkpoint=checkpoint)
    for obs in ([0.0, 0.0, 0.01, 0.0], [0.1, -0.3, -0.02, 0.4]):
        cli = run_cli_json("quantiles", "--run", str(run_dir), "--checkpoint", checkpoint,
                           "--obs", ",".join(repr(v) for v in obs), "--taus", "5", "--ends")
        assert cli["episode"] == run.episode
        q = run.quantiles(obs, cli["taus"])
        v = run.values(obs)
        assert q.shape == (2, 7) and v.shape == (2,)
        for a, entry in enumerate(cli["actions"]):
            # One thread and the CLI's kernels (conftest, splinerl._kernels): same bytes.
            assert q[a].tolist() == entry["quantiles"], (checkpoint, obs, a)
            assert v[a] == entry["mean"]
        assert run.act(obs) == cli["greedy"]
        assert run.policy(np.asarray(obs)) == cli["greedy"]
    batch = run.quantiles(np.zeros((3, 4)), [0.25, 0.5])
    assert batch.shape == (3, 2, 2) and bool((batch[..., 1] >= batch[..., 0]).all())


def test_policy_plays_its_env(run_dir):
    run = splinerl.load_run(run_dir)
    env = run.make_env()
    obs, _ = env.reset(seed=0)
    total, done = 0.0, False
    while not done:
        obs, r, terminated, truncated, _ = env.step(run.act(obs))
        total += r
        done = terminated or truncated
    assert total >= 1


def test_kernels_are_the_clis(run_dir):
    """The run's summary.json records the CLI's kernels; the module uses the same."""
    with open(run_dir / "summary.json") as f:
        cli = json.load(f)
    k = splinerl.cpu_kernels()
    assert f"OpenBLAS {k['openblas']}, ATen {k['aten_in_use']}" == cli["cpu_kernels"]["in_use"]


def test_bad_runs_raise_with_clear_messages(run_dir, tmp_path):
    with pytest.raises(FileNotFoundError, match="no run directory at"):
        splinerl.load_run(tmp_path / "nothing")
    with pytest.raises(ValueError, match="checkpoint must be 'latest' or 'best', got 'worst'"):
        splinerl.load_run(run_dir, checkpoint="worst")
    with pytest.raises(RuntimeError, match=r"config.toml missing"):
        splinerl.load_run(tmp_path)
    broken = tmp_path / "broken"
    shutil.copytree(run_dir, broken)
    ckpt = broken / "checkpoints" / "latest.pt"
    data = bytearray(ckpt.read_bytes())
    data[len(data) // 2] ^= 0xFF
    ckpt.write_bytes(bytes(data))
    with pytest.raises(RuntimeError, match="latest.pt"):
        splinerl.load_run(broken)
    run = splinerl.load_run(run_dir)
    with pytest.raises(ValueError, match=r"obs must have 4 values \(the run's env CartPole\), got 3"):
        run.act([0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="taus must lie in"):
        run.quantiles([0.0] * 4, [0.5, 1.5])
    with pytest.raises(ValueError, match="actions are for runs with continuous actions"):
        run.quantiles([0.0] * 4, [0.5], actions=[0.0])
