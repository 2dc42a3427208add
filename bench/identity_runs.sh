#!/usr/bin/env bash
# Short fixed-seed runs of every preset, to show that a speed change does not change what is
# learned (issue 19): run it with the binary before and after, then compare.
#   bash bench/identity_runs.sh BINARY OUTDIR        # 32 runs, about 8 minutes on one core
#   bash bench/identity_runs.sh --compare DIR1 DIR2  # cmp every run's episodes.csv
# The runs: the 12 CartPole presets (4,000 steps, seed 3), the 4 gridworld presets (4,000
# steps; they clip gradients), and the 8 DDPG and 8 SAC critics on PointReach (3,000 steps,
# random actions and no updates for the first 500).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
if [ "${1:-}" = --compare ]; then
  a="$2" b="$3" same=0 differ=0
  for d in "$a"/*/; do
    n="$(basename "$d")"
    if cmp -s "$d/episodes.csv" "$b/$n/episodes.csv"; then same=$((same + 1)); else echo "differs: $n"; differ=$((differ + 1)); fi
  done
  echo "$same runs with the same episodes.csv, $differ differing"
  [ "$differ" -eq 0 ]
  exit
fi
bin="$(realpath "$1")" out="$(realpath -m "$2")"
mkdir -p "$out"
cd "$root"
run() { "$bin" --threads 1 train --quiet "$@"; }
for p in dqn qr iqn fqf ncqr mm ndqfn spl spl1 ndqfn1 spl-rnd ndqfn-uni; do
  run --config "configs/cartpole/$p.toml" --steps 4000 --seed 3 --set run.checkpoint_interval=1000 --out "$out/cartpole-$p"
done
for g in configs/gridworld/*.toml; do
  run --config "$g" --steps 4000 --seed 3 --out "$out/grid-$(basename "$g" .toml)"
done
for a in ddpg sac; do
  for f in configs/$a/*.toml; do
    run --config "$f" --steps 3000 --seed 3 --set run.env=PointReach --set agent.learning_starts=500 \
        --set agent.random_steps=500 --out "$out/$a-$(basename "$f" .toml)"
  done
done
