#!/usr/bin/env bash
# Motion-planning benchmark: trajectory generation time for a whole ball and the cycle time
# against its lower bound (inked length / ink speed + transitions at their own speeds), for the
# three groove patterns on the default cell, one core. max_jerk is the largest |third finite
# difference| of the written 1 ms samples over the axis's jerk limit (deploy/cells/default.json),
# worst axis; the CSV's 9 decimals make that at most ±4 rad/s³ of noise. check_ms is the time
# of the collision check inside plan_ms (every bus-cycle sample against the cell's collision
# model, CollisionPolicy::kReport), queries the pair distances it computed, and min_mm/pair the
# closest pair over the trajectory (negative: overlapping); these columns are the preferred
# choice's, --collisions report. refuse: the same plan with --collisions refuse (the default: the
# planner's search for a clear choice per curve and park move): "clean" with its planning time
# and the choices it solved, or the pair of the first collision it names.
#   bash tools/bench/trajectory_bench.sh [BUILD_DIR] [INK_SPEED_MM_S] [CELL_JSON]
set -euo pipefail
BUILD=${1:-build}
SPEED=${2:-100}
CELL_ARGS=()
if [[ -n "${3:-}" ]]; then CELL_ARGS=(--cell "$3"); fi
INKCELL="$BUILD/tools/inkcell/inkcell"
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
CPU=$(( $(nproc) - 1 ))
printf '%-8s %10s %12s %12s %9s %10s %8s %8s %9s %5s %9s %8s %8s %-18s %s\n' pattern plan_ms \
  cycle_s bound_s over_% inked_mm max_vel max_acc max_jerk axis check_ms queries min_mm pair \
  refuse
for pattern in paper 8panel 12panel; do
  "$INKCELL" simulate-scan --out "$WORK/$pattern" --pattern "$pattern" --on-holder --seed 2 \
    > /dev/null
  "$INKCELL" plan "$WORK/$pattern.ply" --out "$WORK/$pattern.plan.json" --quiet
  taskset -c "$CPU" "$INKCELL" trajectory --plan "$WORK/$pattern.plan.json" \
    --out "$WORK/$pattern.csv" --report "$WORK/$pattern.report.json" --ink-speed "$SPEED" --quiet \
    --collisions report "${CELL_ARGS[@]}"
  if taskset -c "$CPU" "$INKCELL" trajectory --plan "$WORK/$pattern.plan.json" \
    --out "$WORK/$pattern.refuse.csv" --report "$WORK/$pattern.refuse.json" --ink-speed "$SPEED" \
    --quiet --collisions refuse "${CELL_ARGS[@]}" 2> "$WORK/$pattern.refuse.txt"; then
    refuse=$(python3 -c 'import json, sys; c = json.load(open(sys.argv[1]))["collisions"]
j = json.load(open(sys.argv[1]))
print("clean in {:.0f} ms ({} choices, branch {}, min {:.1f} mm {})".format(
      j["timings_ms"]["plan_motion"], c["choices_tried"], c["ik_branch"], c["min_clearance_mm"],
      c["min_clearance_pair"]))' "$WORK/$pattern.refuse.json")
  else
    refuse=$(sed -n "s/.*: '\([^']*\)' and '\([^']*\)'.*/refused: \1 \/ \2/p" \
      "$WORK/$pattern.refuse.txt" | head -1)
    refuse=${refuse:-"refused: $(head -c 120 "$WORK/$pattern.refuse.txt")"}
  fi
  python3 - "$WORK/$pattern.report.json" "$pattern" "$WORK/$pattern.csv" \
    "${3:-$(dirname "$0")/../../deploy/cells/default.json}" "$refuse" <<'PY'
import csv, json, sys
j = json.load(open(sys.argv[1]))
jerk_limits = json.load(open(sys.argv[4]))["limits"]["jerk"]
with open(sys.argv[3]) as f:
  rows = [[float(v) for v in r[:8]] for r in list(csv.reader(f))[1:]]
dt = rows[1][0] - rows[0][0]
jerk, axis = 0.0, 0
for a in range(7):
  q = [r[a + 1] for r in rows]
  m = max(abs(q[k + 2] - 3 * q[k + 1] + 3 * q[k] - q[k - 1]) for k in range(1, len(q) - 2))
  if m / dt**3 / jerk_limits[a] > jerk:
    jerk, axis = m / dt**3 / jerk_limits[a], a + 1
print(f"{sys.argv[2]:<8} {j['timings_ms']['plan_motion']:10.1f} {j['cycle_time_s']:12.2f} "
      f"{j['lower_bound_s']:12.2f} {100 * (j['cycle_time_s'] / j['lower_bound_s'] - 1):9.1f} "
      f"{j['inked_length_mm']:10.0f} {j['max_vel_ratio']:8.2f} {j['max_acc_ratio']:8.2f} "
      f"{jerk:9.2f} {'q' + str(axis):>5} {j['collisions']['check_ms']:9.1f} "
      f"{j['collisions']['distance_queries']:8d} {j['collisions']['min_clearance_mm']:8.2f} "
      f"{j['collisions']['min_clearance_pair']:<18} {sys.argv[5]}")
PY
done
echo "ink speed $SPEED mm/s; the seed paper reports 24.93 s per ball (its pattern) on its cell"
