#!/usr/bin/env bash
# Builds the libFuzzer targets of fuzz/ (clang-16, ASan + UBSan) in their own build directory and
# runs each for N seconds from its seed corpus (fuzz/corpus/<target>/). A target stops at its first
# crash, leak, sanitizer report, 10 s stall or 2 GB of memory, leaving the input as
# <build dir>/artifacts/<target>/crash-<sha1> (or leak-, timeout-, oom-); the others still run,
# and the script fails if any target stopped.
#   bash tools/fuzz.sh          10 s per target
#   bash tools/fuzz.sh 5        5 s per target (the short run tools/test.sh does)
#   bash tools/fuzz.sh 600      the long run
#   FUZZ_TARGETS="cloud_io_fuzzer" bash tools/fuzz.sh 60    one target
#   FUZZ_PARALLEL=1 bash tools/fuzz.sh 600                    one target at a time (default: one
#                                                              per core)
#   FUZZ_BUILD_ONLY=1 bash tools/fuzz.sh                      build, run nothing (tools/test.sh
#                                                              builds in the background this way)
# New inputs found during a run go to <build dir>/corpus/<target>/, never into the repository's
# corpus: add an interesting one by hand.
set -euo pipefail
cd "$(dirname "$0")/.."
SECONDS_PER_TARGET=${1:-10}
BUILD_DIR=${INKCELL_FUZZ_BUILD_DIR:-build-fuzz}
JOBS=${FUZZ_BUILD_JOBS:-2}
# clang 16: the product's C++20 (lambdas capturing structured bindings) needs it; clang 14 fails.
FUZZ_CC=${FUZZ_CC:-clang-16}
FUZZ_CXX=${FUZZ_CXX:-clang++-16}
ALL_TARGETS="cloud_io_fuzzer image_header_fuzzer image_decode_fuzzer ethercat_frame_fuzzer
  ethercat_mailbox_fuzzer sii_fuzzer esi_fuzzer recipe_fuzzer cell_fuzzer plan_fuzzer
  trajectory_fuzzer groove_model_fuzzer"
TARGETS=${FUZZ_TARGETS:-$ALL_TARGETS}

start=$(date +%s)
mkdir -p "$BUILD_DIR"
CC=$FUZZ_CC CXX=$FUZZ_CXX cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DINKCELL_FUZZ=ON -DINKCELL_WERROR=OFF -DINKCELL_BUILD_TESTS=OFF -DINKCELL_BUILD_BENCHMARKS=OFF \
  >"$BUILD_DIR/configure.log" 2>&1 || { cat "$BUILD_DIR/configure.log"; exit 1; }
cmake --build "$BUILD_DIR" --target inkcell_fuzzers -j "$JOBS"
built=$(date +%s)
if [ -n "${FUZZ_BUILD_ONLY:-}" ]; then
  echo "fuzz: built in $((built - start)) s"
  exit 0
fi
echo "fuzz: built in $((built - start)) s; running ${SECONDS_PER_TARGET} s per target"

# One target per core at a time (each libFuzzer run is one process): the short run takes
# N s × targets / cores. FUZZ_PARALLEL=1 runs them one after the other.
PARALLEL=${FUZZ_PARALLEL:-$(nproc)}
run_one() {
  local t=$1
  local work="$BUILD_DIR/corpus/$t" artifacts="$BUILD_DIR/artifacts/$t" log="$BUILD_DIR/$t.log"
  local result="$BUILD_DIR/$t.result"
  mkdir -p "$work" "$artifacts"
  local dict=()
  if [ -f "fuzz/dict/$t.dict" ]; then dict=(-dict="fuzz/dict/$t.dict"); fi
  # The repository corpus is read; new inputs are written to the build dir's corpus only.
  # -rss_limit_mb bounds memory like a daemon's container; -timeout catches stalls.
  if "$BUILD_DIR/fuzz/$t" "$work" "fuzz/corpus/$t" -max_total_time="$SECONDS_PER_TARGET" \
    -rss_limit_mb=2048 -timeout=10 -max_len=65536 -print_final_stats=1 "${dict[@]}" \
    -artifact_prefix="$artifacts/" >"$log" 2>&1; then
    local execs cov
    execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' || true)
    cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 || true)
    echo "fuzz: $t ok: ${execs:-?} runs, ${cov:-cov: ?}" >"$result"
  else
    {
      echo "fuzz: $t FAILED (log $log, input in $artifacts/):"
      grep -E 'ERROR|SUMMARY|runtime error|Test unit written|terminate|what\(\)|No such' "$log" |
        head -20 || true
    } >"$result"
  fi
}
running=0
for t in $TARGETS; do
  rm -f "$BUILD_DIR/$t.result"
  run_one "$t" &
  running=$((running + 1))
  if [ "$running" -ge "$PARALLEL" ]; then
    wait -n || true
    running=$((running - 1))
  fi
done
wait
failed=()
for t in $TARGETS; do
  if [ -f "$BUILD_DIR/$t.result" ]; then cat "$BUILD_DIR/$t.result"; fi
  if ! grep -q "^fuzz: $t ok" "$BUILD_DIR/$t.result" 2>/dev/null; then failed+=("$t"); fi
done
echo "fuzz: done in $(($(date +%s) - start)) s"
if [ ${#failed[@]} -ne 0 ]; then
  echo "fuzz: crashes in ${failed[*]}"
  exit 1
fi
