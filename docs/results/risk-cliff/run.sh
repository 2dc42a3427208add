#!/usr/bin/env bash
# Produces docs/results/risk-cliff: QR-DQN on CliffWalking (configs/cliff/qr.toml) acting on
# the mean, on CVaR at 0.1 from the start, and on CVaR at 0.1 after 100,000 steps on the
# mean (agent.risk_after); seeds 0-2; SPL-DQN on the mean, seeds 0-1. Then every final
# policy plays 10,000 episodes (eval --returns), the mean runs' critics also acting on
# CVaR 0.1 and 0.25 (eval --risk), and summarize.py writes the tables and the figure.
# Two runs at a time, one thread each: about 25 minutes on the 2-core machine.
#   bash docs/results/risk-cliff/run.sh OUT_DIR [BINARY]
set -euo pipefail
root="$(cd "$(dirname "$0")/../../.." && pwd)"
out="${1:?usage: run.sh OUT_DIR [BINARY]}"
bin="${2:-$root/build/splinerl}"
mkdir -p "$out"
jobs=()
for seed in 0 1 2; do
  jobs+=("qr mean-seed$seed --seed $seed")
  jobs+=("qr cvar0.1-seed$seed --seed $seed --set agent.risk=cvar:0.1")
  jobs+=("qr cvar0.1-after100k-seed$seed --seed $seed --set agent.risk=cvar:0.1 --set agent.risk_after=100000")
done
for seed in 0 1; do jobs+=("spl mean-seed$seed --seed $seed"); done
one() {
  local head="$1" name="$1-$2"; shift 2
  local dir="$out/$name"
  if [ ! -f "$dir/summary.json" ]; then
    "$bin" --threads 1 train --config "$root/configs/cliff/$head.toml" "$@" --quiet --out "$dir" > /dev/null
  fi
  "$bin" eval --run "$dir" --episodes 10000 --returns "$dir/eval-returns.csv" > /dev/null
  case "$name" in
    *-mean-seed*)
      for r in cvar:0.1 cvar:0.25; do
        "$bin" eval --run "$dir" --episodes 10000 --risk "$r" --returns "$dir/eval-returns-${r/:/}.csv" > /dev/null
      done ;;
  esac
  echo "done $name"
}
running=0
for j in "${jobs[@]}"; do
  # shellcheck disable=SC2086
  one $j &
  running=$((running + 1))
  if [ "$running" -ge 2 ]; then wait -n; running=$((running - 1)); fi
done
wait
/usr/bin/python3 "$root/docs/results/risk-cliff/summarize.py" "$out" --png "$out/returns.png" --bin "$bin" > "$out/summary.md"
cat "$out/summary.md"
