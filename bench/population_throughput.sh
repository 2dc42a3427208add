#!/usr/bin/env bash
# Updates per second of one core against population size (issue 19): a lone run of a
# preset, then populations of 1, 2, 4, 8 and 16 seeds (`splinerl train --seeds`), each for
# the same env steps per member, no evaluations, one checkpoint at the end.
#   bash bench/population_throughput.sh BINARY [STEPS] [PRESET...]
# PRESET: a config under configs/ without .toml (default: cartpole/spl cartpole/qr
# cartpole/dqn cartpole/iqn). Prints one line per run: preset, members, updates, wall
# seconds, updates/s, and the ratio to the lone run's updates/s.
set -euo pipefail
bin=$(realpath "$1"); steps=${2:-4000}; shift $(( $# >= 2 ? 2 : 1 ))
presets=("$@"); [ ${#presets[@]} -gt 0 ] || presets=(cartpole/spl cartpole/qr cartpole/dqn cartpole/iqn)
root=$(cd "$(dirname "$0")/.." && pwd)
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
sets=(--set run.eval_interval=0 --set run.checkpoint_interval=100000000)
printf '%-16s %7s %8s %8s %10s %6s\n' preset members updates wall_s updates/s ratio
for p in "${presets[@]}"; do
  cfg="$root/configs/$p.toml"
  "$bin" train --config "$cfg" --steps "$steps" "${sets[@]}" --out "$work/lone" --quiet > /dev/null
  lone=$(python3 -c "import json;print(json.load(open('$work/lone/summary.json'))['updates_per_second'])")
  lone_u=$(python3 -c "import json;print(json.load(open('$work/lone/summary.json'))['updates'])")
  printf '%-16s %7s %8s %8s %10.0f %6.2f\n' "$p" lone "$lone_u" - "$lone" 1
  rm -rf "$work/lone"
  for n in 1 2 4 8 16; do
    "$bin" train --config "$cfg" --steps "$steps" "${sets[@]}" --seeds "0-$((n - 1))" --out "$work/pop" --quiet > /dev/null
    python3 - "$work/pop/population.json" "$p" "$n" "$lone" <<'PY'
import json, sys
j = json.load(open(sys.argv[1]))
ups = j["updates_per_second"]
print(f"{sys.argv[2]:<16} {sys.argv[3]:>7} {j['updates_this_invocation']:>8} {j['wall_seconds']:>8.2f} {ups:>10.0f} {ups / float(sys.argv[4]):>6.2f}")
PY
    rm -rf "$work/pop"
  done
done
