#!/usr/bin/python3
"""The fixed point of the quantile-Huber-projected distributional Bellman operator on the
stochastic Windy Gridworld, against a study's Monte-Carlo truth and learned functions.

    scripts/gridworld_projected_dp.py STUDY_DIR [--kappas 1,0.1,0] [--n 30]
    scripts/gridworld_projected_dp.py --self-test

What a quantile head trained to convergence with the quantile Huber loss (Eq. 6-7,
threshold kappa) can at best reach, with no function approximation and no sampling: for
the optimal policy on the exact model, every non-goal state keeps N values theta_i(s); one
application replaces theta_i(s) by the minimizer over q of the expected
rho^kappa_{tau_i}(r + Z' - q), where Z' is the mixture over next states of their N values
(each with weight 1/N; the goal gives 0). It is iterated to a fixed point. kappa = 0 is the
pure quantile loss (the W1 projection of QR-DQN's analysis). tau_i = (2i + 1) / 2N, as in
the study.

The model is written out here from include/splinerl/envs/windy_gridworld.h (wind of the
column moved from, move plus wind clipped once, a wind-free uniformly random direction
with probability random_prob). The optimal policy comes from value iteration; the script
checks that its path and values agree with the study's trajectory.csv.

Prints, per state on the path, W1 to the study's Monte-Carlo quantile function
(mc_quantiles.csv) of each fixed point, and, when the study has learned_quantiles.csv, the
median over runs of each method's W1 to the Monte-Carlo function and to the first kappa's
fixed point (medians, because a diverged run's W1 is in the hundreds or more). Uses numpy.
"""
import argparse
import csv
import os
import sys
from collections import defaultdict

import numpy as np

ROWS, COLS = 7, 10
WIND = [0, 0, 0, 1, 1, 1, 2, 2, 1, 0]
START, GOAL = (3, 0), (3, 7)
DIRS = [(-1, 0), (1, 0), (0, -1), (0, 1)]  # 0 up, 1 down, 2 left, 3 right


def move(cell, a, with_wind):
    r, c = cell
    dr, dc = DIRS[a]
    push = WIND[c] if with_wind else 0
    return (min(max(r + dr - push, 0), ROWS - 1), min(max(c + dc, 0), COLS - 1))


def transitions(cell, a, p):
    out = defaultdict(float)
    out[move(cell, a, True)] += 1.0 - p
    for d in range(4):
        out[move(cell, d, False)] += p / 4.0
    return out


CELLS = [(r, c) for r in range(ROWS) for c in range(COLS) if (r, c) != GOAL]


def value_iteration(p):
    v = {cell: 0.0 for cell in CELLS}
    v[GOAL] = 0.0
    for _ in range(100000):
        delta = 0.0
        for cell in CELLS:
            best = max(sum(w * (-1.0 + v[n]) for n, w in transitions(cell, a, p).items()) for a in range(4))
            delta = max(delta, abs(best - v[cell]))
            v[cell] = best
        if delta < 1e-12:
            break
    policy = {}
    for cell in CELLS:
        q = [sum(w * (-1.0 + v[n]) for n, w in transitions(cell, a, p).items()) for a in range(4)]
        policy[cell] = int(np.argmax(q))
    return v, policy


def huber_quantiles(atoms, weights, taus, kappa):
    """argmin_q sum_k w_k |tau - 1{x_k < q}| L_kappa(x_k - q), for each tau (bisection on
    the derivative, which is monotone in q); kappa = 0 gives the weighted quantile."""
    order = np.argsort(atoms, kind="stable")
    x, w = atoms[order], weights[order]
    if kappa == 0:
        cdf = np.cumsum(w)
        idx = np.searchsorted(cdf, taus * cdf[-1], side="left")
        return x[np.minimum(idx, len(x) - 1)]
    lo = np.full(len(taus), x[0] - 1.0)
    hi = np.full(len(taus), x[-1] + 1.0)
    t = taus[:, None]
    for _ in range(60):
        q = 0.5 * (lo + hi)
        u = x[None, :] - q[:, None]
        # minus the derivative of the loss in q: positive means the minimizer lies above q
        g = (np.where(u < 0, 1.0 - t, t) * np.clip(u, -kappa, kappa) * w[None, :]).sum(1)
        up = g > 0
        lo = np.where(up, q, lo)
        hi = np.where(up, hi, q)
    return 0.5 * (lo + hi)


