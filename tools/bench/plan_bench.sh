#!/usr/bin/env bash
# Whole-process benchmark of `inkcell plan` on a 500 k-point scan, on one core, against the
# stock-PCL scan steps on the same file (the scan benchmark's baseline).
#   bash tools/bench/plan_bench.sh [BUILD_DIR] [RUNS]
set -euo pipefail
BUILD=${1:-build}
RUNS=${2:-5}
INKCELL="$BUILD/tools/inkcell/inkcell"
BENCH="$BUILD/tools/bench/inkcell-bench-scan"
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
CPU=$(( $(nproc) - 1 ))

"$INKCELL" simulate-scan --out "$WORK/ball" --seed 1 --logos 1 --noise 0.05 --outliers 0.01 \
  > /dev/null
echo "scan file: 500000 points, $(stat -c %s "$WORK/ball.ply") bytes; one core (cpu $CPU)"
# Wall time and CPU time (user + sys) of each run: on a shared, loaded machine the wall time
# includes waiting for the core; the CPU time is what the process itself costs.
times=()
cpus=()
TIMEFORMAT='%3R %3U %3S'
for i in $(seq "$RUNS"); do
  read -r wall user sys < <({ time taskset -c "$CPU" "$INKCELL" plan "$WORK/ball.ply" \
    --out "$WORK/plan.json" --quiet >/dev/null; } 2>&1)
  times+=("$(awk -v w="$wall" 'BEGIN { printf "%d", w * 1e6 }')")
  cpus+=("$(awk -v u="$user" -v s="$sys" 'BEGIN { printf "%.0f", (u + s) * 1000 }')")
done
median_us=$(printf '%s\n' "${times[@]}" | sort -n | sed -n "$(( (RUNS + 1) / 2 ))p")
cpu_min=$(printf '%s\n' "${cpus[@]}" | sort -n | head -1)
cpu_median=$(printf '%s\n' "${cpus[@]}" | sort -n | sed -n "$(( (RUNS + 1) / 2 ))p")
echo "inkcell plan, whole process CPU time (user + sys): min $cpu_min ms, median $cpu_median ms"
python3 - "$WORK/plan.json" "$median_us" <<'PY' 2>/dev/null || true
import json, sys
j = json.load(open(sys.argv[1]))
t, s = j["timings_ms"], j["scan"]["timings_ms"]
print(f"inkcell plan, whole process wall time (median of runs): {int(sys.argv[2]) / 1000:.1f} ms")
print(f"  read {t['read']:.1f} ms | scan {s['total']:.1f} ms (voxel {s['voxel']:.1f}, outliers "
      f"{s['outliers']:.1f}, sphere {s['sphere']:.1f}, groove {s['groove']:.1f}, frame "
      f"{s['frame']:.1f}) | plan {t['plan_total']:.1f} ms (slice+points "
      f"{t['slice_and_path_points']:.1f}, topology {t['topology']:.1f}, spline {t['spline']:.1f},"
      f" order {t['order_and_transitions']:.1f})")
print(f"  peak RSS {j['peak_rss_mb']:.1f} MB; {len(j['curves'])} curves")
PY
[ -x "$BENCH" ] || { echo "no $BENCH (PCL not found at configure time)"; exit 0; }
pcl_line=$(taskset -c "$CPU" "$BENCH" --input "$WORK/ball.ply" --repeat 3 | grep '^total')
pcl_ms=$(echo "$pcl_line" | awk '{print $3}')
echo "stock-PCL scan steps alone on the same file: $pcl_ms ms"
awk -v p="$pcl_ms" -v u="$median_us" 'BEGIN { printf "ratio (PCL steps / whole inkcell plan): %.1fx\n", p / (u / 1000) }'
