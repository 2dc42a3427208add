#!/usr/bin/python3
"""Figures of a sweep report (`splinerl report DIR` runs this after writing curves.csv).

Usage: plot_sweep.py DIR

Reads DIR/curves.csv (task,group,unit,x,mean,se,n) and writes DIR/curves_<task>.png for
every task, and for every line of DIR/figures.csv (the sweep file's [[figure]] subsets) its
file: the running score (Eq. 19) against episodes or env steps, one line per method
(the mean over seeds) with a band of one standard error, in the style of the paper's
Figures 3, 4, 5, 7 and 8. Run with Debian's /usr/bin/python3 (python3-matplotlib).
"""
import csv
import os
import sys
from collections import OrderedDict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main():
    if len(sys.argv) != 2:
        sys.exit("usage: plot_sweep.py DIR")
    d = sys.argv[1]
    path = os.path.join(d, "curves.csv")
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except OSError as e:
        sys.exit(f"plot_sweep.py: cannot read {path}: {e}")
    tasks = OrderedDict()
    for r in rows:
        tasks.setdefault(r["task"], OrderedDict()).setdefault(r["group"], []).append(r)
    jobs = [(task, methods, f"curves_{task.replace('/', '_')}.png", f"{task}: mean over seeds, band = one standard error")
            for task, methods in tasks.items()]
    fpath = os.path.join(d, "figures.csv")
    if os.path.exists(fpath):
        with open(fpath, newline="") as f:
            for r in csv.DictReader(f):
                wanted = r["methods"].split(";")
                sub = OrderedDict((m, tasks[r["task"]][m]) for m in wanted if m in tasks.get(r["task"], {}))
                if sub:
                    title = (r["title"] or r["name"]) + f" ({r['task']}; band = one standard error)"
                    jobs.append((r["task"], sub, r["file"], title))
    for task, methods, filename, title in jobs:
        cmap = plt.get_cmap("tab20" if len(methods) > 10 else "tab10")
        fig, ax = plt.subplots(figsize=(8, 5))
        unit = "episodes"
        for i, (method, pts) in enumerate(methods.items()):
            unit = pts[0]["unit"]
            x = [float(p["x"]) for p in pts]
            m = [float(p["mean"]) for p in pts]
            se = [float(p["se"]) for p in pts]
            n = max(int(p["n"]) for p in pts)
            color = cmap(i % cmap.N)
            ax.plot(x, m, color=color, lw=1.6 if "spl" in method else 1.0, label=f"{method} (n={n})")
            ax.fill_between(x, [a - b for a, b in zip(m, se)], [a + b for a, b in zip(m, se)], color=color,
                            alpha=0.15, lw=0)
        ax.set_xlabel("episode" if unit == "episodes" else "env steps")
        ax.set_ylabel("running score (Eq. 19)")
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, ncol=2 if len(methods) > 6 else 1, loc="best")
        fig.tight_layout()
        fig.savefig(os.path.join(d, filename), dpi=110)
        plt.close(fig)


if __name__ == "__main__":
    main()