def projected_fixed_point(policy, p, n, kappa, tol=1e-9, max_sweeps=20000):
    taus = (np.arange(n) + 0.5) / n
    theta = {cell: np.zeros(n) for cell in CELLS}
    outcome = {cell: list(transitions(cell, policy[cell], p).items()) for cell in CELLS}
    for sweep in range(max_sweeps):
        delta = 0.0
        for cell in CELLS:
            atoms, weights = [], []
            for nxt, w in outcome[cell]:
                if nxt == GOAL:
                    atoms.append(np.array([-1.0]))
                    weights.append(np.array([w]))
                else:
                    atoms.append(-1.0 + theta[nxt])
                    weights.append(np.full(n, w / n))
            new = huber_quantiles(np.concatenate(atoms), np.concatenate(weights), taus, kappa)
            delta = max(delta, float(np.abs(new - theta[cell]).max()))
            theta[cell] = new
        if delta < tol:
            return theta, sweep + 1
    sys.exit(f"gridworld_projected_dp: kappa {kappa} did not converge in {max_sweeps} sweeps (last change {delta})")


def w1_step(mc_sorted, q):
    """The study's W1: the MC quantile function at its cell midpoints against q as a step
    function on [i/N, (i+1)/N)."""
    m, n = len(mc_sorted), len(q)
    mid = (np.arange(m) + 0.5) / m
    return float(np.mean(np.abs(np.asarray(mc_sorted) - np.asarray(q)[np.minimum((mid * n).astype(int), n - 1)])))


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def self_test():
    """Checks that could fail; run by ctest (tests/CMakeLists.txt)."""
    rng = np.random.default_rng(0)
    x = rng.normal(size=401)
    w = np.full(len(x), 1.0 / len(x))
    taus = np.array([0.1, 0.5, 0.9])
    # kappa = 0: the weighted quantile (inverted CDF) of the atoms.
    q0 = huber_quantiles(x, w, taus, 0.0)
    assert np.allclose(q0, np.quantile(x, taus, method="inverted_cdf")), q0
    # A tiny kappa approaches the quantile; a huge one gives expectiles, whose tau = 0.5 is the mean.
    assert np.allclose(huber_quantiles(x, w, taus, 1e-6), q0, atol=1e-2)
    qe = huber_quantiles(x, w, taus, 1e6)
    assert abs(qe[1] - x.mean()) < 1e-6, (qe[1], x.mean())
    assert qe[0] > q0[0] and qe[2] < q0[2], "expectiles should lie inside the quantiles"
    # Without random moves the return is deterministic: every value of every state is minus
    # its shortest windy path length, whatever kappa.
    v, policy = value_iteration(0.0)
    for kappa in (0.0, 1.0):
        theta, _ = projected_fixed_point(policy, 0.0, 5, kappa)
        for cell in CELLS:
            assert np.allclose(theta[cell], v[cell], atol=1e-6), (kappa, cell, theta[cell], v[cell])
    assert abs(v[START] + 15) < 1e-9, v[START]  # Sutton & Barto's 15-step windy path
    # With random moves, the kappa = 0 fixed point's mean at the start is near the exact
    # optimal value (-17.02, mc_check.csv), and kappa = 1's lies below it (the downward shift).
    v1, policy1 = value_iteration(0.1)
    assert abs(v1[START] + 17.024) < 1e-3, v1[START]
    m0 = projected_fixed_point(policy1, 0.1, 30, 0.0)[0][START].mean()
    m1 = projected_fixed_point(policy1, 0.1, 30, 1.0)[0][START].mean()
    assert abs(m0 - v1[START]) < 0.5 and m1 < v1[START] - 0.5, (m0, m1, v1[START])
    print("gridworld_projected_dp self-test passed")


