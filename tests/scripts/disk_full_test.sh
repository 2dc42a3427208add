#!/usr/bin/env bash
# Disk full and read-only run directories (issue 20). A CartPole SPL run whose log cannot
# grow stops naming episodes.csv, which keeps only whole rows. A run trains into a
# tmpfs too small for its checkpoints: it must stop with an error naming the path it could not write,
# leave no temporary file behind and keep its last checkpoint whole; after the file system
# grows it resumes and ends with the same episodes.csv, eval.csv and summary.json (times
# aside) as a run that never ran out of space. Then the file system is remounted read-only:
# a resume and a fresh run must fail naming the path, with every file unchanged.
# Needs root (mount); exits 77 (skipped) without it.
#   bash tests/scripts/disk_full_test.sh SPLINERL_BINARY SOURCE_DIR
set -euo pipefail
bin=$(readlink -f "${1:?usage: disk_full_test.sh SPLINERL_BINARY SOURCE_DIR}")
src=${2:?usage: disk_full_test.sh SPLINERL_BINARY SOURCE_DIR}
t=$(mktemp -d /tmp/splinerl_disk_test.XXXXXX)
mnt=$t/mnt
mkdir -p "$mnt"
cleanup() { umount "$mnt" 2> /dev/null || true; rm -rf "$t"; }
trap cleanup EXIT
if [ "$(id -u)" != 0 ] || ! mount -t tmpfs -o size=32k tmpfs "$mnt" 2> /dev/null; then
  echo "disk_full_test: skipped (needs root to mount a tmpfs)"
  exit 77
fi
fail() { echo "disk_full_test: FAIL: $*" >&2; exit 1; }

cfg=$src/configs/cartpole/spl.toml
sets=(--set run.checkpoint_interval=10 --set run.eval_interval=20 --set run.eval_episodes=2)
# shellcheck source=lib.sh
. "$(dirname "$0")/lib.sh"  # strip_summary
digest() { (cd "$1" && find . -type f ! -name .lock | sort | xargs sha256sum); }

"$bin" --threads 1 train --quiet --config "$cfg" --seed 3 --episodes 60 "${sets[@]}" --out "$t/ref" \
  > "$t/ref.log" 2>&1 || fail "the reference run failed: $(tail -3 "$t/ref.log")"

# 1. Out of space while appending to episodes.csv (32 KiB hold about 230 rows; no checkpoint
# before 1,000 episodes): the run stops naming the file, which ends with its last whole row.
if "$bin" --threads 1 train --quiet --config "$cfg" --seed 3 --episodes 400 --set run.checkpoint_interval=1000 \
  --set run.eval_interval=0 --out "$mnt/log" > "$t/log.log" 2>&1; then
  fail "the run into a 32 KiB file system did not fail"
fi
grep -q "cannot append to $mnt/log/episodes.csv: No space left on device" "$t/log.log" ||
  fail "the error does not name episodes.csv and the full disk: $(tail -3 "$t/log.log")"
[ "$(tail -c 1 "$mnt/log/episodes.csv" | od -An -c | tr -d ' ')" = '\n' ] || fail "episodes.csv ends with half a row"
fields=$(awk -F, '{print NF}' "$mnt/log/episodes.csv" | sort -u | wc -l)
[ "$fields" = 1 ] || fail "episodes.csv has rows of different lengths"
echo "disk_full_test: out of space in the log after $(($(wc -l < "$mnt/log/episodes.csv") - 1)) episodes: $(grep -m1 error "$t/log.log")"
umount "$mnt"
mount -t tmpfs -o size=600k tmpfs "$mnt"

# 2. Out of space at a checkpoint: a 256 KiB checkpoint (the replay buffer) cannot be written twice in 600 KiB.
run=$mnt/run
if "$bin" --threads 1 train --quiet --config "$cfg" --seed 3 --episodes 60 "${sets[@]}" --out "$run" \
  > "$t/full.log" 2>&1; then
  fail "the run into a 600 KiB file system did not fail"
fi
grep -q "No space left on device" "$t/full.log" || fail "the error does not say the disk is full: $(tail -3 "$t/full.log")"
grep -q "$run/" "$t/full.log" || fail "the error does not name the path: $(tail -3 "$t/full.log")"
leftovers=$(find "$run" -name '*.tmp*')
[ -z "$leftovers" ] || fail "temporary files left behind: $leftovers"
[ -e "$run/checkpoints/latest.pt" ] || fail "no checkpoint survived"
echo "disk_full_test: out of space at episode $(($(wc -l < "$run/episodes.csv") - 1)): $(grep -m1 error "$t/full.log")"

# 3. Space freed: the resume continues exactly.
mount -o remount,size=64m "$mnt"
"$bin" --threads 1 train --quiet --resume --episodes 60 --out "$run" > "$t/resume.log" 2>&1 ||
  fail "the resume after freeing space failed: $(tail -3 "$t/resume.log")"
cmp -s "$t/ref/episodes.csv" "$run/episodes.csv" || fail "episodes.csv differs from the uninterrupted run"
cmp -s "$t/ref/eval.csv" "$run/eval.csv" || fail "eval.csv differs from the uninterrupted run"
[ "$(strip_summary "$t/ref/summary.json")" = "$(strip_summary "$run/summary.json")" ] ||
  fail "summary.json differs from the uninterrupted run"

# 4. Read-only: extending the run and starting another fail naming the path; nothing changes.
before=$(digest "$run")
mount -o remount,ro "$mnt"
if "$bin" --threads 1 train --quiet --resume --episodes 80 --out "$run" > "$t/ro.log" 2>&1; then
  fail "a resume in a read-only directory did not fail"
fi
grep -q "$run" "$t/ro.log" || fail "the read-only error does not name the path: $(tail -3 "$t/ro.log")"
grep -qi "read-only" "$t/ro.log" || fail "the error does not say the file system is read-only: $(tail -3 "$t/ro.log")"
if "$bin" --threads 1 train --quiet --config "$cfg" --episodes 5 --out "$mnt/other" > "$t/ro2.log" 2>&1; then
  fail "a fresh run in a read-only directory did not fail"
fi
grep -q "$mnt/other" "$t/ro2.log" || fail "the fresh run's error does not name the path: $(tail -3 "$t/ro2.log")"
[ "$before" = "$(digest "$run")" ] || fail "files changed in the read-only run directory"
echo "disk_full_test: read-only: $(grep -m1 error "$t/ro.log"); $(grep -m1 error "$t/ro2.log")"
echo "disk_full_test: OK"
