#!/usr/bin/env bash
# DDPG and SAC updates side by side (issue 16): splinerl (bench/bench_agents, update/ and
# gemm/), the same update in PyTorch-Python (bench/python/bench_update.py, each combination
# in a fresh process, with glibc malloc as Python leaves it and with it tuned as splinerl
# tunes its own: mmap threshold 32 MiB, trim threshold 1 GiB), and the GEMM floor, at the
# HalfCheetahBullet sizes with the presets' networks, one thread. Prints a markdown table.
# Needs python3-torch (bash scripts/install-deps.sh --bench) and a Release build.
# Usage: bash bench/continuous_vs_python.sh [BUILD_DIR] [REPETITIONS]
# (CPU=n runs both sides on core n only, as in bench/dqn_vs_python.sh.)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$root/build}"
reps="${2:-3}"
combos="ddpg/expected ddpg/qr ddpg/spl sac/expected sac/qr sac/spl"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
pin=()
if [ -n "${CPU:-}" ]; then pin=(taskset -c "$CPU"); echo "continuous_vs_python: both sides on core $CPU" >&2; fi
/usr/bin/python3 "$root/bench/python/bench_update.py" --check-spline "$build/splinerl" >&2
filter="^(update|gemm)/($(echo $combos | sed 's/ /|/g'))\$"
"${pin[@]}" "$build/bench/bench_agents" --benchmark_filter="$filter" --benchmark_repetitions="$reps" \
    --benchmark_report_aggregates_only=true --benchmark_format=json --benchmark_min_time=1 \
    > "$tmp/cpp.json" 2> /dev/null
for c in $combos; do
  a="${c%/*}" h="${c#*/}"
  "${pin[@]}" /usr/bin/python3 "$root/bench/python/bench_update.py" --agent "$a" --head "$h" --updates 400 \
      --repeats "$reps" | tail -1 >> "$tmp/py-default.txt"
  GLIBC_TUNABLES=glibc.malloc.mmap_threshold=33554432:glibc.malloc.trim_threshold=1073741824 \
      "${pin[@]}" /usr/bin/python3 "$root/bench/python/bench_update.py" --agent "$a" --head "$h" --updates 400 \
      --repeats "$reps" | tail -1 >> "$tmp/py-tuned.txt"
done
/usr/bin/python3 - "$tmp" $combos <<'PY'
import json, re, sys
tmp, combos = sys.argv[1], sys.argv[2:]
cpp = {}
for b in json.load(open(f"{tmp}/cpp.json"))["benchmarks"]:
    if b.get("aggregate_name") == "median":
        cpp[b["run_name"]] = b["real_time"]  # microseconds
def py(name):
    out = {}
    for line in open(f"{tmp}/{name}.txt"):
        m = re.match(r"python/(\S+): ([0-9.]+) us/update", line)
        out[m.group(1)] = float(m.group(2))
    return out
pd, pt = py("py-default"), py("py-tuned")
print("| agent/head | splinerl (ms) | GEMM floor (ms) | splinerl / floor | Python (ms) | Python, malloc tuned (ms) | Python / splinerl (tuned) |")
print("|---|---|---|---|---|---|---|")
for c in combos:
    u, g = cpp[f"update/{c}"] / 1e3, cpp[f"gemm/{c}"] / 1e3
    print(f"| {c} | {u:.2f} | {g:.2f} | {u / g:.2f} | {pd[c] / 1e3:.2f} | {pt[c] / 1e3:.2f} | {pd[c] / 1e3 / u:.2f} ({pt[c] / 1e3 / u:.2f}) |")
base = cpp["update/ddpg/expected"]
print(f"\nDDPG+SPL / plain DDPG: {cpp['update/ddpg/spl'] / base:.2f}; DDPG+QR / plain DDPG: {cpp['update/ddpg/qr'] / base:.2f}")
PY
