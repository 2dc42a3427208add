#!/usr/bin/env bash
# DQN updates side by side (issue 19): splinerl (bench/bench_dqn, update/<preset>: one
# DqnAgent::update()) and the same update in PyTorch-Python
# (bench/python/bench_dqn_update.py), for the CartPole presets, at bench_dqn's sizes
# (4-number observation, 2 actions, 4,096 transitions in the replay buffer, batch 32,
# [128, 128], one thread). Per preset, in turn: the C++ benchmark, then the Python script
# in a fresh process with glibc malloc as Python leaves it, then again with it tuned as
# splinerl tuned glibc's before it linked tcmalloc (mmap threshold 32 MiB, trim threshold
# 1 GiB), and once more with tcmalloc preloaded (LD_PRELOAD, as PyTorch's CPU performance
# guide suggests; the library splinerl links, cmake/Tcmalloc.cmake), so that the four
# figures of a row are measured minutes apart at most. Prints a markdown table (medians,
# microseconds per update) and each target of the issue (3x for every update, 5x for SPL).
# Needs python3-torch (bash scripts/install-deps.sh --bench) and a Release build.
# Usage: bash bench/dqn_vs_python.sh [BUILD_DIR] [REPETITIONS] [PRESETS...]
# (UPDATES=n sets the Python updates per repetition, default 2000. CPU=n runs both sides on
# core n only (taskset): the two cores of the project machine differ by up to 1.5x in speed,
# 2026-12-22, so unpinned figures depend on where the scheduler put each process.)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$root/build}"
reps="${2:-3}"
shift $(( $# < 2 ? $# : 2 ))
presets="${*:-dqn qr iqn fqf ncqr mm ndqfn spl spl1 ndqfn1 spl-rnd ndqfn-uni}"
updates="${UPDATES:-2000}"
pin=()
if [ -n "${CPU:-}" ]; then pin=(taskset -c "$CPU"); echo "dqn_vs_python: both sides on core $CPU" >&2; fi
py="$root/bench/python/bench_dqn_update.py"
tmp="$(mktemp -d)"
arch=$(dpkg-architecture -qDEB_HOST_MULTIARCH 2>/dev/null || echo x86_64-linux-gnu)
tcmalloc="/usr/lib/$arch/libtcmalloc_minimal.so.4"
[ -e "$tcmalloc" ] || { echo "dqn_vs_python: $tcmalloc is missing (bash scripts/install-deps.sh)" >&2; exit 1; }
trap 'rm -rf "$tmp"' EXIT
# The Python side's own checks: its spline against splinerl's, its networks' sizes against
# the C++ ones and a fit of one fixed batch per preset.
/usr/bin/python3 "$root/bench/python/bench_update.py" --check-spline "$build/splinerl" >&2
for p in $presets; do
  /usr/bin/python3 "$py" --check --preset "$p" >&2
done
for p in $presets; do
  "${pin[@]}" "$build/bench/bench_dqn" --benchmark_filter="^update/$p\$" --benchmark_repetitions="$reps" \
      --benchmark_report_aggregates_only=true --benchmark_format=json --benchmark_min_time=1 \
      > "$tmp/cpp-$p.json" 2> /dev/null
  "${pin[@]}" /usr/bin/python3 "$py" --preset "$p" --updates "$updates" --warmup 20 --repeats "$reps" --threads 1 \
      | tail -1 >> "$tmp/py-default.txt"
  GLIBC_TUNABLES=glibc.malloc.mmap_threshold=33554432:glibc.malloc.trim_threshold=1073741824 \
      "${pin[@]}" /usr/bin/python3 "$py" --preset "$p" --updates "$updates" --warmup 20 --repeats "$reps" --threads 1 \
      | tail -1 >> "$tmp/py-tuned.txt"
  LD_PRELOAD="$tcmalloc" "${pin[@]}" /usr/bin/python3 "$py" --preset "$p" --updates "$updates" --warmup 20 --repeats "$reps" \
      --threads 1 | tail -1 >> "$tmp/py-tcmalloc.txt"
  echo "done: $p" >&2
done
/usr/bin/python3 - "$tmp" $presets <<'PY'
import json, re, sys
tmp, presets = sys.argv[1], sys.argv[2:]
cpp = {}
for p in presets:
    report = json.load(open(f"{tmp}/cpp-{p}.json"))
    malloc = report["context"].get("malloc", "glibc")
    runs = report["benchmarks"]
    # The median of the repetitions (one repetition reports no aggregates: that run itself).
    b = [r for r in runs if r.get("aggregate_name") == "median"] or runs
    assert b[0]["run_name"] == f"update/{p}" and b[0]["time_unit"] == "us", b[0]
    cpp[p] = b[0]["real_time"]
def py(name):
    out = {}
    for line in open(f"{tmp}/{name}.txt"):
        m = re.match(r"python/(\S+): ([0-9.]+) us/update", line)
        out[m.group(1)] = float(m.group(2))
    return out
sides = [("Python", py("py-default")), ("Python tuned", py("py-tuned")), ("Python tcmalloc", py("py-tcmalloc"))]
print(f"splinerl's malloc: {malloc}")
print()
print("| preset | splinerl (us) | " + " | ".join(f"{n} (us)" for n, _ in sides) + " | "
      + " | ".join(f"{n} / splinerl" for n, _ in sides) + " |")
print("|---|---|" + "---|" * (2 * len(sides)))
for p in presets:
    print(f"| {p} | {cpp[p]:.0f} | " + " | ".join(f"{d[p]:.0f}" for _, d in sides) + " | "
          + " | ".join(f"{d[p] / cpp[p]:.2f}" for _, d in sides) + " |")
print()
for label, ps, goal in [("every update", presets, 3.0), ("SPL", [p for p in presets if p.startswith("spl")], 5.0)]:
    if not ps:
        continue
    verdicts = []
    for name, d in sides:
        w = min(ps, key=lambda p: d[p] / cpp[p])
        r = d[w] / cpp[w]
        verdicts.append(f"against {name} {'met' if r >= goal else 'NOT met'} (smallest ratio {r:.2f}, {w})")
    print(f"{label} at least {goal:g}x faster: " + "; ".join(verdicts))
PY
