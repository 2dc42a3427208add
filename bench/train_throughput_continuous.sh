#!/usr/bin/env bash
# End-to-end training throughput of DDPG and SAC (issue 16): env steps per second and
# updates per second of `splinerl train` on HalfCheetahBullet, one thread, as the run's
# summary.json reports them. Each preset trains for STEPS env steps (default 6000), the
# first 1,000 of them random actions without updates (agent.random_steps and
# agent.learning_starts lowered from the presets' 10,000), so about STEPS - 1000 updates are
# timed with the physics, acting and replay. No evaluation or checkpoint falls inside.
# Usage: bash bench/train_throughput_continuous.sh [BINARY] [STEPS]  -> a markdown table.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
bin="${1:-$root/build/splinerl}"
steps="${2:-6000}"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
echo "| agent/head | env steps/s | updates/s | wall (s) |"
echo "|---|---|---|---|"
for run in ddpg/expected ddpg/qr ddpg/spl sac/expected sac/qr sac/spl; do
  out="$tmp/${run/\//-}"
  "$bin" --threads 1 train --config "$root/configs/$run.toml" --steps "$steps" --seed 0 \
      --set run.env=HalfCheetahBullet --set agent.random_steps=1000 --set agent.learning_starts=1000 \
      --quiet --out "$out" > /dev/null
  /usr/bin/python3 - "$out/summary.json" "$run" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
print("| %s | %.0f | %.0f | %.1f |" % (sys.argv[2], s["steps_per_second"], s["updates_per_second"], s["wall_seconds"]))
PY
done
