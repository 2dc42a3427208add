#!/usr/bin/env bash
# SPL on the gridworld at one Huber threshold and one range map, for the given seeds, two
# runs at a time; otherwise configs/gridworld/spl.toml. Continues stopped runs.
#   bash docs/results/gridworld-softplus/seeds.sh OUT_DIR EPISODES exp|softplus KAPPA SEED...
set -euo pipefail
out=${1:?usage: seeds.sh OUT_DIR EPISODES exp|softplus KAPPA SEED...}
episodes=${2:?episodes}
map=${3:?exp or softplus}
kappa=${4:?kappa}
shift 4
bin=${SPLINERL_BIN:-./build/splinerl}
run() {  # run SEED
  local dir=$out/$map-kappa$kappa-seed$1
  local args=(--config configs/gridworld/spl.toml --seed "$1" --set head.scale_map="$map"
              --set head.huber_kappa="$kappa")
  [ -e "$dir/checkpoints/latest.pt" ] && args=(--resume)
  "$bin" --threads 1 train --quiet "${args[@]}" --episodes "$episodes" --out "$dir" >> "$dir.log" 2>&1
}
mkdir -p "$out"
while [ $# -gt 0 ]; do
  run "$1" &
  if [ $# -gt 1 ]; then run "$2" & fi
  wait
  shift $(( $# > 1 ? 2 : 1 ))
done
