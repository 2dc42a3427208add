#!/usr/bin/env bash
# The Slurm submission of `splinerl sweep --slurm` against a real one-node Slurm on this
# machine (Debian's slurm-wlm and munge: `bash scripts/install-deps.sh --cluster`): starts
# munged, slurmctld and slurmd on localhost with a configuration of its own in a temporary
# directory, submits the smoke sweep as a job array, waits for it, checks that every run
# finished and equals the same sweep trained here with --jobs 1, and stops the daemons.
# Needs root (the daemons run as root here). Labelled slow.
#   bash tests/scripts/slurm_sweep_test.sh SPLINERL_BINARY SOURCE_DIR
set -euo pipefail
bin=${1:?usage: slurm_sweep_test.sh SPLINERL_BINARY SOURCE_DIR}
src=${2:?usage: slurm_sweep_test.sh SPLINERL_BINARY SOURCE_DIR}
fail() { echo "slurm_sweep_test: FAIL: $*" >&2; exit 1; }
source "$src/scripts/local_slurm.sh"
t=$(mktemp -d /tmp/splinerl_slurm_test.XXXXXX)
cleanup() {
  set +e
  local_slurm_stop "$t"
  rm -rf "$t"
}
trap cleanup EXIT
local_slurm_start "$t" || fail "the local Slurm did not start"

# Submit the smoke sweep, 3 runs per array task (2 tasks), and wait for the array.
out=$t/sweep
"$bin" sweep "$src/configs/sweeps/smoke.toml" --out "$out" --slurm --group 3 > "$t/submit.log" 2>&1 ||
  fail "submission failed: $(cat "$t/submit.log")"
job=$(sed -n 's/^Submitted batch job \([0-9]*\).*/\1/p' "$t/submit.log")
[ -n "$job" ] || fail "no job id in: $(cat "$t/submit.log")"
local_slurm_wait "$job" 300 || fail "job $job still queued or running after 300 s"
"$bin" sweep --status "$out" > "$t/status.log"
grep -q "4 runs: 4 finished, 0 running, 0 failed, 0 diverged, 0 pending" "$t/status.log" ||
  fail "not every run finished: $(cat "$t/status.log"; cat "$out"/slurm/*.out)"
n_out=$(ls "$out"/slurm/*.out | wc -l)
[ "$n_out" -eq 2 ] || fail "expected 2 array tasks' output files, found $n_out"

# The same bytes as the sweep trained here.
"$bin" --threads 1 sweep "$src/configs/sweeps/smoke.toml" --out "$t/local" --jobs 1 --quiet
for f in $(cd "$t/local/runs" && find . -name episodes.csv | sort); do
  cmp -s "$t/local/runs/$f" "$out/runs/$f" || fail "$f differs between the Slurm array and the local sweep"
done
echo "slurm_sweep_test: OK: job $job, 2 array tasks, 4 runs finished, episodes.csv equal to a local sweep's"
