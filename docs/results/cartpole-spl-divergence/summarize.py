#!/usr/bin/env python3
"""Summarizes CartPole runs laid out as DIR/VARIANT/seedS (scripts/run_list.sh) for the
value watch: per run, the final running score, when the predicted values first left the
bound, how far they went, and where they ended; per variant, how many seeds stayed in.

    python3 summarize.py DIR [--bound 100] [--values FILE] [--variants a,b,...] [--plot OUT.png]

From each run's episodes.csv or episodes.csv.gz (columns q_max, q_absmax, alpha_mean: the value watch) and
summary.json. --values reads a CSV of `splinerl values --json` results
(variant,seed,min,max; see values.sh) for the values at start states. Standard library,
plus matplotlib for --plot.
"""
import argparse
import csv
import gzip
import json
import math
import os
import sys


def read_run(path):
    """Per-episode rows of a run's episodes.csv as dicts of floats (nan where empty)."""
    rows = []
    plain = os.path.join(path, "episodes.csv")
    opener = (lambda: open(plain)) if os.path.exists(plain) else (lambda: gzip.open(plain + ".gz", "rt"))
    with opener() as f:
        reader = csv.DictReader(f)
        for col in ("q_max", "q_absmax", "return", "running_score"):
            if col not in (reader.fieldnames or []):
                sys.exit(f"summarize.py: {path}/episodes.csv has no column {col} (written before the value watch?)")
        for line_no, r in enumerate(reader, start=2):
            try:
                rows.append({k: float(v) if v not in ("", None) else math.nan for k, v in r.items()})
            except ValueError as e:
                sys.exit(f"summarize.py: {path}/episodes.csv, line {line_no}: {e}")
    return rows


def first_above(rows, col, level):
    for r in rows:
        if r[col] == r[col] and r[col] > level:
            return int(r["episode"])
    return None


def run_summary(path, bound):
    rows = read_run(path)
    with open(os.path.join(path, "summary.json")) as f:
        s = json.load(f)
    qmax = [r["q_max"] for r in rows if r["q_max"] == r["q_max"]]
    last = [r["q_max"] for r in rows[-50:] if r["q_max"] == r["q_max"]]
    alpha = [r.get("alpha_mean", math.nan) for r in rows[-50:]]
    alpha = [a for a in alpha if a == a]
    return {
        "episodes": len(rows),
        "final_rs": s["final_running_score"],
        "best_rs": s["best_running_score"],
        "peak": max(qmax) if qmax else math.nan,
        "last50": max(last) if last else math.nan,
        "first_bound": first_above(rows, "q_max", bound),
        "first_150": first_above(rows, "q_max", 1.5 * bound),
        "first_1e3": first_above(rows, "q_max", 10 * bound),
        "alpha_end": sum(alpha) / len(alpha) if alpha else math.nan,
        "best_eval": s.get("best_eval_return", math.nan),
        "rows": rows,
    }


