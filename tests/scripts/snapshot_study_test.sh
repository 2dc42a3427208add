#!/usr/bin/env bash
# Tests scripts/snapshot_study.sh on a hand-made study directory: what it copies, what it
# leaves out, and what it refuses. Usage: snapshot_study_test.sh SOURCE_DIR
set -uo pipefail
script="$1/scripts/snapshot_study.sh"
source "$(dirname "$0")/check.sh"

study=$work/study
mkdir -p "$study"
echo "# report" > "$study/report.md"
echo '{"seeds": 2}' > "$study/study.json"
echo "method,seed,state,w1" > "$study/w1.csv"
printf '\x89PNG' > "$study/fig2a_grid.png"
printf 'method,seed,episodes\nspl,0,10\nqr,1,10\n' > "$study/runs.csv"
for r in spl/seed0 qr/seed1 qr/seed0; do
  mkdir -p "$study/runs/$r/checkpoints"
  echo "[run]" > "$study/runs/$r/config.toml"
  echo "{}" > "$study/runs/$r/summary.json"
  echo "episode" > "$study/runs/$r/episodes.csv"
  echo "x" > "$study/runs/$r/checkpoints/latest.pt"
done
echo "log" > "$study/runs/spl/seed0.log"

# The top files and the runs of runs.csv, nothing else.
out=$(bash "$script" "$study" "$work/a" 2>&1)
check "copies ($out)" test $? -eq 0
for f in report.md study.json w1.csv fig2a_grid.png runs.csv runs/spl/seed0/config.toml runs/spl/seed0/summary.json \
         runs/qr/seed1/config.toml runs/qr/seed1/summary.json; do
  check "copied $f" cmp -s "$study/$f" "$work/a/$f"
done
check "qr seed 0 is not in runs.csv: not copied" test ! -e "$work/a/runs/qr/seed0"
check "no checkpoints" test ! -e "$work/a/runs/spl/seed0/checkpoints"
check "no episodes.csv without --episodes" test ! -e "$work/a/runs/spl/seed0/episodes.csv"
check "no run logs" test ! -e "$work/a/runs/spl/seed0.log"
check "says what it copied" grep -q "copied 5 files and 2 runs" <<<"$out"

bash "$script" --episodes "$study" "$work/b" >/dev/null 2>&1
check "--episodes copies episodes.csv" cmp -s "$study/runs/qr/seed1/episodes.csv" "$work/b/runs/qr/seed1/episodes.csv"

# Refusals: an existing DEST is left as it was; a directory without report.md; a run of
# runs.csv without summary.json.
echo "keep" > "$work/a/report.md"
out=$(bash "$script" "$study" "$work/a" 2>&1)
check "refuses an existing DEST" test $? -ne 0
check "names the existing DEST" grep -q "exists" <<<"$out"
check "leaves the existing DEST untouched" grep -qx "keep" "$work/a/report.md"
mkdir -p "$work/empty"
out=$(bash "$script" "$work/empty" "$work/c" 2>&1)
check "refuses a directory without report.md" test $? -ne 0
check "names report.md" grep -q "report.md" <<<"$out"
rm "$study/runs/qr/seed1/summary.json"
out=$(bash "$script" "$study" "$work/d" 2>&1)
check "refuses a run without summary.json" test $? -ne 0
check "names the run" grep -q "qr/seed1 has no summary.json" <<<"$out"
check "leaves no DEST behind" test ! -e "$work/d"
out=$(bash "$script" "$study" 2>&1)
check "refuses a missing argument with its usage" test $? -eq 2

if [[ $failures -ne 0 ]]; then
  echo "$failures check(s) failed"
  exit 1
fi
echo "all checks passed"
