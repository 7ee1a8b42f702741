#!/usr/bin/env bash
# Builds inkcell with every test and runs them all (CTest), then a short fuzz run of every decoder
# of untrusted input (tools/fuzz.sh 5: 5 s per target, ASan + UBSan, its own build-fuzz/).
# Installs missing Debian packages first. Safe to run twice: the build is incremental and the
# tests use temporary directories.
#   bash tools/test.sh            (as root, or with sudo available)
# Two jobs need nothing from the main build and run beside it at the lowest CPU priority (nice
# 19), on what the build's link steps and the tests' waits leave idle: the fuzz build (clang,
# build-fuzz/, one compiler at a time to bound memory; what is not built when CTest ends is built
# in the foreground by the fuzz run) and the container test's base image (docker/base-image.sh:
# mmdebstrap, mostly apt downloads; the test waits on its lock). Each logs to
# BUILD_DIR/{fuzz-build,base-image}.log.
set -euo pipefail
cd "$(dirname "$0")/.."
# Where the time goes, printed at the end (CI keeps only the totals otherwise).
phase_start=$SECONDS
phases=""
phase_done() {
  phases="$phases $1 $((SECONDS - phase_start)) s,"
  phase_start=$SECONDS
}
bash tools/deps.sh
phase_done deps
BUILD_DIR=${INKCELL_BUILD_DIR:-build}
mkdir -p "$BUILD_DIR"
bg_pids=()
# Background jobs get their own process group (set -m), so that an early exit stops their
# compilers too; they stay in this session, where nice ranks them below the build and the tests.
stop_background() { for p in "${bg_pids[@]}"; do kill -- -"$p" 2>/dev/null || true; done; }
trap stop_background EXIT
set -m
FUZZ_BUILD_ONLY=1 FUZZ_BUILD_JOBS=1 nice -n 19 bash tools/fuzz.sh >"$BUILD_DIR/fuzz-build.log" 2>&1 &
fuzz_build=$!
bg_pids+=("$fuzz_build")
if [ "$(id -u)" -eq 0 ] && command -v podman >/dev/null && command -v mmdebstrap >/dev/null; then
  nice -n 19 bash docker/base-image.sh podman >"$BUILD_DIR/base-image.log" 2>&1 &
  bg_pids+=($!)
fi
set +m
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Release -DINKCELL_WERROR=ON \
  -DINKCELL_BUILD_TESTS=ON -DINKCELL_BUILD_BENCHMARKS=ON
cmake --build "$BUILD_DIR" -j "$(nproc)"
phase_done build
ctest --test-dir "$BUILD_DIR" --output-on-failure -j "$(nproc)"
phase_done ctest
if kill -0 "$fuzz_build" 2>/dev/null; then
  # Not done on the idle CPU: stopped (ninja removes what it was writing), and tools/fuzz.sh
  # below builds the rest on both cores at normal priority.
  echo "fuzz: the background build is not done yet; finishing it in the foreground"
  kill -- -"$fuzz_build" 2>/dev/null || true
  wait "$fuzz_build" 2>/dev/null || true
else
  wait "$fuzz_build" || { cat "$BUILD_DIR/fuzz-build.log"; echo "fuzz build failed"; exit 1; }
  echo "$(tail -1 "$BUILD_DIR/fuzz-build.log") (in the background)"
fi
bash tools/fuzz.sh 5
phase_done fuzz
echo "test.sh: ${phases%,}; total $SECONDS s"