def main():
    if sys.argv[1:] == ["--self-test"]:
        self_test()
        return
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("study")
    ap.add_argument("--kappas", default="1,0.1,0")
    ap.add_argument("--n", type=int, default=30)
    ap.add_argument("--random-prob", type=float, default=None, help="default: the study's study.json")
    a = ap.parse_args()
    kappas = [float(k) for k in a.kappas.split(",")]
    p = a.random_prob
    if p is None:
        import json
        with open(os.path.join(a.study, "study.json")) as f:
            p = float(json.load(f)["random_prob"])

    v, policy = value_iteration(p)
    traj = read_csv(os.path.join(a.study, "trajectory.csv"))
    path = [(int(r["row"]), int(r["col"])) for r in traj if int(r["optimal_action"]) >= 0]
    for r in traj:
        cell = (int(r["row"]), int(r["col"]))
        if cell != GOAL and abs(v[cell] - float(r["value"])) > 1e-6:
            sys.exit(f"gridworld_projected_dp: value iteration gives {v[cell]} at {cell}, the study {r['value']}")
    mc = defaultdict(list)
    for r in read_csv(os.path.join(a.study, "mc_quantiles.csv")):
        mc[int(r["state"])].append(float(r["value"]))
    learned = defaultdict(lambda: defaultdict(list))  # method -> (seed, state) -> values
    lq_path = os.path.join(a.study, "learned_quantiles.csv")
    if os.path.exists(lq_path):
        for r in read_csv(lq_path):
            learned[r["method"]][(int(r["seed"]), int(r["state"]))].append(float(r["value"]))

    fixed = {}
    for k in kappas:
        theta, sweeps = projected_fixed_point(policy, p, a.n, k)
        fixed[k] = theta
        print(f"kappa {k:g}: fixed point after {sweeps} sweeps")
    print()
    methods = [m for m in ["spl", "ncqr", "ndqfn", "qr"] if m in learned] + sorted(set(learned) - {"spl", "ncqr", "ndqfn", "qr"})
    head = ["state", "cell", "MC mean"] + [f"fixed point kappa {k:g}: mean, W1 to MC" for k in kappas]
    head += [f"{m}: W1 to MC, median (runs)" for m in methods]
    head += [f"{m}: W1 to kappa {kappas[0]:g} fixed point, median" for m in methods]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    totals = defaultdict(list)
    for i, cell in enumerate(path):
        mcs = sorted(mc[i])
        row = [str(i), f"({cell[0]}, {cell[1]})", f"{np.mean(mcs):.2f}"]
        for k in kappas:
            w = w1_step(mcs, fixed[k][cell])
            totals[f"k{k}"].append(w)
            row.append(f"{fixed[k][cell].mean():.2f}, {w:.3f}")
        for m in methods:
            ws = [w1_step(mcs, vals) for (s, st), vals in learned[m].items() if st == i]
            totals[m].append(np.median(ws))
            row.append(f"{np.median(ws):.3f} ({len(ws)})")
        for m in methods:
            ws = [w1_step_q(vals, fixed[kappas[0]][cell]) for (s, st), vals in learned[m].items() if st == i]
            totals[m + "_fp"].append(np.median(ws))
            row.append(f"{np.median(ws):.3f}")
        print("| " + " | ".join(row) + " |")
    row = ["mean over states", "", ""] + [f"{np.mean(totals[f'k{k}']):.3f}" for k in kappas]
    row += [f"{np.mean(totals[m]):.3f}" for m in methods] + [f"{np.mean(totals[m + '_fp']):.3f}" for m in methods]
    print("| " + " | ".join(row) + " |")
    start = fixed[kappas[0]][path[0]]
    print(f"\nStart state, kappa {kappas[0]:g} fixed point at tau = 0.117, 0.517, 0.917: "
          f"{start[3]:.2f} {start[15]:.2f} {start[27]:.2f}")


def w1_step_q(a, b):
    """W1 between two quantile functions on the same N-cell grid (step functions)."""
    return float(np.mean(np.abs(np.asarray(a) - np.asarray(b))))


if __name__ == "__main__":
    main()
