#!/usr/bin/env bash
# Installs, builds and trains SPL-DQN on stochastic CartPole with the default preset
# (configs/cartpole/spl.toml: Table 2 of the paper, 800 episodes), then evaluates its final
# policy and the best one of its evaluations during training (run.eval_interval), and
# prints the values its critic predicts at a few start states beside the bound that
# CartPole's rewards and gamma put on every value (1 / (1 - 0.99) = 100).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh --target splinerl
out=${1:-runs/cartpole-spl-seed0}
if [ -e "$out/episodes.csv" ]; then
  echo "main.sh: $out already holds a run; pass another directory as the first argument" >&2
  exit 1
fi
./build/splinerl train --config configs/cartpole/spl.toml --out "$out"
./build/splinerl eval --run "$out" --episodes 20 --checkpoint latest
./build/splinerl eval --run "$out" --episodes 20 --checkpoint best
./build/splinerl values --run "$out" --checkpoint latest
