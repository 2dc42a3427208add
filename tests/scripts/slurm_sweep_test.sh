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
for b in munged slurmctld slurmd sbatch squeue sinfo; do
  command -v "$b" > /dev/null || [ -x "/usr/sbin/$b" ] ||
    fail "$b is not installed (bash scripts/install-deps.sh --cluster installs slurm-wlm and munge)"
done
[ "$(id -u)" -eq 0 ] || fail "needs root to start slurmctld and slurmd"
export PATH=$PATH:/usr/sbin

t=$(mktemp -d /tmp/splinerl_slurm_test.XXXXXX)
host=$(hostname -s)
cleanup() {
  set +e
  [ -f "$t/slurmd.pid" ] && kill "$(cat "$t/slurmd.pid")" 2> /dev/null
  [ -f "$t/slurmctld.pid" ] && kill "$(cat "$t/slurmctld.pid")" 2> /dev/null
  [ -f "$t/munged.pid" ] && kill "$(cat "$t/munged.pid")" 2> /dev/null
  sleep 1
  rm -rf "$t"
}
trap cleanup EXIT

# munge: its own key, socket and pid file, so that a munged already running is left alone.
mkdir -p "$t/munge" "$t/state" "$t/spool"
dd if=/dev/urandom of="$t/munge/munge.key" bs=1024 count=1 status=none
chmod 700 "$t/munge"
chmod 400 "$t/munge/munge.key"
munged --force --key-file="$t/munge/munge.key" --socket="$t/munge/socket" --pid-file="$t/munged.pid" \
  --log-file="$t/munge/munged.log" --seed-file="$t/munge/seed" || fail "munged did not start"

cpus=$(nproc)
mem=$(($(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 / 2))
cat > "$t/slurm.conf" << CONF
ClusterName=splinerltest
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$t/munge/socket
CredType=cred/munge
StateSaveLocation=$t/state
SlurmdSpoolDir=$t/spool
SlurmctldPidFile=$t/slurmctld.pid
SlurmdPidFile=$t/slurmd.pid
SlurmctldLogFile=$t/slurmctld.log
SlurmdLogFile=$t/slurmd.log
SlurmctldPort=16817
SlurmdPort=16818
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
MpiDefault=none
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=test Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF=$t/slurm.conf
slurmctld -f "$t/slurm.conf" || fail "slurmctld did not start: $(tail -5 "$t/slurmctld.log" 2> /dev/null)"
slurmd -f "$t/slurm.conf" || fail "slurmd did not start: $(tail -5 "$t/slurmd.log" 2> /dev/null)"
for i in $(seq 60); do
  state=$(sinfo -h -N -o %t 2> /dev/null | head -n 1 || true)
  [ "$state" = "idle" ] && break
  sleep 1
done
[ "$state" = "idle" ] || fail "the node did not become idle (state '$state'): $(tail -5 "$t/slurmctld.log")"

# Submit the smoke sweep, 3 runs per array task (2 tasks), and wait for the array.
out=$t/sweep
"$bin" sweep "$src/configs/sweeps/smoke.toml" --out "$out" --slurm --group 3 > "$t/submit.log" 2>&1 ||
  fail "submission failed: $(cat "$t/submit.log")"
job=$(sed -n 's/^Submitted batch job \([0-9]*\).*/\1/p' "$t/submit.log")
[ -n "$job" ] || fail "no job id in: $(cat "$t/submit.log")"
for i in $(seq 300); do
  [ -z "$(squeue -h -j "$job" 2> /dev/null)" ] && break
  sleep 1
done
[ -z "$(squeue -h -j "$job" 2> /dev/null)" ] || fail "job $job still queued or running after 300 s"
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
