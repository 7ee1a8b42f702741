#!/usr/bin/env bash
# Builds inkcell with every test and runs them all (CTest), then a short fuzz run of every decoder
# of untrusted input (tools/fuzz.sh 5: 5 s per target, ASan + UBSan, its own build-fuzz/).
# Installs missing Debian packages first. Safe to run twice: the build is incremental and the
# tests use temporary directories.
#   bash tools/test.sh            (as root, or with sudo available)
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/deps.sh
BUILD_DIR=${INKCELL_BUILD_DIR:-build}
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Release -DINKCELL_WERROR=ON \
  -DINKCELL_BUILD_TESTS=ON -DINKCELL_BUILD_BENCHMARKS=ON
cmake --build "$BUILD_DIR" -j "$(nproc)"
ctest --test-dir "$BUILD_DIR" --output-on-failure -j "$(nproc)"
bash tools/fuzz.sh 5
