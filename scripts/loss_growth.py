#!/usr/bin/env python3
"""How fast a study's diverging runs grow: the mean loss of each run's learning-curve window
around chosen episodes (learning_curves.csv of `splinerl study gridworld`), and the growth
rate between them in e-folds per 1,000 episodes, with the doubling time.

A loss that grows exponentially in time has a constant rate; one that grows like a power of
time has a rate falling like 1 / episode.

    scripts/loss_growth.py RESULTS_DIR [--runs spl:1,spl:5,ndqfn:6] [--episodes 5000,10000,...]

Without --runs, every run whose last window's mean loss exceeds --threshold (default 100).
"""
import argparse
import csv
import math
import os
import sys

COLUMNS = ("method", "seed", "first_episode", "last_episode", "mean_loss")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("results_dir")
    ap.add_argument("--runs", default="", help="method:seed,... (default: the runs whose final loss exceeds --threshold)")
    ap.add_argument("--episodes", default="1000,2000,3000,5000,7500,10000,15000,20000,25000,30000")
    ap.add_argument("--threshold", type=float, default=100.0)
    args = ap.parse_args()
    path = os.path.join(args.results_dir, "learning_curves.csv")
    if not os.path.exists(path):
        sys.exit(f"loss_growth.py: {path} does not exist")
    windows = {}
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        missing = [c for c in COLUMNS if c not in (reader.fieldnames or [])]
        if missing:
            sys.exit(f"loss_growth.py: {path} lacks the column(s) {', '.join(missing)}")
        for line, row in enumerate(reader, start=2):
            try:
                key = (row["method"], int(row["seed"]))
                loss = float(row["mean_loss"])  # 'nan' when the window made no update
                window = (int(row["first_episode"]), int(row["last_episode"]), loss)
            except (TypeError, ValueError):
                sys.exit(f"loss_growth.py: {path} line {line} is not a learning-curve row: {row}")
            windows.setdefault(key, []).append(window)
    try:
        marks = [int(e) for e in args.episodes.split(",")]
    except ValueError:
        sys.exit(f"loss_growth.py: --episodes must be comma-separated whole numbers, got '{args.episodes}'")
    if any(b <= a for a, b in zip(marks, marks[1:])):
        sys.exit(f"loss_growth.py: --episodes must increase, got '{args.episodes}'")
    if args.runs:
        runs = []
        for item in args.runs.split(","):
            method, _, seed = item.partition(":")
            if not seed.isdigit():
                sys.exit(f"loss_growth.py: --runs entries are method:seed, got '{item}'")
            if (method, int(seed)) not in windows:
                sys.exit(f"loss_growth.py: no run {method} seed {seed} in {path}")
            runs.append((method, int(seed)))
    else:
        runs = sorted(k for k, w in windows.items() if w[-1][2] > args.threshold)
    print(f"# mean loss of the learning-curve window holding each episode ({path})\n")
    print("| run | episode | window | mean loss | e-folds / 1,000 episodes since the last | doubling every (episodes) |")
    print("|---|---|---|---|---|---|")
    for method, seed in runs:
        prev = None
        for mark in marks:
            w = next((w for w in windows[(method, seed)] if w[0] <= mark <= w[1]), None)
            if w is None or not w[2] > 0:
                continue
            rate = doubling = ""
            if prev is not None:
                r = 1000.0 * (math.log(w[2]) - math.log(prev[1])) / (mark - prev[0])
                rate = f"{r:.3f}"
                doubling = f"{1000.0 * math.log(2) / r:,.0f}" if r > 0 else "-"
            print(f"| {method} {seed} | {mark:,} | {w[0]}-{w[1]} | {w[2]:.4g} | {rate} | {doubling} |")
            prev = (mark, w[2])


if __name__ == "__main__":
    main()
