#!/usr/bin/env bash
# Makes this directory's tables and study reports from the runs in RUNS_DIR (run.sh's and
# seeds.sh's output): copies each run's config.toml, summary.json and episodes.csv into
# runs/, analyzes the runs at 5,000 episodes with `splinerl study gridworld --analyze-only`
# (copies of the runs laid out as a study, so the runs themselves are not touched) into
# study-*/, and prints the tables of README.md.
#   bash docs/results/gridworld-softplus/tables.sh RUNS_DIR > /tmp/tables.md
# (three tables: the runs of run.sh and their controls, the W1 of the runs at 5,000
# episodes, and seeds 4-8 at kappa = 0.1 for both maps)
set -euo pipefail
runs=${1:?usage: tables.sh RUNS_DIR}
here=docs/results/gridworld-softplus
bin=${SPLINERL_BIN:-./build/splinerl}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
for r in "$runs"/*/; do
  name=$(basename "$r")
  mkdir -p "$here/runs/$name"
  cp "$r/config.toml" "$r/summary.json" "$r/episodes.csv" "$here/runs/$name/"
done
study() {  # study NAME KAPPA MAP SEEDS RUN...: RUN i is the seed in position i of SEEDS
  local name=$1 kappa=$2 map=$3 seeds=$4
  shift 4
  local s=$work/$name n=0
  for seed in $seeds; do
    mkdir -p "$s/runs/spl"
    cp -r "$runs/$1" "$s/runs/spl/seed$seed"
    shift
    n=$((seed + 1 > n ? seed + 1 : n))
  done
  "$bin" study gridworld --out "$s" --seeds "$n" --episodes 5000 --methods spl --quiet --analyze-only \
    --set head.huber_kappa="$kappa" --set head.scale_map="$map" >&2
  rm -rf "$here/$name"
  bash scripts/snapshot_study.sh "$s" "$here/$name" >&2
}
study study-softplus-kappa1 1 softplus "1 5" kappa1-seed1 kappa1-seed5
study study-softplus-kappa0.1 0.1 softplus "0 1 2 3" kappa0.1-seed0 softplus-kappa0.1-seed1 kappa0.1-seed2 \
  softplus-kappa0.1-seed3
study study-exp-kappa0.1 0.1 exp "3" exp-kappa0.1-seed3

G=docs/results/gridworld/runs/spl
H=docs/results/gridworld-huber-fixed-point
R=$here/runs
/usr/bin/python3 $here/summarize.py --episodes 500,1000,1500,2000,3000,5000 \
  "exp, kappa 1, seed 1=$G/seed1" "softplus, kappa 1, seed 1=$R/kappa1-seed1" \
  "exp, kappa 1, seed 5=$G/seed5" "softplus, kappa 1, seed 5=$R/kappa1-seed5" \
  "exp, kappa 0.1, seed 0=$H/spl-kappa0.1-seed0" "softplus, kappa 0.1, seed 0=$R/kappa0.1-seed0" \
  "exp, kappa 0.1, seed 1=$R/exp-kappa0.1-seed1" "softplus, kappa 0.1, seed 1=$R/softplus-kappa0.1-seed1" \
  "exp, kappa 0.1, seed 2=$H/spl-kappa0.1-seed2" "softplus, kappa 0.1, seed 2=$R/kappa0.1-seed2" \
  "exp, kappa 0.1, seed 3=$R/exp-kappa0.1-seed3" "softplus, kappa 0.1, seed 3=$R/softplus-kappa0.1-seed3"
echo
echo "| study | seed | final running score | mean W1 to Monte-Carlo | over shortest path (of 15) |"
echo "|---|---|---|---|---|"
for s in study-softplus-kappa1 study-exp-kappa0.1 study-softplus-kappa0.1; do
  awk -F, -v study="$s" '
    FNR == 1 { file++; next }
    file == 1 { score[$2] = $6; order[++n] = $2 }
    file == 2 { w[$2] += $6; c[$2]++ }
    file == 3 { over[$2] += $10 }
    END { for (i = 1; i <= n; i++) { k = order[i]; printf "| %s | %s | %.2f | %.3f | %d |\n", study, k, score[k], w[k] / c[k], over[k] } }
  ' "$here/$s/runs.csv" "$here/$s/w1.csv" "$here/$s/overestimation.csv"
done

# Seeds 4-8 at kappa = 0.1, both maps, 2,000 episodes (seeds.sh).
echo
args=()
for seed in 4 5 6 7 8; do
  for map in exp softplus; do
    args+=("$map, kappa 0.1, seed $seed=$R/$map-kappa0.1-seed$seed")
  done
done
/usr/bin/python3 $here/summarize.py --episodes 250,500,750,1000,1500,2000 "${args[@]}"
