#!/usr/bin/env bash
# Soak run (issue 20): long training runs that are killed outright and resumed at a fixed
# interval, with their memory and throughput sampled throughout.
#   bash bench/soak.sh BINARY OUT HOURS [KILL_MINUTES] [SAMPLE_SECONDS]
# Trains two runs side by side, each on one thread:
#   cartpole-spl  configs/cartpole/spl.toml, head.scale_map = "softplus" (see below),
#                 a checkpoint every 100,000 env steps (one to two minutes here);
#   hopper-ddpg-spl  configs/ddpg/spl.toml on HopperBullet, replay capacity 100,000,
#                 a checkpoint every 20,000 env steps.
# Every KILL_MINUTES (default 30) each run gets SIGKILL and is started again with
# `train --resume`; after HOURS both get SIGTERM and stop at their next episode end.
# Every SAMPLE_SECONDS (default 15) a line goes to OUT/<run>/samples.csv: seconds since the
# soak began, segment (how many resumes), pid, resident set (VmRSS) and its peak (VmHWM)
# in KiB, the process's CPU seconds (user + system), and the run's episodes and updates
# so far (episodes.csv's last row). /usr/bin/python3 bench/soak_plot.py OUT turns the samples into a figure
# and a table.
# Why the softplus range on CartPole: with Eq. 13's exp range SPL's values on CartPole grow
# without bound past about 1,600 episodes (docs/results/cartpole-spl-divergence/), and a
# soak measures the process (memory, speed, resume), not what the run learns.
# Why a smaller replay for DDPG: at the preset's 1,000,000 the buffer would still be
# filling at the end of a few hours, and its growth would hide any other growth.
set -euo pipefail
[ $# -ge 3 ] || { echo "usage: bash bench/soak.sh BINARY OUT HOURS [KILL_MINUTES] [SAMPLE_SECONDS]" >&2; exit 2; }
bin=$(realpath "$1"); out=$2; hours=$3; kill_min=${4:-30}; sample_s=${5:-15}
root=$(cd "$(dirname "$0")/.." && pwd)
mkdir -p "$out"
names=(cartpole-spl hopper-ddpg-spl)
declare -A args
args[cartpole-spl]="--config $root/configs/cartpole/spl.toml --steps 1000000000 --set head.scale_map=softplus \
  --set run.interval_unit=steps --set run.checkpoint_interval=100000 --set run.eval_interval=500000"
args[hopper-ddpg-spl]="--config $root/configs/ddpg/spl.toml --steps 1000000000 --set run.env=HopperBullet \
  --set agent.replay_capacity=100000 --set run.checkpoint_interval=20000 --set run.eval_interval=50000"
declare -A pid segment
start=$(date +%s)
end=$((start + $(python3 -c "print(int(float('$hours') * 3600))")))

launch() {  # name, resume?
  local n=$1 dir="$out/$1"
  if [ "$2" = resume ]; then
    "$bin" --threads 1 train --resume --steps 1000000000 --out "$dir" --quiet >> "$out/$n.log" 2>&1 &
  else
    # shellcheck disable=SC2086
    "$bin" --threads 1 train ${args[$n]} --out "$dir" --quiet >> "$out/$n.log" 2>&1 &
  fi
  pid[$n]=$!
}

sample() {  # name
  local n=$1 p=${pid[$1]} rss hwm cpu ep up
  [ -r "/proc/$p/status" ] || return 0
  rss=$(awk '/^VmRSS/{print $2}' "/proc/$p/status" 2>/dev/null || true)
  hwm=$(awk '/^VmHWM/{print $2}' "/proc/$p/status" 2>/dev/null || true)
  cpu=$(awk -v hz="$(getconf CLK_TCK)" '{print ($14 + $15) / hz}' "/proc/$p/stat" 2>/dev/null || true)
  [ -n "$rss" ] && [ -n "$cpu" ] || return 0
  ep=0; up=0
  if [ -s "$out/$n/episodes.csv" ]; then
    read -r ep up < <(awk -F, 'NR == 1 {for (i = 1; i <= NF; i++) if ($i == "updates") u = i; next}
                               {e = $1; v = $u} END {print e + 0, v + 0}' "$out/$n/episodes.csv")
  fi
  echo "$(( $(date +%s) - start )),${segment[$n]},$p,$rss,$hwm,$cpu,$ep,$up" >> "$out/$n/samples.csv"
}

for n in "${names[@]}"; do
  segment[$n]=0
  if [ -e "$out/$n/checkpoints/latest.pt" ]; then launch "$n" resume; else launch "$n" fresh; fi
done
sleep 2
for n in "${names[@]}"; do
  mkdir -p "$out/$n"
  [ -s "$out/$n/samples.csv" ] || echo "t_s,segment,pid,rss_kib,hwm_kib,cpu_s,episodes,updates" > "$out/$n/samples.csv"
done
echo "[soak] $(date -Is) started: ${names[*]}; kill every $kill_min min; stop after $hours h" | tee -a "$out/soak.log"
next_kill=$((start + kill_min * 60))
while [ "$(date +%s)" -lt "$end" ]; do
  for n in "${names[@]}"; do
    if ! kill -0 "${pid[$n]}" 2>/dev/null; then
      wait "${pid[$n]}" && rc=0 || rc=$?
      echo "[soak] $(date -Is) $n (pid ${pid[$n]}) ended by itself, status $rc; see $out/$n.log" | tee -a "$out/soak.log"
      exit 1
    fi
    sample "$n"
  done
  if [ "$(date +%s)" -ge "$next_kill" ]; then
    for n in "${names[@]}"; do
      if [ ! -e "$out/$n/checkpoints/latest.pt" ]; then
        echo "[soak] $(date -Is) $n has no checkpoint yet: not killed this time" | tee -a "$out/soak.log"; continue
      fi
      kill -KILL "${pid[$n]}"; wait "${pid[$n]}" 2>/dev/null || true
      segment[$n]=$((segment[$n] + 1))
      echo "[soak] $(date -Is) $n killed (SIGKILL), resuming as segment ${segment[$n]}" | tee -a "$out/soak.log"
      launch "$n" resume
    done
    next_kill=$((next_kill + kill_min * 60))
  fi
  sleep "$sample_s"
done
for n in "${names[@]}"; do kill -TERM "${pid[$n]}"; done
for n in "${names[@]}"; do
  wait "${pid[$n]}" && rc=0 || rc=$?
  echo "[soak] $(date -Is) $n stopped with SIGTERM, status $rc" | tee -a "$out/soak.log"
done
