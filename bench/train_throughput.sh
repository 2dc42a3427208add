#!/usr/bin/env bash
# Training-loop throughput of every CartPole preset (issue 3): env steps per second and
# updates per second of `splinerl train`, one thread, as the run's summary.json reports
# them. Each preset trains for STEPS env steps (default 6000) with its learning_starts of
# 1000, so about STEPS - 1000 updates are timed along with the env steps and acting.
# Usage: bash bench/train_throughput.sh [BINARY] [STEPS]  -> a markdown table on stdout.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
bin="${1:-$root/build/splinerl}"
steps="${2:-6000}"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
echo "| preset | env steps/s | updates/s | wall (s) |"
echo "|---|---|---|---|"
for cfg in dqn qr iqn fqf ncqr mm ndqfn spl spl1 ndqfn1 spl-rnd ndqfn-uni; do
  "$bin" --threads 1 train --config "$root/configs/cartpole/$cfg.toml" --steps "$steps" --seed 0 \
      --quiet --out "$tmp/$cfg" > /dev/null
  /usr/bin/python3 - "$tmp/$cfg/summary.json" "$cfg" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
print("| %s | %.0f | %.0f | %.1f |" % (sys.argv[2], s["steps_per_second"], s["updates_per_second"], s["wall_seconds"]))
PY
done
