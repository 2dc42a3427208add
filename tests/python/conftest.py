"""Shared helpers of the Python tests: the splinerl binary, and the CLI's random policy.

ctest runs these with PYTHONPATH=build/python and SPLINERL_BINARY=build/splinerl
(python/CMakeLists.txt). By hand:
    PYTHONPATH=build/python SPLINERL_BINARY=build/splinerl /usr/bin/python3 -m pytest tests/python
"""
import json
import os
import subprocess

import pytest

import splinerl  # noqa: F401  (first: it pins the CPU kernels before any torch operation)
import torch

HERE = os.path.dirname(os.path.abspath(__file__))
SOURCE_DIR = os.environ.get("SPLINERL_SOURCE_DIR", os.path.dirname(os.path.dirname(HERE)))
BINARY = os.environ.get("SPLINERL_BINARY", os.path.join(SOURCE_DIR, "build", "splinerl"))


def run_cli(*args, stdin=None, check=True):
    """Runs the splinerl binary; returns the CompletedProcess (text)."""
    if not os.path.exists(BINARY):
        pytest.fail(f"the splinerl binary is not built: {BINARY} (set SPLINERL_BINARY)")
    p = subprocess.run([BINARY, *args], input=stdin, capture_output=True, text=True, timeout=120)
    if check and p.returncode != 0:
        pytest.fail(f"splinerl {' '.join(args)} exited {p.returncode}: {p.stderr.strip()}")
    return p


def run_cli_json(*args, stdin=None):
    return json.loads(run_cli(*args, stdin=stdin).stdout)


MASK64 = (1 << 64) - 1


class MT19937_64:
    """std::mt19937_64 (the C++ standard fixes its every output), for the policy of
    `splinerl rollout` (apps/cmd_rollout.cpp)."""

    def __init__(self, seed):
        mt = [seed & MASK64]
        for i in range(1, 312):
            mt.append((6364136223846793005 * (mt[-1] ^ (mt[-1] >> 62)) + i) & MASK64)
        self.mt, self.i = mt, 312

    def _twist(self):
        mt = self.mt
        for i in range(312):
            x = (mt[i] & 0xFFFFFFFF80000000) | (mt[(i + 1) % 312] & 0x7FFFFFFF)
            xa = x >> 1
            if x & 1:
                xa ^= 0xB5026F5AA96619E9
            mt[i] = mt[(i + 156) % 312] ^ xa
        self.i = 0

    def __call__(self):
        if self.i >= 312:
            self._twist()
        x = self.mt[self.i]
        self.i += 1
        x ^= (x >> 29) & 0x5555555555555555
        x ^= (x << 17) & 0x71D67FFFEDA60000
        x ^= (x << 37) & 0xFFF7EEE000000000
        x ^= x >> 43
        return x & MASK64


class RolloutPolicy:
    """The random policy of `splinerl rollout --seed S`: uniform actions from the top 53
    bits of mt19937_64 seeded with S ^ 0x706f6c696379."""

    def __init__(self, seed, space):
        self.g = MT19937_64(seed ^ 0x706F6C696379)
        self.space = space

    def u(self):
        return float(self.g() >> 11) * 2.0 ** -53

    def __call__(self):
        s = self.space
        if not hasattr(s, "low"):  # discrete
            return int(self.u() * s.n)
        return [float(lo) + (float(hi) - float(lo)) * self.u() for lo, hi in zip(s.low, s.high)]


@pytest.fixture(autouse=True)
def one_thread():
    """One LibTorch thread, as the CLI uses by default (and a fixed torch seed)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    yield
    torch.set_num_threads(threads)
