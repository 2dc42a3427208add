#!/usr/bin/python3
"""Compares two Windy Gridworld study directories run by run.

    scripts/compare_gridworld.py BEFORE_DIR AFTER_DIR [--labels A,B]

Typical use: the same runs at two episode counts (a study extended in place, or a
`--analyze-only` look at one still training). Only the (method, seed) runs present in
both directories' runs.csv are compared, so every row compares the same runs. Prints a
Markdown table per method (runs, runs that learned, mean W1 over every state and run, mean
W1 of the runs that learned in both, overestimation counts over the shortest-path bound)
and a per-run table. Reads runs.csv, w1.csv and overestimation.csv (docs/gridworld-study.md).
Uses only the Python standard library.
"""
import argparse
import csv
import os
import sys
from collections import defaultdict

LEARNED_SCORE = -50.0  # the study's own threshold (gridworld_study.cpp, kLearnedScore)
LABELS = {"spl": "SPL", "ncqr": "NC-QR", "ndqfn": "NDQFN", "qr": "QR"}
ORDER = ["spl", "ncqr", "ndqfn", "qr"]
RUN_COLUMNS = ("method", "seed", "episodes", "final_running_score", "greedy_optimal_states")


def read(path, columns):
    if not os.path.exists(path):
        sys.exit(f"compare_gridworld: {path} not found")
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        missing = [c for c in columns if c not in (reader.fieldnames or [])]
        if missing:
            sys.exit(f"compare_gridworld: {path} lacks the column(s) {', '.join(missing)}")
        rows = list(reader)
    for line, row in enumerate(rows, start=2):
        if any(row[c] is None for c in columns):
            sys.exit(f"compare_gridworld: {path} line {line} has too few fields")
    return rows


def load(study):
    runs = {}
    path = os.path.join(study, "runs.csv")
    try:
        for r in read(path, RUN_COLUMNS):
            runs[(r["method"], int(r["seed"]))] = {
                "episodes": int(r["episodes"]),
                "score": float(r["final_running_score"]),
                "optimal": int(r["greedy_optimal_states"]),
                "w1": [],
                "over": 0,
                "states": 0,
            }
        path = os.path.join(study, "w1.csv")
        for r in read(path, ("method", "seed", "w1")):
            key = (r["method"], int(r["seed"]))
            if key in runs:
                runs[key]["w1"].append(float(r["w1"]))
        path = os.path.join(study, "overestimation.csv")
        for r in read(path, ("method", "seed", "over_shortest_path")):
            key = (r["method"], int(r["seed"]))
            if key in runs:
                runs[key]["over"] += int(r["over_shortest_path"])
                runs[key]["states"] += 1
    except ValueError as e:
        sys.exit(f"compare_gridworld: {path} holds a value that is not a number ({e})")
    return runs


def mean(xs):
    return sum(xs) / len(xs) if xs else float("nan")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("before")
    ap.add_argument("after")
    ap.add_argument("--labels", default="before,after")
    a = ap.parse_args()
    labels = a.labels.split(",")
    if len(labels) != 2:
        sys.exit("compare_gridworld: --labels needs two comma-separated names")
    before, after = load(a.before), load(a.after)
    common = sorted(set(before) & set(after), key=lambda k: (ORDER.index(k[0]) if k[0] in ORDER else 99, k[1]))
    if not common:
        sys.exit("compare_gridworld: the two studies have no (method, seed) run in common")
    eps = [sorted({d[k]["episodes"] for k in common}) for d in (before, after)]
    print(f"Runs compared: {len(common)} (method, seed) pairs present in both; episodes: "
          f"{labels[0]} {', '.join(map(str, eps[0]))}, {labels[1]} {', '.join(map(str, eps[1]))}.\n")
    b0, b1 = labels
    print(f"| method | runs (seeds) | learned {b0} | learned {b1} | mean W1 {b0} | mean W1 {b1} | "
          f"mean W1, learned in both, {b0} | {b1} | over shortest path {b0} | {b1} |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    methods = [m for m in ORDER if any(k[0] == m for k in common)]
    methods += sorted({k[0] for k in common} - set(methods))
    for m in methods:
        keys = [k for k in common if k[0] == m]
        both = [k for k in keys if before[k]["score"] >= LEARNED_SCORE and after[k]["score"] >= LEARNED_SCORE]
        row = [LABELS.get(m, m), f"{len(keys)} ({', '.join(str(k[1]) for k in keys)})"]
        for d in (before, after):
            row.append(str(sum(d[k]["score"] >= LEARNED_SCORE for k in keys)))
        for d in (before, after):
            row.append(f"{mean([w for k in keys for w in d[k]['w1']]):.3f}")
        for d in (before, after):
            row.append(f"{mean([w for k in both for w in d[k]['w1']]):.3f} ({len(both)} runs)" if both else "-")
        for d in (before, after):
            row.append(f"{sum(d[k]['over'] for k in keys)} / {sum(d[k]['states'] for k in keys)}")
        print("| " + " | ".join(row) + " |")
    print(f"\n| method | seed | final running score {b0} | {b1} | greedy optimal states {b0} | {b1} | "
          f"mean W1 {b0} | {b1} | over shortest path {b0} | {b1} |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for k in common:
        x, y = before[k], after[k]
        print(f"| {LABELS.get(k[0], k[0])} | {k[1]} | {x['score']:.2f} | {y['score']:.2f} | {x['optimal']} | "
              f"{y['optimal']} | {mean(x['w1']):.3f} | {mean(y['w1']):.3f} | {x['over']} | {y['over']} |")


if __name__ == "__main__":
    main()
