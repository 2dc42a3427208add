#!/usr/bin/python3
"""Tables and figure of docs/results/risk-cliff.

For every run directory under RUNS named LABEL-seedS (LABEL: HEAD-TRAINRISK, e.g.
qr-mean, qr-cvar0.1, qr-cvar0.1-after100k) and every evaluation file in it named
eval-returns.csv (the policy acting on the run's own agent.risk) or
eval-returns-ACTRISK.csv (`splinerl eval --risk`, the same critic acting on another
measure; either may be gzipped, .csv.gz), the returns of the final greedy policy: episodes, mean, sd, CVaR at 0.1 and 0.25
of the returns, the share that fell into the cliff (a return at or below the cliff's -50,
other than exactly -100: 100 steps without falling, the time limit) and the share stopped by
the time limit. One line per run and evaluation, then one per (label, evaluation) over all
seeds' episodes together.

    /usr/bin/python3 docs/results/risk-cliff/summarize.py RUNS [--png OUT.png] [--bin SPLINERL]

With --bin, also each run's greedy path from the start without slips (U, D, L, R; from
`splinerl quantiles`' "greedy", the action on the run's agent.risk), to the goal or the
cliff, or cut at 40 moves.
"""
import argparse
import csv
import gzip
import json
import os
import re
import subprocess
from collections import defaultdict

import numpy as np


def returns(path):
    with (gzip.open(path, "rt") if path.endswith(".gz") else open(path)) as f:
        return np.array([float(r["return"]) for r in csv.DictReader(f)])


def cvar(g, level):
    s = np.sort(g)
    return s[: max(1, int(round(level * len(s))))].mean()


def line(name, g):
    fell = np.mean((g <= -50) & (g != -100))
    return (f"| {name} | {len(g)} | {g.mean():.2f} | {g.std():.2f} | {cvar(g, 0.1):.2f} | {cvar(g, 0.25):.2f} | "
            f"{fell:.3f} | {np.mean(g == -100):.3f} |")


HEADER = ("| run | episodes | mean | sd | CVaR 0.1 | CVaR 0.25 | fell | time limit |\n"
          "|---|---|---|---|---|---|---|---|")


def greedy_path(binary, run):
    moves = {0: (-1, 0, "U"), 1: (1, 0, "D"), 2: (0, -1, "L"), 3: (0, 1, "R")}
    r, c, path = 3, 0, ""
    for _ in range(40):
        out = subprocess.run([binary, "quantiles", "--run", run, "--obs", f"{r},{c}"], capture_output=True,
                             text=True, check=True)
        dr, dc, name = moves[json.loads(out.stdout)["greedy"]]
        r, c = min(max(r + dr, 0), 3), min(max(c + dc, 0), 11)
        path += name
        if r == 3 and 1 <= c <= 10:
            return path + " (cliff)"
        if (r, c) == (3, 11):
            return path
    return path + " ..."


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs")
    p.add_argument("--png")
    p.add_argument("--bin", help="the splinerl binary, to print each run's greedy path")
    a = p.parse_args()
    pooled = defaultdict(list)
    print(HEADER)
    for name in sorted(os.listdir(a.runs)):
        m = re.fullmatch(r"(.+)-seed(\d+)", name)
        if not m or not os.path.isdir(os.path.join(a.runs, name)):
            continue
        for f in sorted(os.listdir(os.path.join(a.runs, name))):
            e = re.fullmatch(r"eval-returns(?:-(.+?))?\.csv(?:\.gz)?", f)
            if not e:
                continue
            acting = e.group(1) or "own"
            g = returns(os.path.join(a.runs, name, f))
            label = m.group(1) if acting == "own" else f"{m.group(1)}, acting on {acting}"
            print(line(f"{label}, seed {m.group(2)}", g))
            pooled[label].append(g)
    print()
    print(HEADER.replace("| run |", "| runs (all seeds) |"))
    for label, gs in pooled.items():
        print(line(f"{label} ({len(gs)} seeds)", np.concatenate(gs)))
    if a.bin:
        print()
        print("| run | greedy path from the start, no slips | moves |")
        print("|---|---|---|")
        for name in sorted(os.listdir(a.runs)):
            if re.fullmatch(r"(.+)-seed(\d+)", name) and os.path.isdir(os.path.join(a.runs, name)):
                path = greedy_path(a.bin, os.path.join(a.runs, name))
                print(f"| {name} | {path} | {sum(ch in 'UDLR' for ch in path)} |")
    if a.png and pooled:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        # QR before SPL, the runs' own policies before another measure's, the mean first.
        labels = sorted(pooled, key=lambda l: ("spl" in l, "acting" in l, "cvar" in l.split(",")[0], l))
        fig, axes = plt.subplots(len(labels), 1, figsize=(8, 1.9 * len(labels)), sharex=True, squeeze=False)
        lo = min(float(np.concatenate(gs).min()) for gs in pooled.values())
        bins = np.arange(np.floor(lo) - 0.5, 0.5, 1.0)
        for ax, label in zip(axes[:, 0], labels):
            g = np.concatenate(pooled[label])
            ax.hist(g, bins=bins, color="tab:red" if "cvar" in label else "tab:blue", alpha=0.8)
            ax.set_yscale("log")
            ax.set_ylabel("episodes")
            ax.set_title(f"{label}: mean {g.mean():.1f}, sd {g.std():.1f}, CVaR0.1 {cvar(g, 0.1):.1f}", fontsize=9)
        axes[-1, 0].set_xlabel("return of an episode (final greedy policy, all seeds)")
        fig.tight_layout()
        fig.savefig(a.png, dpi=110)


if __name__ == "__main__":
    main()
