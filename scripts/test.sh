#!/usr/bin/env bash
# Installs, builds and runs the default test suite (labels unit and integration; the
# learning tests labelled slow are left out: run them with `ctest --test-dir build -L slow`).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
ctest --test-dir build -LE slow --output-on-failure -j "${SPLINERL_JOBS:-$(nproc)}" --timeout 600
