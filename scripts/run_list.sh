#!/usr/bin/env bash
# Trains a list of runs, J at a time (one LibTorch thread each), continuing stopped runs
# and skipping finished ones (those with summary.json). Each line of LIST is
#   NAME CONFIG SEED [KEY=VALUE ...]
# (blank lines and lines starting with # are skipped): the run OUT_DIR/NAME trains
# configs/CONFIG.toml with --seed SEED and a --set per KEY=VALUE. Its output goes to
# OUT_DIR/NAME.log.
#   bash scripts/run_list.sh LIST OUT_DIR [J]
set -euo pipefail
list=${1:?usage: run_list.sh LIST OUT_DIR [J]}
out=${2:?usage: run_list.sh LIST OUT_DIR [J]}
jobs=${3:-2}
bin=${SPLINERL_BIN:-./build/splinerl}
[ -x "$bin" ] || { echo "run_list.sh: $bin is not an executable (build first, or set SPLINERL_BIN)" >&2; exit 1; }
[ -r "$list" ] || { echo "run_list.sh: cannot read the list $list" >&2; exit 1; }
mkdir -p "$out"
one() {  # one NAME CONFIG SEED [KEY=VALUE ...]
  local name=$1 config=$2 seed=$3
  shift 3
  local dir=$out/$name
  [ -e "$dir/summary.json" ] && return 0
  local args=(--config "configs/$config.toml" --seed "$seed")
  for kv in "$@"; do args+=(--set "$kv"); done
  if [ -e "$dir/checkpoints/latest.pt" ]; then  # a stopped run: continue it to its own length
    args=(--resume --episodes "$(sed -n 's/^episodes = //p' "$dir/config.toml" | head -n 1)")
  fi
  mkdir -p "$(dirname "$dir")"
  if ! "$bin" --threads 1 train --quiet "${args[@]}" --out "$dir" >> "$dir.log" 2>&1; then
    echo "run_list.sh: $name failed (see $dir.log)" >&2
    return 1
  fi
}
export -f one
export out bin
grep -v -e '^[[:space:]]*#' -e '^[[:space:]]*$' "$list" |
  xargs -P "$jobs" -L 1 bash -c 'one "$@"' _
