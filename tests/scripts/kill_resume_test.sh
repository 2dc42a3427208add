#!/usr/bin/env bash
# Fault injection (issue 20): a run killed with SIGKILL at random instants and resumed each
# time ends with the same episodes.csv, eval.csv, summary.json (its wall times and rates
# aside) and the same critic (its values at start states) as the run never interrupted:
# DQN+SPL on CartPole, DDPG+SPL and SAC+QR on PointReach, KILLS (20) kills each; then a
# sweep process, KILLS kills of its whole process group.
# Checkpoints every episode (or every 200 steps) and evaluations every 2 make kills during a
# checkpoint write, a log append and an evaluation likely. The kill instants come from a
# seed the script prints; pass it back to replay a failure.
#   bash tests/scripts/kill_resume_test.sh SPLINERL_BINARY SOURCE_DIR [KILLS] [SEED]
set -euo pipefail
bin=${1:?usage: kill_resume_test.sh SPLINERL_BINARY SOURCE_DIR [KILLS] [SEED]}
src=${2:?usage: kill_resume_test.sh SPLINERL_BINARY SOURCE_DIR [KILLS] [SEED]}
kills=${3:-20}
bin=$(readlink -f "$bin")
seed=${4:-$(od -An -N2 -tu2 /dev/urandom | tr -d ' ')}
RANDOM=$seed
echo "kill_resume_test: seed $seed, $kills kills per run"
t=$(mktemp -d /tmp/splinerl_kill_test.XXXXXX)
trap 'rm -rf "$t"' EXIT
fail() { echo "kill_resume_test: FAIL (seed $seed): $*" >&2; exit 1; }

# name | preset | budget | overrides
cases=(
  "dqn-spl|cartpole/spl|--episodes 80|--set agent.learning_starts=200 --set run.checkpoint_interval=1 --set run.eval_interval=2 --set run.eval_episodes=2"
  "ddpg-spl|ddpg/spl|--steps 6000|--set run.env=PointReach --set agent.learning_starts=300 --set agent.random_steps=300 --set agent.replay_capacity=5000 --set run.checkpoint_interval=200 --set run.eval_interval=400 --set run.eval_episodes=2"
  "sac-qr|sac/qr|--steps 6000|--set run.env=PointReach --set agent.learning_starts=300 --set agent.random_steps=300 --set agent.replay_capacity=5000 --set run.checkpoint_interval=200 --set run.eval_interval=400 --set run.eval_episodes=2"
)

# shellcheck source=lib.sh
. "$(dirname "$0")/lib.sh"  # strip_summary

for c in "${cases[@]}"; do
  IFS='|' read -r name preset budget sets <<< "$c"
  cfg="$src/configs/$preset.toml"
  ref=$t/$name-ref
  # shellcheck disable=SC2086
  "$bin" --threads 1 train --quiet --config "$cfg" $budget $sets --out "$ref" > "$t/$name-ref.log" 2>&1 ||
    fail "$name: the uninterrupted run failed: $(tail -3 "$t/$name-ref.log")"
  ref_time=$(/usr/bin/python3 -c "import json; print(json.load(open('$ref/summary.json'))['wall_seconds'])")
  run=$t/$name
  survived=0 fresh_starts=0 tries=0 at=""
  # Until KILLS kills have hit a running process (or the run is done; at most 3 x KILLS
  # starts).
  while [ "$survived" -lt "$kills" ] && [ "$tries" -lt $((3 * kills)) ]; do
    tries=$((tries + 1))
    if [ -e "$run/checkpoints/latest.pt" ]; then
      args=(train --quiet --resume $budget --out "$run")
    else
      rm -rf "$run"  # killed before its first checkpoint: nothing to resume
      fresh_starts=$((fresh_starts + 1))
      # shellcheck disable=SC2206
      args=(train --quiet --config "$cfg" $budget $sets --out "$run")
    fi
    "$bin" --threads 1 "${args[@]}" >> "$t/$name.log" 2>&1 &
    pid=$!
    # A random instant from 0.3 s (still starting: loading the checkpoint) to start-up plus
    # a twentieth of the run's time (training, appending to the logs, checkpointing, evaluating).
    delay=$(/usr/bin/python3 -c "print(0.3 + ($RANDOM / 32767.0) * (1.2 + $ref_time / 20))")
    sleep "$delay"
    if kill -9 "$pid" 2> /dev/null; then
      survived=$((survived + 1))
      at+=" $( [ -e "$run/episodes.csv" ] && echo $(($(wc -l < "$run/episodes.csv") - 1)) || echo -)"
    fi
    wait "$pid" 2> /dev/null || true
    [ -e "$run/summary.json" ] && grep -q '"episodes"' "$run/summary.json" && break
  done
  if [ ! -e "$run/summary.json" ]; then
    if [ -e "$run/checkpoints/latest.pt" ]; then
      # shellcheck disable=SC2086
      "$bin" --threads 1 train --quiet --resume $budget --out "$run" >> "$t/$name.log" 2>&1 ||
        fail "$name: the final resume failed: $(tail -3 "$t/$name.log")"
    else
      rm -rf "$run"
      # shellcheck disable=SC2086
      "$bin" --threads 1 train --quiet --config "$cfg" $budget $sets --out "$run" >> "$t/$name.log" 2>&1 ||
        fail "$name: the final run failed"
    fi
  fi
  cmp -s "$ref/episodes.csv" "$run/episodes.csv" || fail "$name: episodes.csv differs after $survived kills"
  cmp -s "$ref/eval.csv" "$run/eval.csv" || fail "$name: eval.csv differs after $survived kills"
  [ "$(strip_summary "$ref/summary.json")" = "$(strip_summary "$run/summary.json")" ] ||
    fail "$name: summary.json differs after $survived kills"
  # The critic's values at 5 start states (the JSON without the run's own path).
  (cd "$t" && "$bin" --threads 1 values --json --states 5 --run "$name-ref") | sed 's/"run":"[^"]*"//' > "$t/$name-ref.values"
  (cd "$t" && "$bin" --threads 1 values --json --states 5 --run "$name") | sed 's/"run":"[^"]*"//' > "$t/$name.values"
  cmp -s "$t/$name-ref.values" "$t/$name.values" || fail "$name: the final critic's values differ"
  echo "kill_resume_test: $name: $survived kills of a running process ($fresh_starts fresh starts before a first checkpoint), same episodes.csv, eval.csv, summary.json and critic values; episodes logged at each kill:$at"
