#!/usr/bin/env python3
"""Tables and figure of docs/results/risk-cliff: for every run directory under RUNS
(named HEAD-RISK-seedS, each with eval-returns.csv from `splinerl eval --returns`), the
returns of its final greedy policy: mean, sd, CVaR at 0.1 of the returns, the share of
episodes that ended in the cliff (cliff reward -50: a return at or below -50, other than
-100), the share stuck until the time limit (-100: 100 steps of -1), and the
share that went the 13-step way along the cliff's edge (return -13).

    /usr/bin/python3 docs/results/risk-cliff/summarize.py RUNS [--png OUT.png]
"""
import argparse
import csv
import os
import re

import numpy as np


def returns(path):
    with open(path) as f:
        return np.array([float(r["return"]) for r in csv.DictReader(f)])


def main():
    p = argparse.ArgumentParser()
    p.add_argument("runs")
    p.add_argument("--png")
    a = p.parse_args()
    rows = []
    for name in sorted(os.listdir(a.runs)):
        m = re.fullmatch(r"(\w+)-(mean|cvar[0-9.]+|wang[-0-9.]+)-seed(\d+)", name)
        f = os.path.join(a.runs, name, "eval-returns.csv")
        if not m or not os.path.exists(f):
            continue
        g = returns(f)
        s = np.sort(g)
        rows.append((m.group(1), m.group(2), int(m.group(3)), g))
        print(f"{m.group(1):4s} {m.group(2):8s} seed {m.group(3)}: episodes {len(g)}  mean {g.mean():7.2f}  sd {g.std():5.2f}"
              f"  cvar0.1 {s[: len(s) // 10].mean():7.2f}  cliff {np.mean((g <= -50) & (g != -100)):.3f}  stuck {np.mean(g == -100):.3f}  edge(-13) {np.mean(g == -13):.3f}"
              f"  median {np.median(g):6.1f}")
    if a.png and rows:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        heads = sorted({r[0] for r in rows})
        fig, axes = plt.subplots(len(heads), 1, figsize=(8, 3.2 * len(heads)), squeeze=False)
        bins = np.arange(-101.5, -11.5, 1.0)
        for ax, h in zip(axes[:, 0], heads):
            for risk, color in (("mean", "tab:blue"), ("cvar0.1", "tab:red")):
                g = np.concatenate([r[3] for r in rows if r[0] == h and r[1] == risk] or [np.array([])])
                if len(g):
                    ax.hist(g, bins=bins, alpha=0.55, color=color, label=f"agent.risk = {risk.replace('cvar', 'cvar:')} ({len(g)} episodes)")
            ax.set_yscale("log")
            ax.set_title(f"{h.upper()}-DQN on CliffWalking: returns of the final greedy policies, all seeds")
            ax.set_xlabel("return")
            ax.set_ylabel("episodes")
            ax.legend(loc="upper left")
        fig.tight_layout()
        fig.savefig(a.png, dpi=110)


if __name__ == "__main__":
    main()
