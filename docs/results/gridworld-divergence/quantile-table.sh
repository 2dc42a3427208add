#!/bin/bash
# usage: quantile-table.sh RUN [STATES]  (STATES: row,col pairs separated by spaces;
# default: the start (3,0), mid path (0,6) and next to the goal (4,8))
# Prints, per state, each action's mean and its quantiles at tau = 0, 0.1, 0.5, 0.9 and 1,
# as a Markdown table; the greedy action is starred. Actions 0-3: up, down, left, right.
# Needs the run's checkpoint (checkpoints/latest.pt) and `splinerl` (or $SPLINERL).
set -euo pipefail
run=$1
shift
states=${*:-3,0 0,6 4,8}
echo "| state | action | mean | q(0) | q(0.1) | q(0.5) | q(0.9) | q(1) |"
echo "|---|---|---|---|---|---|---|---|"
for o in $states; do
  ${SPLINERL:-splinerl} quantiles --run "$run" --obs "$o" --taus 5 --ends | /usr/bin/python3 -c "
import json, sys
d = json.load(sys.stdin)
assert d['taus'] == [0.0, 0.1, 0.3, 0.5, 0.7, 0.9, 1.0], d['taus']
for a in d['actions']:
    q = a['quantiles']
    star = '*' if a['action'] == d['greedy'] else ''
    print('| (%s) | %d%s | %s |' % ('$o'.replace(',', ', '), a['action'], star,
          ' | '.join('%.4g' % v for v in [a['mean'], q[0], q[1], q[3], q[5], q[6]])))"
done
