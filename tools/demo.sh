#!/usr/bin/env bash
# Runs the cell in simulation on generated balls and prints a readable report. Installs missing
# Debian packages and builds first. Safe to run twice.
#   bash tools/demo.sh [--balls N] [--workdir DIR]      (as root, or with sudo available)
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/deps.sh
BUILD_DIR=${INKCELL_BUILD_DIR:-build}
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Release -DINKCELL_WERROR=ON \
  -DINKCELL_BUILD_TESTS=ON -DINKCELL_BUILD_BENCHMARKS=ON > /dev/null
cmake --build "$BUILD_DIR" -j "$(nproc)" --target inkcell
exec "$BUILD_DIR/tools/inkcell/inkcell" demo "$@"
