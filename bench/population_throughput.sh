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
# CPU=n pins every run to core n.
#
# The rate is differential, so that what a run pays once (process start, env and network
# setup, the steps before learning starts, the final checkpoint) counts for neither side:
# each configuration runs twice, to agent.learning_starts steps (no updates) and to STEPS,
# and the rate is the difference in updates over the difference in wall time of the whole
# `train` process. (A run's own summary.json leaves out its setup but population.json
# includes every member's, which made short populations look slower than they are.)
# Prints per run: preset, members, updates, the wall-time difference, updates/s, and the
# ratio to the lone run's.
set -euo pipefail
bin=$(realpath "$1"); steps=${2:-4000}; shift $(( $# >= 2 ? 2 : 1 ))
presets=("$@"); [ ${#presets[@]} -gt 0 ] || presets=(cartpole/spl cartpole/qr cartpole/dqn cartpole/iqn)
root=$(cd "$(dirname "$0")/.." && pwd)
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
sets=(--set run.eval_interval=0 --set run.checkpoint_interval=100000000)
for kv in ${SET:-}; do sets+=(--set "$kv"); done
pin=(); [ -z "${CPU:-}" ] || pin=(taskset -c "$CPU")
# Wall seconds and updates (all members) of one `train` process: timed STEPS [SEEDS].
timed() {
  local n=$1 seeds=${2:-} t0 t1
  rm -rf "$work/run"
  t0=$(date +%s.%N)
  if [ -z "$seeds" ]; then
    "${pin[@]}" "$bin" train --config "$cfg" --steps "$n" "${sets[@]}" --out "$work/run" --quiet > /dev/null
  else
    "${pin[@]}" "$bin" train --config "$cfg" --steps "$n" "${sets[@]}" --seeds "$seeds" --out "$work/run" --quiet > /dev/null
  fi
  t1=$(date +%s.%N)
  python3 - "$work/run" "$t0" "$t1" <<'PY'
import json, os, sys
d = sys.argv[1]
f = os.path.join(d, "population.json")
u = json.load(open(f))["updates_this_invocation"] if os.path.exists(f) else json.load(open(os.path.join(d, "summary.json")))["updates"]
print(float(sys.argv[3]) - float(sys.argv[2]), u)
PY
}
printf '%-16s %7s %8s %8s %10s %6s\n' preset members updates wall_s updates/s ratio
for p in "${presets[@]}"; do
  cfg="$root/configs/$p.toml"
  base=$(python3 - "$cfg" ${SET:-} <<'PY'
import sys, tomllib
c = tomllib.load(open(sys.argv[1], "rb"))
v = c["agent"]["learning_starts"]
for kv in sys.argv[2:]:
    k, _, x = kv.partition("=")
    if k == "agent.learning_starts": v = int(x)
print(v)
PY
)
  lone=""
  for n in lone 1 2 4 8 16; do
    seeds=""; [ "$n" = lone ] || seeds="0-$((n - 1))"
    read -r w0 u0 <<< "$(timed "$base" "$seeds")"
    read -r w1 u1 <<< "$(timed "$steps" "$seeds")"
    read -r line rate <<< "$(python3 -c "
w=$w1-$w0; u=$u1-$u0; r=u/w
print(f'{u}|{w:.2f}|{r:.0f}', r)")"
    [ -n "$lone" ] || lone=$rate
    IFS='|' read -r u w r <<< "$line"
    printf '%-16s %7s %8s %8s %10s %6.2f\n' "$p" "$n" "$u" "$w" "$r" "$(python3 -c "print($rate/$lone)")"
  done
done
