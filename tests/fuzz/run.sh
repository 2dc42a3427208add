#!/usr/bin/env bash
# Runs one libFuzzer target for a bounded time on a copy of its committed corpus
# (tests/fuzz/corpus/TARGET; the config target also reads every preset under configs/).
#   bash tests/fuzz/run.sh BUILD_DIR TARGET SECONDS  # TARGET: env_state, config, checkpoint, spline_eval
# New interesting inputs stay in the copy (printed at the end); a crash, leak or hang is
# written to BUILD_DIR/fuzz-artifacts/ and makes the command fail. Keep a crash's input
# under tests/fuzz/corpus/TARGET/ once it is fixed, as a regression input.
set -euo pipefail
build=$(realpath "$1"); target=$2; seconds=$3
root=$(cd "$(dirname "$0")/../.." && pwd)
bin="$build/tests/fuzz/fuzz_$target"
[ -x "$bin" ] || { echo "run.sh: no $bin (cmake --build $build --target fuzz_$target)" >&2; exit 2; }
work=$(mktemp -d); mkdir -p "$work/corpus" "$build/fuzz-artifacts"
cp "$root/tests/fuzz/corpus/$target/"* "$work/corpus/" 2>/dev/null || true
extra=()
if [ "$target" = config ]; then
  mkdir -p "$work/presets"
  for f in "$root"/configs/*/*.toml; do cp "$f" "$work/presets/$(basename "$(dirname "$f")")-$(basename "$f")"; done
  extra=("$work/presets")
fi
"$bin" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=4096 -print_final_stats=1 \
  -artifact_prefix="$build/fuzz-artifacts/$target-" "$work/corpus" "${extra[@]}"
echo "run.sh: $target ran ${seconds} s without a failure; its corpus grew to $(ls "$work/corpus" | wc -l) inputs in $work/corpus"
