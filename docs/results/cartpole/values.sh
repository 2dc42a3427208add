#!/usr/bin/env bash
# The values each finished run's final critic predicts at 5 start states (`splinerl values
# --json --states 5`), as CSV on stdout: preset,seed,min,max,mean_min,mean_max (min and max
# over every quantile; mean_*: over the means the agent acts on). CartPole allows at most
# 1 / (1 - 0.99) = 100.
#   SPLINERL_BIN=... bash values.sh SWEEP_DIR > values.csv
set -euo pipefail
dir=${1:?usage: values.sh SWEEP_DIR}
bin=${SPLINERL_BIN:-./build/splinerl}
echo "preset,seed,min,max,mean_min,mean_max"
for run in "$dir"/runs/cartpole/*/seed*/; do
  run=${run%/}
  [ -e "$run/summary.json" ] || continue
  preset=$(basename "$(dirname "$run")")
  seed=${run##*/seed}
  "$bin" --threads 1 values --json --states 5 --run "$run" |
    /usr/bin/python3 -c "
import json, sys
j = json.load(sys.stdin)
means = [r['mean'] for r in j['values']]
print('$preset,$seed,%.6g,%.6g,%.6g,%.6g' % (j['min'], j['max'], min(means), max(means)))"
done
