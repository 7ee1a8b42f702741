#!/usr/bin/env bash
# The long soak (issue 19): BALLS balls (default 10000) through the whole simulated cell with
# seeded faults, under retention in every daemon; tests/soak_test.cc says what it checks. It
# prints a line every BALLS/50 balls (done, seconds, each daemon's RSS, MiB and artifacts held
# per kind) and a summary at the end; the default test suite runs the same test with 6 balls.
# About 5.5 s a ball on two cores (most of it the camera's rendering and the inspection).
#   tools/soak.sh [BALLS] [SEED]          # BUILD_DIR (default build) holds the binaries
set -euo pipefail
cd "$(dirname "$0")/.."
build=${BUILD_DIR:-build}
balls=${1:-10000}
seed=${2:-1}
[[ $balls =~ ^[1-9][0-9]*$ && $seed =~ ^[1-9][0-9]*$ ]] || { echo "usage: $0 [BALLS] [SEED]" >&2; exit 2; }
[[ -x $build/tests/soak_test ]] || { echo "no $build/tests/soak_test: build it first (cmake --build $build --target soak_test)" >&2; exit 2; }
# The daemons' own JSON log lines go to their log files; the test prints its progress.
INKCELL_SOAK_BALLS=$balls INKCELL_SOAK_SEED=$seed exec "$build/tests/soak_test" --gtest_color=no
