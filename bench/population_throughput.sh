#!/usr/bin/env bash
# Updates per second of one core against population size (issue 19): a lone run of a
# preset, then populations of 1, 2, 4, 8 and 16 seeds (`splinerl train --seeds`), each for
# the same env steps per member, no evaluations, one checkpoint at the end.
#   bash bench/population_throughput.sh BINARY [STEPS] [PRESET...]
# PRESET: a config under configs/ without .toml (default: cartpole/spl cartpole/qr
# cartpole/dqn cartpole/iqn). SET="key=value ..." adds config overrides to every run, e.g.
# for DDPG/SAC on a short budget:
#   SET="run.env=HalfCheetahBullet agent.learning_starts=500 agent.random_steps=500" \
#     bash bench/population_throughput.sh build/splinerl 2000 ddpg/expected sac/expected
# Prints one line per run: preset, members, updates, wall seconds of the whole `train`
# process (startup, env and network setup, training, final checkpoint), updates per
# second over that wall time, and the ratio to the lone run's, which is timed the same
# way. (A run's own summary.json counts only its training loop, so for short runs it would
# flatter the lone run against a population, whose population.json includes every
# member's setup.) CPU=n pins every run to core n.
set -euo pipefail
bin=$(realpath "$1"); steps=${2:-4000}; shift $(( $# >= 2 ? 2 : 1 ))
presets=("$@"); [ ${#presets[@]} -gt 0 ] || presets=(cartpole/spl cartpole/qr cartpole/dqn cartpole/iqn)
root=$(cd "$(dirname "$0")/.." && pwd)
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
sets=(--set run.eval_interval=0 --set run.checkpoint_interval=100000000)
for kv in ${SET:-}; do sets+=(--set "$kv"); done
pin=(); [ -z "${CPU:-}" ] || pin=(taskset -c "$CPU")
now() { date +%s.%N; }
printf '%-16s %7s %8s %8s %10s %6s\n' preset members updates wall_s updates/s ratio
for p in "${presets[@]}"; do
  cfg="$root/configs/$p.toml"
  t0=$(now)
  "${pin[@]}" "$bin" train --config "$cfg" --steps "$steps" "${sets[@]}" --out "$work/lone" --quiet > /dev/null
  t1=$(now)
  read -r lone_u lone <<< "$(python3 -c "import json;u=json.load(open('$work/lone/summary.json'))['updates'];print(u, u/($t1-$t0))")"
  printf '%-16s %7s %8s %8.2f %10.0f %6.2f\n' "$p" lone "$lone_u" "$(python3 -c "print($t1-$t0)")" "$lone" 1
  rm -rf "$work/lone"
  for n in 1 2 4 8 16; do
    t0=$(now)
    "${pin[@]}" "$bin" train --config "$cfg" --steps "$steps" "${sets[@]}" --seeds "0-$((n - 1))" --out "$work/pop" --quiet > /dev/null
    t1=$(now)
    python3 - "$work/pop/population.json" "$p" "$n" "$lone" "$(python3 -c "print($t1-$t0)")" <<'PY'
import json, sys
j = json.load(open(sys.argv[1]))
wall = float(sys.argv[5])
ups = j["updates_this_invocation"] / wall
print(f"{sys.argv[2]:<16} {sys.argv[3]:>7} {j['updates_this_invocation']:>8} {wall:>8.2f} {ups:>10.0f} {ups / float(sys.argv[4]):>6.2f}")
PY
    rm -rf "$work/pop"
  done
done
