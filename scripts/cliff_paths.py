#!/usr/bin/env python3
"""Monte-Carlo returns of the three straight paths on CliffWalking (src/envs/cliff_walking.cpp):
up to row R (0, 1 or 2), right to the last column, down to the goal. Prints each path's mean,
CVaR at 0.1 and 0.25 and standard deviation; the numbers in include/splinerl/envs/cliff_walking.h.

    /usr/bin/python3 scripts/cliff_paths.py [--slip 0.01] [--cliff -50] [--episodes 5000]
"""
import argparse

import numpy as np

ROWS, COLS = 4, 12
MOVES = [(-1, 0), (1, 0), (0, -1), (0, 1)]  # up, down, left, right


def path_action(r, c, row):
    if c == COLS - 1:
        return 1  # down to the goal
    if r > row:
        return 0
    if r < row:
        return 1
    return 3


def returns(row, slip, cliff, episodes, max_steps=100, seed=0):
    rng = np.random.default_rng(seed)
    out = np.empty(episodes)
    for e in range(episodes):
        r, c, g = ROWS - 1, 0, 0.0
        for _ in range(max_steps):
            a = path_action(r, c, row)
            if rng.random() < slip:
                a = int(rng.integers(4))
            r = min(max(r + MOVES[a][0], 0), ROWS - 1)
            c = min(max(c + MOVES[a][1], 0), COLS - 1)
            if r == ROWS - 1 and 1 <= c <= COLS - 2:
                g += cliff
                break
            g -= 1
            if r == ROWS - 1 and c == COLS - 1:
                break
        out[e] = g
    return out


def cvar(x, level):
    x = np.sort(x)
    return x[: max(1, int(level * len(x)))].mean()


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--slip", type=float, default=0.01)
    p.add_argument("--cliff", type=float, default=-50.0)
    p.add_argument("--episodes", type=int, default=5000)
    a = p.parse_args()
    print("path    mean   cvar0.1  cvar0.25  std")
    for row in range(3):
        g = returns(row, a.slip, a.cliff, a.episodes)
        print(f"row {row} {g.mean():7.1f} {cvar(g, 0.1):8.1f} {cvar(g, 0.25):8.1f} {g.std():6.1f}")


if __name__ == "__main__":
    main()
