#!/usr/bin/python3
"""Env steps per second from Python against the same steps in C++ (the cost of the boundary).

    PYTHONPATH=build/python /usr/bin/python3 bench/python/bench_envs.py

Per task, one list of uniform random actions (NumPy float64 arrays, or ints for a discrete
task), stepped three ways with a reset after every ended episode, all from the same seed:
  C++         the loop in C++ (splinerl._C._time_steps: env->step on the same actions);
  binding     a Python loop over the extension's Env.step (action in, NumPy observation,
              reward and flags out: what crossing the boundary costs);
  Gymnasium   a Python loop over splinerl.make_env(...).step, the 5-tuple API.
The three alternate, run by run, and each is timed on this thread's CPU clock; the table
takes each one's fastest of --repeats runs (other processes on the machine then cost little),
as steps per CPU second, and the microseconds the Python side adds per step.
"""
import argparse
import time

import numpy as np

import splinerl
from splinerl import _C

TASKS = ["CartPole", "WindyGridworld", "InvertedPendulum", "Hopper", "HalfCheetah", "HopperBullet",
         "HalfCheetahBullet"]


def actions_for(env, n, rng):
    s = env.action_space
    if hasattr(s, "n"):
        return [int(a) for a in rng.integers(0, s.n, n)]
    return [rng.uniform(s.low, s.high) for _ in range(n)]


def python_loop(step, reset, actions):
    t = time.thread_time()
    for a in actions:
        out = step(a)
        if out[2] or out[3]:
            reset()
    return time.thread_time() - t


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--tasks", default=",".join(TASKS))
    args = ap.parse_args()
    print(f"{args.steps} steps per run, fastest of {args.repeats} runs (thread CPU time)\n")
    print("| task | C++ (steps/s) | binding (steps/s) | Gymnasium API (steps/s) | Gymnasium / C++ "
          "| Python adds per step (us) |")
    print("|---|---|---|---|---|---|")
    for task in args.tasks.split(","):
        env = splinerl.make_env(task)
        actions = actions_for(env, args.steps, np.random.default_rng(0))
        as_lists = [[float(a)] if isinstance(a, int) else a.tolist() for a in actions]
        core = env._core
        cpp, binding, gym = [], [], []
        for r in range(args.repeats):
            cpp.append(_C._time_steps(core, as_lists, r))
            core.seed(r)
            core.reset()
            binding.append(python_loop(core.step, core.reset, actions))
            env.reset(seed=r)
            gym.append(python_loop(env.step, env.reset, actions))
        c, b, g = (min(x) for x in (cpp, binding, gym))
        n = args.steps
        print(f"| {task} | {n / c:,.0f} | {n / b:,.0f} | {n / g:,.0f} | {c / g:.0%} | {(g - c) / n * 1e6:.2f} |",
              flush=True)


if __name__ == "__main__":
    main()
