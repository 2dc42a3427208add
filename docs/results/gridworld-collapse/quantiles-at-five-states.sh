#!/bin/bash
# usage: quantiles-at-five-states.sh RUN -> for each action at five states: mean[q(0)..q(1)]
# (one line per state; actions 0-3: up, down, left, right)
for o in 3,0 0,0 6,9 3,6 5,4; do ${SPLINERL:-splinerl} quantiles --run $1 --obs $o --taus 1 --ends | python3 -c "
import json,sys; d=json.load(sys.stdin); print(d['obs'], ' '.join('%.2f[%.2f..%.2f]'%(a['mean'],a['quantiles'][0],a['quantiles'][-1]) for a in d['actions']))"; done
