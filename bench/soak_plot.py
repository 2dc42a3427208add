#!/usr/bin/python3
"""Figure and table of a soak run (bench/soak.sh): resident memory and throughput over time.

    /usr/bin/python3 bench/soak_plot.py OUT   -> OUT/soak.png, OUT/soak.md

Throughput is updates per CPU second of the training process, between consecutive samples
of one segment (the machine is shared, so per CPU second is the steady measure; updates
per wall second is in the table too). Each segment is one process: the soak kills it with
SIGKILL and resumes the run."""
import csv
import os
import sys

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt


def load(path):
    with open(path) as f:
        return [{k: float(v) for k, v in r.items()} for r in csv.DictReader(f)]


def main():
    out = sys.argv[1]
    runs = sorted(d for d in os.listdir(out) if os.path.isfile(os.path.join(out, d, "samples.csv")))
    fig, axes = plt.subplots(2, len(runs), figsize=(6 * len(runs), 7), squeeze=False)
    lines = ["| run | segment | minutes | updates | RSS at start (MiB) | RSS at end (MiB) | peak RSS (MiB) "
             "| updates / CPU s | updates / wall s |", "|---|---|---|---|---|---|---|---|---|"]
    for col, name in enumerate(runs):
        rows = load(os.path.join(out, name, "samples.csv"))
        segs = sorted({int(r["segment"]) for r in rows})
        ax_m, ax_t = axes[0][col], axes[1][col]
        for s in segs:
            rs = [r for r in rows if int(r["segment"]) == s]
            t = [r["t_s"] / 3600 for r in rs]
            ax_m.plot(t, [r["rss_kib"] / 1024 for r in rs], color="C0", lw=1.2, label="resident (VmRSS)" if s == 0 else None)
            ax_m.plot(t, [r["hwm_kib"] / 1024 for r in rs], color="C1", lw=0.8, ls="--", label="peak (VmHWM)" if s == 0 else None)
            tt, rate = [], []
            for a, b in zip(rs, rs[1:]):
                dc = b["cpu_s"] - a["cpu_s"]
                if dc > 1 and b["updates"] > a["updates"]:
                    tt.append(b["t_s"] / 3600)
                    rate.append((b["updates"] - a["updates"]) / dc)
            ax_t.plot(tt, rate, color="C2", lw=0.6, alpha=0.8)
            if len(rs) >= 2:
                first, last = rs[0], rs[-1]
                cpu = last["cpu_s"] - first["cpu_s"]
                wall = last["t_s"] - first["t_s"]
                du = last["updates"] - first["updates"]
                lines.append("| %s | %d | %.0f | %d | %.0f | %.0f | %.0f | %s | %s |" % (
                    name, s, wall / 60, du, first["rss_kib"] / 1024, last["rss_kib"] / 1024,
                    max(r["hwm_kib"] for r in rs) / 1024,
                    "%.0f" % (du / cpu) if cpu > 0 else "-", "%.0f" % (du / wall) if wall > 0 else "-"))
            ax_m.axvline(t[0], color="grey", lw=0.5, ls=":")
            ax_t.axvline(t[0], color="grey", lw=0.5, ls=":")
        ax_m.set_title(f"{name}: memory (dotted lines: kill and resume)")
        ax_m.set_ylabel("MiB")
        ax_m.set_ylim(0, 1.15 * max(r["hwm_kib"] for r in rows) / 1024)
        ax_m.legend(loc="lower right")
        ax_t.set_title(f"{name}: throughput")
        ax_t.set_ylabel("updates per CPU second")
        ax_t.set_xlabel("hours since the soak began")
        ax_t.set_ylim(bottom=0)
        ax_m.grid(alpha=0.3)
        ax_t.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "soak.png"), dpi=110)
    with open(os.path.join(out, "soak.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