def fmt(v, digits=3):
    if v is None:
        return "-"
    if isinstance(v, float) and v != v:
        return "-"
    if isinstance(v, int):
        return str(v)
    if abs(v) >= 1e4:
        return f"{v:.2g}"
    return f"{v:.{digits}g}" if abs(v) < 1 else f"{v:.0f}" if abs(v) >= 100 else f"{v:.1f}"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dir")
    ap.add_argument("--bound", type=float, default=100.0)
    ap.add_argument("--values", help="CSV variant,seed,min,max of values at start states (values.sh)")
    ap.add_argument("--variants", help="comma-separated variants, in this order (default: every directory)")
    ap.add_argument("--plot", help="write a figure of q_max per episode, one panel per variant")
    a = ap.parse_args()
    if not os.path.isdir(a.dir):
        sys.exit(f"summarize.py: {a.dir} is not a directory")
    variants = a.variants.split(",") if a.variants else sorted(
        d for d in os.listdir(a.dir) if os.path.isdir(os.path.join(a.dir, d)))
    values = {}
    if a.values:
        with open(a.values) as f:
            for line_no, r in enumerate(csv.DictReader(f), start=2):
                try:
                    values[(r["variant"], int(r["seed"]))] = (float(r["min"]), float(r["max"]))
                except (KeyError, ValueError) as e:
                    sys.exit(f"summarize.py: {a.values}, line {line_no}: {e}")
    runs = {}
    for v in variants:
        vdir = os.path.join(a.dir, v)
        if not os.path.isdir(vdir):
            sys.exit(f"summarize.py: no variant directory {vdir}")
        for d in sorted(os.listdir(vdir)):
            p = os.path.join(vdir, d)
            if d.startswith("seed") and os.path.isfile(os.path.join(p, "summary.json")):
                runs[(v, int(d[4:]))] = run_summary(p, a.bound)

    b = a.bound
    print(f"Per run (bound {fmt(b)}; q_max: the largest predicted value of an episode's update batches):\n")
    print("| variant | seed | final running score | best eval | q_max peak | q_max, last 50 episodes | "
          f"first episode above {fmt(b)} / {fmt(1.5 * b)} / {fmt(10 * b)} | alpha, last 50 |"
          + (" values at start states |" if values else ""))
    print("|---|---|---|---|---|---|---|---|" + ("---|" if values else ""))
    for (v, seed), r in sorted(runs.items(), key=lambda kv: (variants.index(kv[0][0]), kv[0][1])):
        line = (f"| {v} | {seed} | {fmt(r['final_rs'])} | {fmt(r['best_eval'])} | {fmt(r['peak'])} | "
                f"{fmt(r['last50'])} | {fmt(r['first_bound'])} / {fmt(r['first_150'])} / {fmt(r['first_1e3'])} | "
                f"{fmt(r['alpha_end'])} |")
        if values:
            mm = values.get((v, seed))
            line += f" {fmt(mm[0])} to {fmt(mm[1])} |" if mm else " - |"
        print(line)

    print(f"\nPer variant (seeds with a summary; 'in' = q_max of the last 50 episodes <= {fmt(1.5 * b)}):\n")
    print("| variant | seeds | in at the end | never above 1.5 x bound | median final running score | "
          "median q_max, last 50 | median peak |" + (" largest start-state value |" if values else ""))
    print("|---|---|---|---|---|---|---|" + ("---|" if values else ""))
    for v in variants:
        rs = [r for (vv, _), r in runs.items() if vv == v]
        if not rs:
            continue
        med = lambda xs: sorted(xs)[len(xs) // 2]
        print(f"| {v} | {len(rs)} | {sum(r['last50'] <= 1.5 * b for r in rs)} | "
              f"{sum(r['first_150'] is None for r in rs)} | {fmt(med([r['final_rs'] for r in rs]))} | "
              f"{fmt(med([r['last50'] for r in rs]))} | {fmt(med([r['peak'] for r in rs]))} |"
              + ((" " + fmt(max(values[k][1] for k in runs if k[0] == v and k in values)) + " |")
                 if values and any(k[0] == v and k in values for k in runs) else (" - |" if values else "")))

    if a.plot:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        n = len(variants)
        cols = min(4, n)
        rows_n = (n + cols - 1) // cols
        fig, axes = plt.subplots(rows_n, cols, figsize=(4 * cols, 3 * rows_n), squeeze=False, sharex=True)
        for i, v in enumerate(variants):
            ax = axes[i // cols][i % cols]
            for (vv, seed), r in sorted(runs.items()):
                if vv != v:
                    continue
                ep = [x["episode"] for x in r["rows"] if x["q_max"] == x["q_max"] and x["q_max"] > 0]
                q = [x["q_max"] for x in r["rows"] if x["q_max"] == x["q_max"] and x["q_max"] > 0]
                ax.plot(ep, q, lw=0.8, label=f"seed {seed}")
            ax.axhline(b, color="k", ls="--", lw=0.8)
            ax.set_yscale("log")
            ax.set_title(v, fontsize=9)
            ax.set_ylim(1, None)
            if i % cols == 0:
                ax.set_ylabel("q_max (log)")
            if i // cols == rows_n - 1:
                ax.set_xlabel("episode")
        for j in range(n, rows_n * cols):
            axes[j // cols][j % cols].axis("off")
        axes[0][0].legend(fontsize=7)
        fig.suptitle(f"CartPole: largest predicted value per episode (dashed: the bound {fmt(b)})", fontsize=10)
        fig.tight_layout()
        fig.savefig(a.plot, dpi=110)


if __name__ == "__main__":
    main()
