#!/usr/bin/env bash
# Reruns a committed gridworld study with this build and compares what it writes with the
# committed files (issue 18: the study trains through the sweep engine, and its committed
# results must still come out byte for byte). The study is
# docs/results/gridworld-huber-fixed-point/qr-kappa0.1-seed0: QR, seed 0, 5,000 episodes,
# Huber threshold 0.1, written on 2026-12-13 by the binary of 344fa7a, before the sweep
# engine existed. About 2 minutes on one core here.
#
# Usage: gridworld_reproduce_test.sh SPLINERL SOURCE_DIR
# Compared byte for byte: the analysis (w1.csv, learned_quantiles.csv, overestimation.csv,
# trajectory.csv), the Monte-Carlo check (mc_check.csv), and the run's episodes.csv in the
# ten columns the 2026-12-13 binary wrote (later binaries append the q_* statistics). Not
# compared: the figures (they depend on matplotlib's version; on 2026-12-18 they matched
# too), report.md, runs.csv, summary.json and study_time.csv (they hold wall times and the
# command line) and config.toml (later binaries write keys added since, at their defaults).
set -uo pipefail
bin=$1
src=$2
source "$(dirname "$0")/check.sh"
ref="$src/docs/results/gridworld-huber-fixed-point/qr-kappa0.1-seed0"
out="$work/study"

# The kernels are pinned by splinerl itself (docs/reliability.md); the environment's own
# settings would be respected and could give other bytes, so this test clears them.
env -u OPENBLAS_CORETYPE -u ATEN_CPU_CAPABILITY -u SPLINERL_NATIVE_KERNELS \
  "$bin" --threads 1 study gridworld --out "$out" --seeds 1 --episodes 5000 --methods qr --jobs 1 \
  --mc-rollouts 1000 --set head.huber_kappa=0.1 --configs "$src/configs/gridworld" --no-plots --quiet \
  >"$work/study.log" 2>&1
status=$?
check "the study ran (status $status; $(tail -n 1 "$work/study.log"))" test $status -eq 0

for f in w1.csv learned_quantiles.csv overestimation.csv trajectory.csv mc_check.csv; do
  check "$f is the committed one" cmp "$ref/$f" "$out/$f"
done
episodes=runs/qr/seed0/episodes.csv
check "episodes.csv has the committed run's 5,000 rows in its first ten columns" \
  cmp <(cut -d, -f1-10 "$ref/$episodes") <(cut -d, -f1-10 "$out/$episodes")

if [[ $failures -ne 0 ]]; then
  echo "$failures check(s) failed"
  exit 1
fi
echo "all checks passed"
