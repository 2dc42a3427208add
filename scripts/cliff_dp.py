#!/usr/bin/python3
"""Exact return distributions on CliffWalking (src/envs/cliff_walking.cpp) by distributional
dynamic programming: what a learner with a perfect critic would do under agent.risk.

Returns are whole numbers (-1 a step, the cliff's reward on falling, gamma 1), so every
return distribution is a probability vector over 0, -1, ..., -L. For a policy pi,
Z(s, a) = sum over s' of P(s' | s, a) (r + Z(s', pi(s'))) is iterated to its fixed point;
the policy is then made greedy in the chosen measure of Z(s, a) (the mean, or the lower-tail
CVaR at a level), and both steps repeat until the policy stops changing. For the mean this
is policy iteration; for CVaR it is the policy that DQN with agent.risk = cvar:ALPHA aims
at (greedy in the measure at every state, with the bootstrapped next-state distribution
the same policy's), which is not the policy whose own return has the best CVaR at the
start. The 100-step limit is not modelled (these policies end long before it).

    /usr/bin/python3 scripts/cliff_dp.py [--slip 0.01] [--cliff -50] [--risk mean|cvar:0.1] [--init up|mean]

Greedy-in-CVaR policies can have more than one fixed point; --init chooses where the
iteration starts (every state moving up, or the mean's optimal policy).

Prints the policy's path from the start (the moves without slips), and the start state's
return distribution under it: mean, sd, CVaR at 0.1 and 0.25, the probability of falling.
"""
import argparse

import numpy as np

ROWS, COLS = 4, 12
MOVES = [(-1, 0), (1, 0), (0, -1), (0, 1)]  # up, down, left, right
NAMES = "UDLR"
START, GOAL = (3, 0), (3, 11)


def is_cliff(r, c):
    return r == ROWS - 1 and 1 <= c <= COLS - 2


def step(r, c, a):
    return min(max(r + MOVES[a][0], 0), ROWS - 1), min(max(c + MOVES[a][1], 0), COLS - 1)


def measure(p, risk):
    """p [..., L+1] over returns 0, -1, ..., -L -> the mean or the lower-tail CVaR."""
    L = p.shape[-1] - 1
    g = -np.arange(L + 1, dtype=float)
    if risk == "mean":
        return (p * g).sum(-1)
    alpha = float(risk.split(":")[1])
    # Worst returns first: index L down to 0.
    q = p[..., ::-1]
    gq = g[::-1]
    before = np.cumsum(q, -1) - q  # mass strictly worse than each return
    take = np.clip(alpha - before, 0.0, q)
    return (take * gq).sum(-1) / alpha


def solve(slip, cliff, risk, init=None, L=400, sweeps=300):
    states = [(r, c) for r in range(ROWS) for c in range(COLS) if not is_cliff(r, c) and (r, c) != GOAL]
    index = {s: i for i, s in enumerate(states)}
    # Outcomes of (s, a): (probability, next state index or -1 when terminal, reward index).
    cliff_j = int(round(-cliff))
    outcomes = {}
    for s in states:
        for a in range(4):
            probs = np.full(4, slip / 4)
            probs[a] += 1 - slip
            out = []
            for b in range(4):
                n = step(*s, b)
                if is_cliff(*n):
                    out.append((probs[b], -1, cliff_j))
                elif n == GOAL:
                    out.append((probs[b], -1, 1))
                else:
                    out.append((probs[b], index[n], 1))
            outcomes[(s, a)] = out
    policy = np.zeros(len(states), dtype=int) if init is None else init.copy()
    Z = np.zeros((len(states), L + 1))
    Z[:, 0] = 1.0
    for iterations in range(1, 51):
        for _ in range(sweeps):
            Znew = np.zeros_like(Z)
            for i, s in enumerate(states):
                for p, n, j in outcomes[(s, policy[i])]:
                    if n < 0:
                        Znew[i, min(j, L)] += p
                    else:
                        shifted = np.zeros(L + 1)
                        shifted[j:] = Z[n, : L + 1 - j]
                        shifted[L] += Z[n, L + 1 - j:].sum()
                        Znew[i] += p * shifted
            Z = Znew
        # Z(s, a) for every action, and the greedy policy in the measure.
        Q = np.zeros((len(states), 4, L + 1))
        for i, s in enumerate(states):
            for a in range(4):
                for p, n, j in outcomes[(s, a)]:
                    if n < 0:
                        Q[i, a, min(j, L)] += p
                    else:
                        Q[i, a, j:] += p * Z[n, : L + 1 - j]
                        Q[i, a, L] += p * Z[n, L + 1 - j:].sum()
        m = measure(Q, risk)
        new = policy.copy()
        for i in range(len(states)):
            if m[i].max() > m[i, policy[i]] + 1e-9:
                new[i] = int(np.argmax(m[i]))
        if (new == policy).all():
            break
        policy = new
    return states, index, policy, Z, iterations


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--slip", type=float, default=0.01)
    ap.add_argument("--cliff", type=float, default=-50.0)
    ap.add_argument("--risk", default="mean")
    ap.add_argument("--init", choices=["up", "mean"], default="up",
                    help="the first policy: every state moves up, or the mean's optimal policy")
    a = ap.parse_args()
    init = None if a.init == "up" else solve(a.slip, a.cliff, "mean")[2]
    states, index, policy, Z, iterations = solve(a.slip, a.cliff, a.risk, init)
    path, s = [], START
    for _ in range(60):
        if s not in index:
            break
        act = policy[index[s]]
        path.append(NAMES[act])
        s = step(*s, act)
        if is_cliff(*s):
            path.append("(cliff)")
            break
    z = Z[index[START]]
    g = -np.arange(len(z), dtype=float)
    mean = (z * g).sum()
    sd = np.sqrt((z * (g - mean) ** 2).sum())
    fall = z[int(round(-a.cliff)):].sum()  # a fall's return is at or below the cliff reward
    moves = sum(1 for m in path if m in NAMES)
    print(f"slip {a.slip} cliff {a.cliff} risk {a.risk} (from '{a.init}', {iterations} improvements): path {''.join(path)} ({moves} moves)")
    print(f"  start state: mean {mean:.2f}  sd {sd:.2f}  cvar0.1 {measure(z, 'cvar:0.1'):.2f}  "
          f"cvar0.25 {measure(z, 'cvar:0.25'):.2f}  P(return <= cliff) {fall:.3f}")


if __name__ == "__main__":
    main()
