#!/usr/bin/env bash
# SPL with the range softplus(alpha) (head.scale_map = "softplus") instead of Eq. 13's
# exp(alpha), on the seeds whose exp-range runs diverged: kappa = 1 seeds 1 and 5 (the
# committed 5,000-episode study) and kappa = 0.1 seeds 0 and 2 (gridworld-huber-fixed-point).
# Otherwise configs/gridworld/spl.toml. Two runs at a time.
#   bash docs/results/gridworld-softplus/run.sh OUT_DIR [EPISODES]
set -euo pipefail
out=${1:?usage: run.sh OUT_DIR [EPISODES]}
episodes=${2:-2000}
bin=${SPLINERL_BIN:-./build/splinerl}
run() {  # run KAPPA SEED (continues a stopped run from its last checkpoint)
  local dir=$out/kappa$1-seed$2
  local args=(--config configs/gridworld/spl.toml --seed "$2" --set head.scale_map=softplus
              --set head.huber_kappa="$1")
  [ -e "$dir/checkpoints/latest.pt" ] && args=(--resume)
  "$bin" --threads 1 train --quiet "${args[@]}" --episodes "$episodes" --out "$dir" >> "$dir.log" 2>&1
}
mkdir -p "$out"
run 1 1 & run 1 5 & wait
run 0.1 0 & run 0.1 2 & wait
