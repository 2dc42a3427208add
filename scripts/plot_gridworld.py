#!/usr/bin/python3
"""Figures of the Windy Gridworld study (paper Figure 2a-2c and Figure 6).

Usage: plot_gridworld.py STUDY_DIR

Reads trajectory.csv, mc_quantiles.csv and learned_quantiles.csv written by
`splinerl study gridworld` and writes, in STUDY_DIR:
  fig2a_grid.png       the grid, the wind per column and the optimal path
  fig2b_start.png      quantile functions at the start state
  fig2c_near_goal.png  quantile functions at the state next to the goal on the path
  fig6_mid.png         quantile functions at a state in the middle of the path
  fig_learning.png     learning curves from learning_curves.csv (when the study wrote it)
                       one column per method, the whole range and the range near the optimum
Each quantile figure: the Monte-Carlo quantile function (black) and one curve per method
at its N training fractions, seed 0 bold, other seeds thin.
Run with Debian's /usr/bin/python3 (python3-matplotlib).
"""
import csv
import os
import statistics
import sys
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

WIND = [0, 0, 0, 1, 1, 1, 2, 2, 1, 0]
ROWS, COLS = 7, 10
START, GOAL = (3, 0), (3, 7)
LABELS = {"spl": "SPL", "ncqr": "NC-QR", "ndqfn": "NDQFN", "qr": "QR"}
COLORS = {"spl": "tab:red", "ncqr": "tab:green", "ndqfn": "tab:blue", "qr": "tab:orange"}
# Methods beyond the four (e.g. spl-softplus) get colours none of those use, in the order
# they are first drawn, so that no two methods share one.
EXTRA_COLORS = ["tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "tab:gray"]


def color_of(m):
    if m not in COLORS:
        COLORS[m] = EXTRA_COLORS[(len(COLORS) - 4) % len(EXTRA_COLORS)]
    return COLORS[m]


def read(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def plot_grid(traj, out):
    fig, ax = plt.subplots(figsize=(6, 4.6))
    for r in range(ROWS + 1):
        ax.plot([0, COLS], [r, r], color="0.7", lw=0.8)
    for c in range(COLS + 1):
        ax.plot([c, c], [0, ROWS], color="0.7", lw=0.8)
    for c, w in enumerate(WIND):
        if w:
            ax.add_patch(plt.Rectangle((c, 0), 1, ROWS, color="tab:blue", alpha=0.06 * w))
        ax.text(c + 0.5, -0.45, str(w), ha="center", va="center", fontsize=11)
    # Row 0 is the top row: draw y = ROWS - row - 0.5.
    xs = [int(t["col"]) + 0.5 for t in traj]
    ys = [ROWS - int(t["row"]) - 0.5 for t in traj]
    ax.plot(xs, ys, color="tab:orange", lw=2.5, marker="o", ms=3, label="optimal path (no randomness)")
    ax.plot(START[1] + 0.5, ROWS - START[0] - 0.5, "o", color="gold", ms=14, mec="k", label="start")
    ax.plot(GOAL[1] + 0.5, ROWS - GOAL[0] - 0.5, marker=">", color="tab:red", ms=14, mec="k", label="goal")
    near = traj[-2]
    ax.plot(int(near["col"]) + 0.5, ROWS - int(near["row"]) - 0.5, "s", color="cyan", ms=12, mec="k",
            label="next to goal (Fig. 2c)")
    mid = traj[(len(traj) - 1) // 2]
    ax.plot(int(mid["col"]) + 0.5, ROWS - int(mid["row"]) - 0.5, "s", color="lime", ms=12, mec="k",
            label="mid path (Fig. 6)")
    ax.set_xlim(0, COLS)
    ax.set_ylim(-0.9, ROWS)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_title("Windy Gridworld: wind strength per column, optimal path")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.02), ncol=3, fontsize=7, frameon=False)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def plot_state(state, title, mc, learned, out):
    fig, ax = plt.subplots(figsize=(5.5, 4))
    taus, vals = zip(*sorted(mc[state]))
    ax.step(taus, vals, where="mid", color="k", lw=2, label="MC")
    # The window is the Monte-Carlo range with a margin, so that one method far off does
    # not flatten every other curve; a curve that leaves it says so in the legend.
    pad = max(5.0, 0.5 * (max(vals) - min(vals)))
    lo, hi = min(vals) - pad, max(vals) + pad
    methods = sorted(learned[state].keys(), key=lambda m: list(LABELS).index(m) if m in LABELS else 99)
    for m in methods:
        seeds = learned[state][m]
        for seed in sorted(seeds):
            t, v = zip(*sorted(seeds[seed]))
            bold = seed == min(seeds)
            label = LABELS.get(m, m)
            if min(v) < lo or max(v) > hi:
                label += " (off scale: %.0f to %.0f)" % (min(v), max(v))
            ax.plot(t, v, color=color_of(m), lw=1.8 if bold else 0.6, alpha=1.0 if bold else 0.45,
                    label=label if bold else None)
    ax.set_ylim(lo, hi)
    ax.set_xlabel("tau")
    ax.set_ylabel("return quantile")
    ax.set_title(title)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def plot_learning(curves, out):
    """Mean return per window against episodes, one column per method: every seed thin,
    the median over seeds bold; top the whole range (a run that fails sits at minus the
    time limit), bottom the range near the optimum."""
    methods = sorted(curves.keys(), key=lambda m: list(LABELS).index(m) if m in LABELS else 99)
    fig, axes = plt.subplots(2, len(methods), figsize=(3.4 * len(methods), 5.8), sharex=True, squeeze=False)
    for col, m in enumerate(methods):
        seeds = curves[m]
        color = color_of(m)
        by_end = defaultdict(list)
        for pts in seeds.values():
            for x, y in pts:
                by_end[x].append(y)
        xs = sorted(by_end)
        med = [statistics.median(by_end[x]) for x in xs]
        for row, ax in enumerate(axes[:, col]):
            for seed in sorted(seeds):
                x, y = zip(*seeds[seed])
                ax.plot(x, y, color="0.45", lw=0.5, alpha=0.5)
            ax.plot(xs, med, color=color, lw=1.6)
            ax.grid(alpha=0.3)
            if row == 0:
                ax.set_title("%s: %d seeds, median bold" % (LABELS.get(m, m), len(seeds)), fontsize=10)
                ax.set_ylim(-205, -5)
            else:
                ax.set_ylim(-30, -14)
                ax.axhline(-17.02, color="k", lw=0.8, ls="--")
                ax.set_xlabel("episode")
            if col == 0:
                ax.set_ylabel("mean return per window" if row == 0 else "near the optimum (-17.02 dashed)")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main():
    if len(sys.argv) != 2:
        sys.exit("usage: plot_gridworld.py STUDY_DIR")
    d = sys.argv[1]
    traj = read(os.path.join(d, "trajectory.csv"))
    mc = defaultdict(list)
    for r in read(os.path.join(d, "mc_quantiles.csv")):
        mc[int(r["state"])].append((float(r["tau"]), float(r["value"])))
    learned = defaultdict(lambda: defaultdict(lambda: defaultdict(list)))
    for r in read(os.path.join(d, "learned_quantiles.csv")):
        learned[int(r["state"])][r["method"]][int(r["seed"])].append((float(r["tau"]), float(r["value"])))
    plot_grid(traj, os.path.join(d, "fig2a_grid.png"))
    n = len(traj) - 1  # non-goal states
    cell = lambda i: "(%s, %s)" % (traj[i]["row"], traj[i]["col"])  # noqa: E731
    plot_state(0, "Start state " + cell(0) + " (Fig. 2b)", mc, learned, os.path.join(d, "fig2b_start.png"))
    plot_state(n - 1, "Next to the goal " + cell(n - 1) + " (Fig. 2c)", mc, learned,
               os.path.join(d, "fig2c_near_goal.png"))
    mid = n // 2
    plot_state(mid, "Mid path, state %d %s (Fig. 6)" % (mid, cell(mid)), mc, learned,
               os.path.join(d, "fig6_mid.png"))
    curves_csv = os.path.join(d, "learning_curves.csv")
    if os.path.exists(curves_csv):
        curves = defaultdict(lambda: defaultdict(list))
        for r in read(curves_csv):
            curves[r["method"]][int(r["seed"])].append((int(r["last_episode"]), float(r["mean_return"])))
        plot_learning(curves, os.path.join(d, "fig_learning.png"))


if __name__ == "__main__":
    main()
