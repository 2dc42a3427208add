#!/usr/bin/python3
"""splinerl's spline op called from Python against the same spline written in plain PyTorch.

    PYTHONPATH=build/python /usr/bin/python3 bench/python/bench_spline_op.py

Forward + backward of the quantiles at N fixed fractions and of the exact mean, on packed
parameters [B, A, 3K+1] in float32 (what a network's linear output gives), at the sizes of
the presets: DQN on CartPole (configs/cartpole/spl.toml: batch 32, 2 actions, K = 8 bins,
N = 8 fractions) and DDPG (configs/ddpg/spl.toml: batch 64, the critic's one output, K = 32,
N = 32), plus a larger batch. "ours" is splinerl.spline_quantiles / spline_mean (the C++
kernel and its analytic backward, one autograd node); "plain" is Eq. 11-13 and the
closed-form bin integral written with PyTorch operators, autograd for the backward
(bench/python/bench_update.py's spline_quantiles / spline_mean, which its --check-spline
compares with `splinerl spline-eval`). One thread. Prints a markdown table of microseconds
per call: the fastest of --repeats runs of --calls calls, on this thread's CPU clock.
"""
import argparse
import os
import sys
import time

import splinerl  # first: the CLI's CPU kernels (splinerl/_kernels.py)
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_update import spline_mean as plain_mean  # noqa: E402
from bench_update import spline_quantiles as plain_quantiles  # noqa: E402

CASES = [  # name, batch, actions, bins K, fractions N
    ("DQN CartPole preset", 32, 2, 8, 8),
    ("DDPG preset", 64, 1, 32, 32),
    ("larger batch", 1024, 2, 8, 32),
]


def timed(fn, calls, repeats, warmup=20):
    for _ in range(warmup):
        fn()
    runs = []
    for _ in range(repeats):
        t = time.thread_time()
        for _ in range(calls):
            fn()
        runs.append((time.thread_time() - t) / calls * 1e6)
    return min(runs)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--calls", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    torch.set_num_threads(1)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} thread, kernels {splinerl.cpu_kernels()['openblas']}"
          f"/{splinerl.cpu_kernels()['aten_in_use']}, fastest of {args.repeats} x {args.calls} calls (thread CPU time)\n")
    print("| case | params [B, A, 3K+1] | N | quantiles: ours (us) | plain (us) | plain / ours "
          "| mean: ours (us) | plain (us) | plain / ours | max abs difference |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, B, A, K, N in CASES:
        g = torch.Generator().manual_seed(0)
        p = torch.randn(B, A, 3 * K + 1, generator=g).requires_grad_()
        tau = (torch.arange(N, dtype=torch.float32) + 0.5) / N
        diff = max((splinerl.spline_quantiles(p, tau) - plain_quantiles(p, K, tau)).abs().max().item(),
                   (splinerl.spline_mean(p) - plain_mean(p, K)).abs().max().item())

        def ours_q():
            splinerl.spline_quantiles(p, tau).sum().backward()

        def plain_q():
            plain_quantiles(p, K, tau).sum().backward()

        def ours_m():
            splinerl.spline_mean(p).sum().backward()

        def plain_m():
            plain_mean(p, K).sum().backward()

        calls = max(50, args.calls * 32 // B)
        oq, pq = timed(ours_q, calls, args.repeats), timed(plain_q, calls, args.repeats)
        om, pm = timed(ours_m, calls, args.repeats), timed(plain_m, calls, args.repeats)
        print(f"| {name} | [{B}, {A}, {3 * K + 1}] | {N} | {oq:.1f} | {pq:.1f} | {pq / oq:.1f}x "
              f"| {om:.1f} | {pm:.1f} | {pm / om:.1f}x | {diff:.1e} |", flush=True)


if __name__ == "__main__":
    main()