done
# A sweep process (the smoke sweep, 4 CartPole runs at --jobs 2, in its own process group),
# SIGKILLed as a whole at KILLS random instants and started again each time: every run's
# episodes.csv equals that of a sweep never interrupted, and a last start trains nothing.
sweep=$src/configs/sweeps/smoke.toml
"$bin" --threads 1 sweep "$sweep" --out "$t/sweep-ref" --jobs 2 > "$t/sweep-ref.log" 2>&1 ||
  fail "sweep: the uninterrupted sweep failed: $(tail -3 "$t/sweep-ref.log")"
# Every run's log; a run cut off before its first checkpoint is moved aside as
# NAME.incomplete and restarted, and is not one of the sweep's runs.
logs() { (cd "$1/runs" && find . -name episodes.csv -not -path '*.incomplete*' | sort | xargs sha256sum); }
survived=0 tries=0
while [ "$survived" -lt "$kills" ] && [ "$tries" -lt $((3 * kills)) ]; do
  tries=$((tries + 1))
  setsid "$bin" --threads 1 sweep "$sweep" --out "$t/sweep" --jobs 2 >> "$t/sweep.log" 2>&1 &
  pid=$!
  # 0.3 to 1.2 s: start-up takes about 0.5 s, so each start gets a little further and the
  # 10-second sweep is killed at least 20 times before it finishes (16 with up to 1.5 s).
  delay=$(/usr/bin/python3 -c "print(0.3 + ($RANDOM / 32767.0) * 0.9)")
  sleep "$delay"
  if kill -9 -- -"$pid" 2> /dev/null; then survived=$((survived + 1)); fi
  wait "$pid" 2> /dev/null || true
  # Every process of the group is gone before the next start (children die with it).
  for _ in $(seq 100); do kill -0 -- -"$pid" 2> /dev/null || break; sleep 0.05; done
  grep -q "4 of 4 runs already complete" "$t/sweep.log" && break
done
"$bin" --threads 1 sweep "$sweep" --out "$t/sweep" --jobs 2 >> "$t/sweep.log" 2>&1 ||
  fail "sweep: the final start failed: $(tail -3 "$t/sweep.log")"
[ "$(logs "$t/sweep-ref")" = "$(logs "$t/sweep")" ] || fail "sweep: episodes.csv differ after $survived kills"
"$bin" --threads 1 sweep "$sweep" --out "$t/sweep" --jobs 2 > "$t/sweep-last.log" 2>&1
grep -q "4 of 4 runs already complete; 0 to train" "$t/sweep-last.log" || fail "sweep: a finished sweep trained again"
echo "kill_resume_test: sweep: $survived kills of the whole process group, every run's episodes.csv the same"
echo "kill_resume_test: OK (seed $seed)"
