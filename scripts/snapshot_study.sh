#!/usr/bin/env bash
# Copies a study directory's results into DEST (for docs/results/): report.md, study.json,
# the CSV files and figures at its top, and the config.toml and summary.json of each run
# in runs.csv (runs/<method>/seed<s>/). Left out: checkpoints, the runs' logs, and their episodes.csv
# unless --episodes is given (2.4 MB each at 30,000 episodes; learning_curves.csv holds
# their curves). DEST must not exist yet, so that no committed result is overwritten.
#
#   scripts/snapshot_study.sh [--episodes] STUDY_DIR DEST
set -euo pipefail
with_episodes=0
if [[ "${1:-}" == "--episodes" ]]; then
  with_episodes=1
  shift
fi
if [[ $# -ne 2 ]]; then
  echo "usage: $0 [--episodes] STUDY_DIR DEST" >&2
  exit 2
fi
src=$1 dest=$2
[[ -f "$src/report.md" ]] || { echo "$0: $src has no report.md (not a study directory?)" >&2; exit 1; }
[[ -e "$dest" ]] && { echo "$0: $dest exists; choose a new directory" >&2; exit 1; }
# The runs the report analyzed are the rows of runs.csv (with --analyze-only, only those
# that had reached the episode count); without it, every run with a summary.
if [[ -f "$src/runs.csv" ]]; then
  runs=$(tail -n +2 "$src/runs.csv" | awk -F, -v s="$src" 'NF > 1 { print s "/runs/" $1 "/seed" $2 }')
else
  runs=$(for r in "$src"/runs/*/seed*/; do [[ -f "$r/summary.json" ]] && echo "${r%/}"; done)
fi
# Every run checked before anything is copied: a refusal leaves no DEST behind.
for run in $runs; do
  [[ -f "$run/summary.json" ]] || { echo "$0: $run has no summary.json" >&2; exit 1; }
done
mkdir -p "$dest"
shopt -s nullglob
top=0
for f in "$src"/report.md "$src"/study.json "$src"/*.csv "$src"/*.png; do
  cp -p "$f" "$dest/"
  top=$((top + 1))
done
n=0
for run in $runs; do
  rel=${run#"$src"/}
  mkdir -p "$dest/$rel"
  cp -p "$run/config.toml" "$run/summary.json" "$dest/$rel"
  if [[ $with_episodes == 1 ]]; then cp -p "$run/episodes.csv" "$dest/$rel"; fi
  n=$((n + 1))
done
echo "copied $top files and $n runs' config.toml and summary.json into $dest"
