#!/usr/bin/env bash
# Installs every dependency of splinerl from Debian packages. Idempotent: when all
# packages are already present it runs no apt command and returns in about a second.
#   bash scripts/install-deps.sh           what the build and the tests need, the Python
#                                          package's too (python/: python3-torch, the same
#                                          LibTorch 1.13, pybind11, pytest; about 30 s more
#                                          on a fresh machine)
#   bash scripts/install-deps.sh --bench   the same (kept for older instructions: the
#                                          default set now has python3-torch)
#   bash scripts/install-deps.sh --cluster also Slurm and munge (slurm-wlm), for the slow
#                                          test of `splinerl sweep --slurm` on this machine
#   bash scripts/install-deps.sh --fuzz    also clang-14 and libFuzzer (libfuzzer-14-dev), for
#                                          the fuzz targets of tests/fuzz/ (docs/reliability.md)
set -euo pipefail

PACKAGES=(
  build-essential cmake ninja-build ccache pkg-config git
  libtorch-dev libopenblas0-openmp libopenblas-openmp-dev
  libmujoco-dev libqhull-dev
  libtomlplusplus-dev libcli11-dev nlohmann-json3-dev libfmt-dev libtcmalloc-minimal4
  googletest libgtest-dev libgmock-dev libbenchmark-dev
  python3-matplotlib python3-numpy
  python3-dev python3-torch pybind11-dev python3-pybind11 python3-pytest
  libosmesa6-dev ffmpeg
  openmpi-bin
)
for arg in "$@"; do
  case "$arg" in
    --bench) ;;  # python3-torch is in the default set now (import splinerl, tests/python/)
    --cluster) PACKAGES+=(slurm-wlm munge) ;;
    --fuzz) PACKAGES+=(clang-14 libfuzzer-14-dev) ;;
    *) echo "install-deps: unknown option '$arg' (known: --bench, --cluster, --fuzz)" >&2; exit 2 ;;
  esac
done

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi

if [ ${#missing[@]} -gt 0 ]; then
  echo "install-deps: installing ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
else
  echo "install-deps: all ${#PACKAGES[@]} packages already installed"
fi

# Debian's default BLAS alternative may be the reference implementation, which makes
# LibTorch's matrix products ~10x slower here. Point the alternatives at OpenBLAS.
arch=$(dpkg-architecture -qDEB_HOST_MULTIARCH 2>/dev/null || echo x86_64-linux-gnu)
for lib in libblas.so.3 liblapack.so.3; do
  target=$(update-alternatives --list "${lib}-${arch}" 2>/dev/null | grep -m1 openblas-openmp || true)
  if [ -n "$target" ]; then
    current=$(readlink -f "/usr/lib/${arch}/${lib}" || true)
    if [ "$current" != "$(readlink -f "$target")" ]; then
      echo "install-deps: selecting $target for ${lib}"
      $SUDO update-alternatives --set "${lib}-${arch}" "$target" >/dev/null
    fi
  fi
done
