#!/usr/bin/env bash
# The values each finished run's final critic predicts at 5 start states
# (`splinerl values --json`), as CSV on stdout: variant,seed,min,max,mean_min,mean_max
# (min and max over every quantile; mean_*: over the means the agent acts on).
#   bash values.sh RUNS_DIR > values.csv
set -euo pipefail
dir=${1:?usage: values.sh RUNS_DIR}
bin=${SPLINERL_BIN:-./build/splinerl}
echo "variant,seed,min,max,mean_min,mean_max"
for run in "$dir"/*/seed*/; do
  [ -e "$run/summary.json" ] || continue
  run=${run%/}
  variant=$(basename "$(dirname "$run")")
  seed=${run##*/seed}
  "$bin" --threads 1 values --json --states 5 --run "$run" |
    /usr/bin/python3 -c "
import json, sys
j = json.load(sys.stdin)
means = [r['mean'] for r in j['values']]
print('$variant,$seed,%.6g,%.6g,%.6g,%.6g' % (j['min'], j['max'], min(means), max(means)))"
done
