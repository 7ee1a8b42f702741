#!/usr/bin/env bash
# The long soak (issue 19): BALLS balls (default 10000) through the whole simulated cell with
# seeded faults — kill -9 of the job service every ~500 balls, of the scan, planning and
# inspection services every ~1000, a drive fault and a dropped-frame burst every ~1500 — under
# retention in every daemon; tests/soak_test.cc says what it checks. It prints a line every
# BALLS/50 balls (done, seconds, each daemon's RSS and open fds, MiB and artifacts held per kind,
# the final states so far), the disk and memory tables every BALLS/10 balls, and at the end the
# accounting, disk and memory tables; the exit status is non-zero when a check failed. The
# default test suite runs the same test with 16 balls (each fault kind once).
# About 1.4 s a ball on two idle cores.
#   tools/soak.sh [--balls N] [--seed S]      # or: tools/soak.sh [BALLS] [SEED]
#   BUILD_DIR (default build) holds the binaries; the work directory is under TEST_TMPDIR (or
#   /tmp) and is removed when every check passed.
# For example, niced in the background with its output outside the repository:
#   mkdir -p /tmp/soak-10000 && nice -n 10 tools/soak.sh --balls 10000 > /tmp/soak-10000/soak.log 2>&1 &
set -euo pipefail
cd "$(dirname "$0")/.."
build=${BUILD_DIR:-build}
balls=10000
seed=1
positional=()
while [[ $# -gt 0 ]]; do
  case $1 in
    --balls) balls=${2:-}; shift 2 ;;
    --balls=*) balls=${1#--balls=}; shift ;;
    --seed) seed=${2:-}; shift 2 ;;
    --seed=*) seed=${1#--seed=}; shift ;;
    -h|--help) sed -n '2,16p' "$0"; exit 0 ;;
    *) positional+=("$1"); shift ;;
  esac
done
[[ ${#positional[@]} -ge 1 ]] && balls=${positional[0]}
[[ ${#positional[@]} -ge 2 ]] && seed=${positional[1]}
usage="usage: $0 [--balls N] [--seed S]"
[[ $balls =~ ^[1-9][0-9]*$ && $seed =~ ^[1-9][0-9]*$ ]] || { echo "$usage" >&2; exit 2; }
[[ -x $build/tests/soak_test ]] || { echo "no $build/tests/soak_test: build it first (cmake --build $build --target soak_test)" >&2; exit 2; }
# The daemons' own JSON log lines go to their log files; the test prints its progress.
INKCELL_SOAK_BALLS=$balls INKCELL_SOAK_SEED=$seed exec "$build/tests/soak_test" --gtest_color=no
