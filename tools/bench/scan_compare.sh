#!/usr/bin/env bash
# inkcell's scan stage, stock PCL and Open3D side by side on one 500 k-point scan, one core:
# step times (median of RUNS), the whole `inkcell scan` and `inkcell plan` processes, and
# Open3D's centre and radius error against the simulator's ground truth (inkcell-bench-scan
# --seed N prints inkcell's and PCL's).
#   bash tools/bench/scan_compare.sh [BUILD_DIR] [RUNS]
# Needs inkcell-bench-scan (PCL, -DINKCELL_BUILD_BENCHMARKS=ON) and Debian's python3-open3d
# (`bash tools/deps.sh bench` installs it; only this benchmark uses it); a column whose tool is
# missing says so.
set -euo pipefail
BUILD=${1:-build}
RUNS=${2:-5}
CLI="$BUILD/tools/inkcell/inkcell"
BENCH="$BUILD/tools/bench/inkcell-bench-scan"
HERE=$(cd "$(dirname "$0")" && pwd)
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
CPU=$(( $(nproc) - 1 ))
one() { taskset -c "$CPU" "$@"; }

"$CLI" simulate-scan --out "$WORK/ball" --seed 1 --logos 1 --noise 0.05 --outliers 0.01 >/dev/null
echo "scan file: 500000 points, $(stat -c %s "$WORK/ball.ply") bytes; one core (cpu $CPU), median of $RUNS"

# Whole processes: the median wall time of RUNS runs, ms.
whole() {
  local times=() s e
  for _ in $(seq "$RUNS"); do
    s=$(date +%s%N); one "$@" >/dev/null; e=$(date +%s%N)
    times+=($(( (e - s) / 1000 )))
  done
  printf '%s\n' "${times[@]}" | sort -n | sed -n "$(( (RUNS + 1) / 2 ))p" | awk '{printf "%.1f", $1 / 1000}'
}
scan_ms=$(whole "$CLI" scan "$WORK/ball.ply" --out "$WORK/scan.json" --quiet)
plan_ms=$(whole "$CLI" plan "$WORK/ball.ply" --out "$WORK/plan.json" --quiet)

declare -A ours pcl o3d
if [ -x "$BENCH" ]; then
  one "$BENCH" --input "$WORK/ball.ply" --repeat "$RUNS" >"$WORK/pcl.txt"
  while IFS= read -r line; do
    for step in "voxel grid 1.5 mm" "outlier removal" "sphere fit" "groove points + clusters" total; do
      if [[ $line == "$step "* ]]; then
        read -r a b <<<"${line#"$step"}"
        ours[$step]=$a pcl[$step]=$b
      fi
    done
  done <"$WORK/pcl.txt"
else
  echo "(no $BENCH: configure with -DINKCELL_BUILD_BENCHMARKS=ON and PCL installed)"
fi
if one /usr/bin/python3 "$HERE/open3d_scan.py" "$WORK/ball.ply" --repeat "$RUNS" \
     --truth "$WORK/ball.truth.json" >"$WORK/o3d.txt" 2>"$WORK/o3d.err"; then
  while IFS=$'\t' read -r k v; do o3d[$k]=$v; done <"$WORK/o3d.txt"
else
  echo "(Open3D: $(head -1 "$WORK/o3d.err"))"
fi
printf '%-28s %12s %12s %12s\n' step "inkcell ms" "PCL ms" "Open3D ms"
for step in "voxel grid 1.5 mm" "outlier removal" "sphere fit" "groove points + clusters" total; do
  printf '%-28s %12s %12s %12s\n' "$step" "${ours[$step]:--}" "${pcl[$step]:--}" "${o3d[$step]:--}"
done
printf '%-28s %12s\n' "whole 'inkcell scan'" "$scan_ms"
printf '%-28s %12s\n' "whole 'inkcell plan'" "$plan_ms"
[ -n "${o3d[centre error]:-}" ] && echo "Open3D centre error ${o3d[centre error]} mm, radius error ${o3d[radius error]} mm"
awk -v p="${pcl[total]:-0}" -v o="${o3d[total]:-0}" -v w="$plan_ms" 'BEGIN {
  if (p > 0) printf "PCL steps / whole inkcell plan: %.1fx\n", p / w
  if (o > 0) printf "Open3D steps / whole inkcell plan: %.1fx\n", o / w }'
