# A one-node Slurm on this machine for tests and checks, sourced by them (bash):
#   source scripts/local_slurm.sh
#   local_slurm_start DIR    munged, slurmctld and slurmd on localhost, their configuration,
#                            keys, state and logs in DIR (a temporary directory); sets
#                            SLURM_CONF and adds /usr/sbin to PATH; waits for the node
#   local_slurm_stop DIR     stops the three daemons
#   local_slurm_wait JOB S   waits up to S seconds for JOB to leave the queue (1 if it did not)
# Needs Debian's slurm-wlm and munge (bash scripts/install-deps.sh --cluster) and root.
# A munged already running is left alone (this one has its own key, socket and pid file).

local_slurm_fail() { echo "local_slurm: $*" >&2; return 1; }

local_slurm_start() {
  local t=$1
  export PATH=$PATH:/usr/sbin
  local b
  for b in munged slurmctld slurmd sbatch squeue sinfo; do
    command -v "$b" > /dev/null ||
      { local_slurm_fail "$b is not installed (bash scripts/install-deps.sh --cluster installs slurm-wlm and munge)"; return 1; }
  done
  [ "$(id -u)" -eq 0 ] || { local_slurm_fail "needs root to start slurmctld and slurmd"; return 1; }
  local host
  host=$(hostname -s)
  mkdir -p "$t/munge" "$t/state" "$t/spool"
  dd if=/dev/urandom of="$t/munge/munge.key" bs=1024 count=1 status=none
  chmod 700 "$t/munge"
  chmod 400 "$t/munge/munge.key"
  munged --force --key-file="$t/munge/munge.key" --socket="$t/munge/socket" --pid-file="$t/munged.pid" \
    --log-file="$t/munge/munged.log" --seed-file="$t/munge/seed" || { local_slurm_fail "munged did not start"; return 1; }
  local cpus mem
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
  slurmctld -f "$t/slurm.conf" || { local_slurm_fail "slurmctld did not start: $(tail -5 "$t/slurmctld.log" 2> /dev/null)"; return 1; }
  slurmd -f "$t/slurm.conf" || { local_slurm_fail "slurmd did not start: $(tail -5 "$t/slurmd.log" 2> /dev/null)"; return 1; }
  local i state=
  for i in $(seq 60); do
    state=$(sinfo -h -N -o %t 2> /dev/null | head -n 1 || true)
    [ "$state" = "idle" ] && return 0
    sleep 1
  done
  local_slurm_fail "the node did not become idle (state '$state'): $(tail -5 "$t/slurmctld.log")"
}

local_slurm_stop() {
  local t=$1 f
  for f in slurmd slurmctld munged; do
    [ -f "$t/$f.pid" ] && kill "$(cat "$t/$f.pid")" 2> /dev/null
  done
  sleep 1
  return 0
}

local_slurm_wait() {
  local job=$1 secs=$2 i
  for i in $(seq "$secs"); do
    [ -z "$(squeue -h -j "$job" 2> /dev/null)" ] && return 0
    sleep 1
  done
  return 1
}
