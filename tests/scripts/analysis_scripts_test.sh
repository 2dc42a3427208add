#!/usr/bin/env bash
# Tests scripts/loss_growth.py and scripts/compare_gridworld.py on hand-made study files:
# the numbers they print, and that bad input is refused with its name.
# Usage: analysis_scripts_test.sh SOURCE_DIR
set -uo pipefail
src=$1
py=/usr/bin/python3
source "$(dirname "$0")/check.sh"
has() { grep -qF -- "$2" <<<"$1"; }   # has TEXT NEEDLE

# --- loss_growth.py -------------------------------------------------------------------
# spl seed 1's loss is exp(0.5 * episode / 1000): 0.5 e-folds per 1,000 episodes, a doubling
# every 1000 ln 2 / 0.5 = 1,386 episodes. qr seed 0 stays at 1, below the threshold of 100.
lg=$work/lg
mkdir -p "$lg"
{
  echo "method,seed,first_episode,last_episode,mean_return,mean_steps,before_limit,mean_loss"
  for first in $(seq 1 1000 20001); do
    last=$((first + 999))
    mid=$((first + 499))
    echo "spl,1,$first,$last,-200,200,0,$($py -c "import math; print(math.exp(0.5 * $mid / 1000))")"
    echo "qr,0,$first,$last,-17,17,1,1"
  done
} > "$lg/learning_curves.csv"
out=$($py "$src/scripts/loss_growth.py" "$lg" --episodes 5000,10000,20000 2>&1)
check "loss_growth runs ($out)" test $? -eq 0
check "loss_growth picks the growing run" has "$out" "| spl 1 | 10,000 |"
check "loss_growth leaves out the run under the threshold" bash -c "! grep -q '| qr 0 ' <<<'$out'"
check "loss_growth rate 0.5 e-folds per 1,000" has "$out" "| 0.500 | 1,386 |"
out=$($py "$src/scripts/loss_growth.py" "$lg" --runs qr:0 --episodes 5000,10000 2>&1)
check "loss_growth --runs names a flat run: rate 0, no doubling" has "$out" "| 0.000 | - |"

refuses() {  # refuses DESCRIPTION EXPECTED_MESSAGE COMMAND...
  local what=$1 message=$2
  shift 2
  local text
  text=$("$@" 2>&1)
  local rc=$?
  check "$what: fails" test $rc -ne 0
  check "$what: says '$message' (got: $text)" has "$text" "$message"
  check "$what: no traceback" bash -c "! grep -q Traceback <<<\"\$1\"" _ "$text"
}
refuses "loss_growth without the file" "does not exist" $py "$src/scripts/loss_growth.py" "$work/none"
refuses "loss_growth --runs without a seed" "method:seed, got 'spl'" \
  $py "$src/scripts/loss_growth.py" "$lg" --runs spl
refuses "loss_growth --runs of an absent run" "no run ndqfn seed 6" \
  $py "$src/scripts/loss_growth.py" "$lg" --runs ndqfn:6
refuses "loss_growth --episodes not numbers" "whole numbers, got '5000,x'" \
  $py "$src/scripts/loss_growth.py" "$lg" --episodes 5000,x
refuses "loss_growth --episodes not increasing" "must increase, got '5000,5000'" \
  $py "$src/scripts/loss_growth.py" "$lg" --episodes 5000,5000
mkdir -p "$work/lg-nocol" "$work/lg-bad"
printf 'method,seed,first_episode,last_episode\nspl,1,1,10\n' > "$work/lg-nocol/learning_curves.csv"
refuses "loss_growth without mean_loss" "lacks the column(s) mean_loss" \
  $py "$src/scripts/loss_growth.py" "$work/lg-nocol"
printf 'method,seed,first_episode,last_episode,mean_loss\nspl,1,1,10,2\nspl,one,11,20,3\n' \
  > "$work/lg-bad/learning_curves.csv"
refuses "loss_growth with a bad row" "line 3 is not a learning-curve row" \
  $py "$src/scripts/loss_growth.py" "$work/lg-bad"

# --- compare_gridworld.py -------------------------------------------------------------
# Two studies of the same runs: spl seed 0 learns in both, qr seed 1 only in the second,
# ncqr seed 2 only in the first study (not compared).
study() {  # study DIR QR_SCORE QR_W1 EPISODES
  mkdir -p "$1"
  {
    echo "method,seed,episodes,final_running_score,greedy_optimal_states"
    echo "spl,0,$4,-17.5,16"
    echo "qr,1,$4,$2,3"
  } > "$1/runs.csv"
  printf 'method,seed,state,w1\nspl,0,0,1.0\nspl,0,1,2.0\nqr,1,0,%s\nqr,1,1,%s\n' "$3" "$3" > "$1/w1.csv"
  printf 'method,seed,state,over_shortest_path\nspl,0,0,0\nspl,0,1,1\nqr,1,0,1\nqr,1,1,1\n' \
    > "$1/overestimation.csv"
}
study "$work/a" -200 40 5000
study "$work/b" -17.2 1.5 30000
echo "ncqr,2,5000,-17,16" >> "$work/a/runs.csv"
out=$($py "$src/scripts/compare_gridworld.py" "$work/a" "$work/b" --labels 5k,30k 2>&1)
check "compare runs ($out)" test $? -eq 0
check "compare counts only the common runs" has "$out" "Runs compared: 2"
check "compare's episodes" has "$out" "episodes: 5k 5000, 30k 30000"
check "compare: SPL row (learned 1 and 1, W1 1.5, over 1 of 2)" \
  has "$out" "| SPL | 1 (0) | 1 | 1 | 1.500 | 1.500 | 1.500 (1 runs) | 1.500 (1 runs) | 1 / 2 | 1 / 2 |"
check "compare: QR row (learned 0 then 1, W1 40 then 1.5, none learned in both)" \
  has "$out" "| QR | 1 (1) | 0 | 1 | 40.000 | 1.500 | - | - | 2 / 2 | 2 / 2 |"
check "compare: NC-QR left out" bash -c "! grep -q 'NC-QR' <<<'$out'"
refuses "compare with --labels of one name" "--labels needs two" \
  $py "$src/scripts/compare_gridworld.py" "$work/a" "$work/b" --labels one
refuses "compare without w1.csv" "w1.csv not found" \
  bash -c "mkdir -p '$work/c' && cp '$work/a/runs.csv' '$work/c/' && $py '$src/scripts/compare_gridworld.py' '$work/c' '$work/b'"
study "$work/d" -17 1 100
sed -i 's/final_running_score/score/' "$work/d/runs.csv"
refuses "compare without final_running_score" "lacks the column(s) final_running_score" \
  $py "$src/scripts/compare_gridworld.py" "$work/d" "$work/b"
study "$work/e" -17 1 100
echo "qr,1,2" >> "$work/e/w1.csv"
echo "spl,0,2,x" >> "$work/e/overestimation.csv"
refuses "compare with a short row" "w1.csv line 6 has too few fields" \
  $py "$src/scripts/compare_gridworld.py" "$work/e" "$work/b"
sed -i '$d' "$work/e/w1.csv"
refuses "compare with a value that is not a number" "overestimation.csv holds a value that is not a number" \
  $py "$src/scripts/compare_gridworld.py" "$work/e" "$work/b"
study "$work/f" -17 1 100
sed -i 's/^spl,0/other,0/; s/^qr,1/other,1/' "$work/f/runs.csv"
refuses "compare with no run in common" "no (method, seed) run in common" \
  $py "$src/scripts/compare_gridworld.py" "$work/f" "$work/b"

echo "$failures failure(s)"
test "$failures" -eq 0
