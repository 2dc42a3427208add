#!/usr/bin/env bash
# SPL-DQN on Cliff Walking (configs/cliff/spl.toml), 30,000 steps, seeds 0-1, one change at a
# time: the largest batch value (q_max) over the run and at its end, the range alpha_max at
# the end, the running score. Every return here is at most -1, so any q_max above 0 is a
# value the task cannot produce. About 7 minutes on one core.
#   bash docs/results/risk-cliff/spl_probe.sh OUT_DIR [BINARY]
root="$(cd "$(dirname "$0")/../../.." && pwd)"; B="${2:-$root/build/splinerl}"; C="$root/configs/cliff/spl.toml"; out="${1:?usage: spl_probe.sh OUT_DIR [BINARY]}"; mkdir -p $out
declare -A V=( [base]="" [softplus]="--set head.scale_map=softplus" [absolute]="--set head.derivative_scale=absolute" [lr1e-4]="--set agent.lr=1e-4" [shiftmean]="--set head.shift=mean" [bound1]="--set head.boundary_derivative=1" [copy5000]="--set agent.target_update_interval=5000" )
for v in base softplus absolute lr1e-4 shiftmean bound1 copy5000; do for s in 0 1; do
  d=$out/$v-seed$s; [ -f $d/summary.json ] || $B --threads 1 train --config $C --seed $s --steps 30000 ${V[$v]} --quiet --out $d > /dev/null 2>&1
  /usr/bin/python3 - $d $v $s <<'PY'
import csv,sys
rows=[r for r in csv.DictReader(open(sys.argv[1]+'/episodes.csv')) if r['q_max'] not in ('nan','')]
q=[float(r['q_max']) for r in rows]; a=[float(r['alpha_max']) for r in rows]
print(f"{sys.argv[2]:10s} seed {sys.argv[3]}: max q_max {max(q):9.1f}  last q_max {q[-1]:9.1f}  last alpha_max {a[-1]:5.2f}  running {float(rows[-1]['running_score']):6.1f}", flush=True)
PY
done; done
