#!/usr/bin/python3
"""Plots a spline quantile function written by `splinerl spline-demo --out FILE.png`.

The CSV has columns kind,tau,quantile,slope; rows of kind `curve` are the dense quantile
function, rows of kind `knot` are the knots (tau_k, q_k, d_k). Draws the quantile
function with its knots and the tangent at each knot (slope d_k), and marks the mean and
the lower-tail CVaR. Needs matplotlib (Debian: python3-matplotlib); run it with
/usr/bin/python3, not a virtual-environment python.
"""
import argparse
import csv

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def read(path):
    curve, knots = [], []
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            point = (float(row["tau"]), float(row["quantile"]), float(row["slope"]))
            (curve if row["kind"] == "curve" else knots).append(point)
    if not curve:
        raise SystemExit(f"plot_quantiles.py: {path} has no curve rows")
    return curve, knots


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--csv", required=True, help="CSV written by spline-demo")
    ap.add_argument("--out", required=True, help="PNG to write")
    ap.add_argument("--title", default="Spline quantile function")
    ap.add_argument("--mean", type=float, help="exact mean, drawn as a horizontal line")
    ap.add_argument("--cvar", type=float, help="lower-tail CVaR, drawn as a horizontal line")
    ap.add_argument("--cvar-alpha", type=float, default=0.1, help="level of --cvar")
    args = ap.parse_args()

    curve, knots = read(args.csv)
    tau = [p[0] for p in curve]
    q = [p[1] for p in curve]
    lo, hi = min(q), max(q)
    span = hi - lo if hi > lo else 1.0

    fig, ax = plt.subplots(figsize=(7.0, 4.5), dpi=120)
    ax.plot(tau, q, color="tab:blue", lw=2.0, label=r"quantile function $F^{-1}(\tau)$")
    if knots:
        kx = [p[0] for p in knots]
        ky = [p[1] for p in knots]
        ax.scatter(kx, ky, color="tab:red", s=28, zorder=3, label=r"knots $(\tau_k, q_k)$")
        # Tangents of slope d_k through each knot, all of the same length on screen
        # (8% of the axes), so that steep knots do not draw long lines.
        half = 0.04
        for i, (x, y, d) in enumerate(knots):
            s = d / span  # slope in axes-normalized units (the tau axis spans 1)
            dx = half / (1.0 + s * s) ** 0.5
            ax.plot([x - dx, x + dx], [y - d * dx, y + d * dx], color="tab:red", lw=1.0,
                    alpha=0.7, label=r"tangent, slope $d_k$" if i == 0 else None)
        for x in kx[1:-1]:
            ax.axvline(x, color="0.85", lw=0.8, zorder=0)
    if args.mean is not None:
        ax.axhline(args.mean, color="tab:green", ls="--", lw=1.2,
                   label=f"mean = {args.mean:.4g}")
    if args.cvar is not None:
        ax.axhline(args.cvar, color="tab:orange", ls=":", lw=1.5,
                   label=f"CVaR$_{{{args.cvar_alpha:g}}}$ = {args.cvar:.4g}")
        ax.axvspan(0.0, args.cvar_alpha, color="tab:orange", alpha=0.08, lw=0)
    ax.set_xlim(0.0, 1.0)
    ax.set_ylim(lo - 0.08 * span, hi + 0.08 * span)
    ax.set_xlabel(r"fraction $\tau$")
    ax.set_ylabel("return")
    ax.set_title(args.title)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=9, framealpha=0.9)
    fig.tight_layout()
    fig.savefig(args.out)
    plt.close(fig)


if __name__ == "__main__":
    main()
