#!/usr/bin/env bash
# Installs every Debian package flexid needs (only what is missing, so a second run is fast),
# then configures and builds flexid in Release into ./build, with the Python module
# (-DFLEXID_PYTHON=ON: build/python/flexid, docs/python.md).
# Usage: scripts/setup.sh [extra cmake -D options]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

packages=(
  build-essential cmake pkg-config git
  libeigen3-dev libceres-dev libsundials-dev libopencv-core-dev libcli11-dev libsodium-dev libyaml-dev
  libfftw3-dev libboost-dev libzstd-dev zlib1g-dev
  nlohmann-json3-dev libopenmpi-dev openmpi-bin
  libgtest-dev libgmock-dev googletest libbenchmark-dev
  gnuplot-nox chromium clang-format-14 zsh groff-base
  python3-yaml python3-opencv
  pybind11-dev python3-numpy python3-pytest python3-pandas
)
missing=()
for p in "${packages[@]}"; do
  status=$(dpkg-query -W -f='${db:Status-Status}' "$p" 2>/dev/null || true)
  [ "$status" = "installed" ] || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  sudo_cmd=""
  [ "$(id -u)" -eq 0 ] || sudo_cmd="sudo"
  $sudo_cmd apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# The interactive reports' front-end packages (uPlot, inlined into every report at build time,
# and playwright-core for the browser tests), exactly as pinned by report/web/package-lock.json.
# npm ci only when the installed tree does not match (package.json pins exact versions), so a
# second run is fast.
if ! command -v npm >/dev/null 2>&1; then
  echo "setup: installing nodejs npm"
  sudo_cmd=""
  [ "$(id -u)" -eq 0 ] || sudo_cmd="sudo"
  $sudo_cmd apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq --no-install-recommends nodejs npm
fi
if ! (cd report/web && npm ls --all >/dev/null 2>&1 &&
      [ -f node_modules/uplot/dist/uPlot.iife.min.js ]); then
  echo "setup: npm ci in report/web"
  (cd report/web && npm ci --no-audit --no-fund --loglevel=error)
fi

jobs=$(nproc 2>/dev/null || echo 2)
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DBUILD_TESTING=ON -DFLEXID_BUILD_BENCHMARKS=OFF \
  -DFLEXID_PYTHON=ON "$@" >/dev/null
cmake --build build -j"$jobs"
echo "setup: flexid built in $root/build (binary: build/flexid)"
