#!/usr/bin/env bash
# Starts the whole Table 6 grid (configs/sweeps/table6.toml: 88 presets x tasks, one seed
# each here, STEPS env steps a run instead of 1,000,000 and 3,000,000) on a local one-node
# Slurm as a job array, and a few of its runs over two MPI ranks (mpirun), and checks that
# every run finished: the check that the grid is ready for a cluster, every preset on every
# task, through both ways in. Needs root, slurm-wlm, munge and openmpi-bin
# (bash scripts/install-deps.sh --cluster). About 10 minutes on the 2-core project machine.
#   bash scripts/table6_cluster_check.sh SPLINERL_BINARY SOURCE_DIR OUT [STEPS]
set -euo pipefail
bin=${1:?usage: table6_cluster_check.sh SPLINERL_BINARY SOURCE_DIR OUT [STEPS]}
src=${2:?usage: table6_cluster_check.sh SPLINERL_BINARY SOURCE_DIR OUT [STEPS]}
out=${3:?usage: table6_cluster_check.sh SPLINERL_BINARY SOURCE_DIR OUT [STEPS]}
steps=${4:-1500}
fail() { echo "table6_cluster_check: FAIL: $*" >&2; exit 1; }
source "$src/scripts/local_slurm.sh"
mkdir -p "$out"
t=$(mktemp -d /tmp/splinerl_table6_check.XXXXXX)
cleanup() {
  set +e
  local_slurm_stop "$t"
  rm -rf "$t"
}
trap cleanup EXIT

# The grid at a tiny budget: one seed, every budget STEPS.
sed -e 's/^seeds = 4$/seeds = 1/' -e "s/^\"run.steps\" = [0-9]*$/\"run.steps\" = $steps/" \
  "$src/configs/sweeps/table6.toml" > "$out/table6-check.toml"
grep -q "^seeds = 1$" "$out/table6-check.toml" || fail "no 'seeds = 4' line to change in table6.toml"
[ "$(grep -c "^\"run.steps\" = $steps$" "$out/table6-check.toml")" -eq 2 ] || fail "table6.toml's two budgets were not found"
runs=$("$bin" sweep "$out/table6-check.toml" --configs "$src/configs" --list | sed -n 's/^\([0-9]*\) runs in.*/\1/p')
echo "table6_cluster_check: $runs runs at $steps steps each"

local_slurm_start "$t" || fail "the local Slurm did not start"
start=$(date +%s)
"$bin" sweep "$out/table6-check.toml" --configs "$src/configs" --out "$out/slurm-sweep" --slurm --group 8 \
  > "$out/submit.log" 2>&1 || fail "submission failed: $(cat "$out/submit.log")"
cat "$out/submit.log"
job=$(sed -n 's/^Submitted batch job \([0-9]*\).*/\1/p' "$out/submit.log")
[ -n "$job" ] || fail "no job id in: $(cat "$out/submit.log")"
local_slurm_wait "$job" 3600 || fail "job $job still queued or running after an hour"
"$bin" sweep --status "$out/slurm-sweep" --quiet | tee "$out/slurm-status.txt"
grep -q "$runs runs: $runs finished, 0 running, 0 failed, 0 diverged, 0 pending" "$out/slurm-status.txt" ||
  fail "not every run finished under Slurm: $(cat "$out/slurm-status.txt")"
echo "table6_cluster_check: Slurm array $job: $runs runs finished in $(($(date +%s) - start)) s"

# Over two MPI ranks: the first seed's first 8 runs (one task per rank's claim at a time).
start=$(date +%s)
mpirun --allow-run-as-root --oversubscribe -np 2 "$bin" --threads 1 sweep "$out/table6-check.toml" \
  --configs "$src/configs" --out "$out/mpi-sweep" --only 0-7 > "$out/mpirun.log" 2>&1 ||
  fail "mpirun failed: $(tail -20 "$out/mpirun.log")"
grep -q "rank 1 of 2 (OpenMPI)" "$out/mpirun.log" || fail "the ranks did not find their place: $(head "$out/mpirun.log")"
grep -q "\[sweep rank 0\] done" "$out/mpirun.log" && grep -q "\[sweep rank 1\] done" "$out/mpirun.log" ||
  fail "not every rank trained: $(tail -20 "$out/mpirun.log")"
n=$(find "$out/mpi-sweep/runs" -name summary.json | wc -l)
[ "$n" -eq 8 ] || fail "$n of 8 MPI runs finished"
echo "table6_cluster_check: mpirun -np 2: 8 runs finished in $(($(date +%s) - start)) s"
echo "table6_cluster_check: OK"
