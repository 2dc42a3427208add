#!/usr/bin/python3
"""Running score and loss of gridworld runs at chosen episodes, from their episodes.csv.

    summarize.py [--episodes 250,500,...] LABEL=RUN_DIR ...

Prints a Markdown table: per run, the running score and the loss at each chosen episode
(the row of that episode; '-' when the run is shorter), the largest loss of any episode, and
whether the last running score is at least -50 (the study's "learned"). Standard library only.
"""
import argparse
import csv
import os
import sys

LEARNED_SCORE = -50.0  # as in gridworld_study.cpp (kLearnedScore)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("runs", nargs="+", metavar="LABEL=RUN_DIR")
    ap.add_argument("--episodes", default="250,500,750,1000,1250,1500,2000")
    a = ap.parse_args()
    try:
        marks = [int(e) for e in a.episodes.split(",")]
    except ValueError:
        sys.exit(f"summarize.py: --episodes must be comma-separated whole numbers, got '{a.episodes}'")
    head = " | ".join(f"ep {m:,}" for m in marks)
    print(f"| run | episodes | running score (loss) at: {head} | largest loss | last running score | learned |")
    print("|---|---|" + "---|" * len(marks) + "---|---|---|")
    for item in a.runs:
        label, sep, path = item.partition("=")
        if not sep:
            sys.exit(f"summarize.py: expected LABEL=RUN_DIR, got '{item}'")
        csv_path = os.path.join(path, "episodes.csv")
        if not os.path.exists(csv_path):
            sys.exit(f"summarize.py: {csv_path} does not exist")
        rows = {}
        with open(csv_path, newline="") as f:
            for line, r in enumerate(csv.DictReader(f), start=2):
                try:
                    rows[int(r["episode"])] = (float(r["running_score"]), float(r["loss"]))
                except (KeyError, TypeError, ValueError):
                    sys.exit(f"summarize.py: {csv_path} line {line} is not an episodes.csv row")
        if not rows:
            sys.exit(f"summarize.py: {csv_path} has no episodes")
        last = max(rows)
        cells = [f"{rows[m][0]:.1f} ({rows[m][1]:.3g})" if m in rows else "-" for m in marks]
        biggest = max(loss for _, loss in rows.values())
        learned = "yes" if rows[last][0] >= LEARNED_SCORE else "no"
        print(f"| {label} | {last:,} | " + " | ".join(cells) + f" | {biggest:.3g} | {rows[last][0]:.1f} | {learned} |")


if __name__ == "__main__":
    main()
