#!/usr/bin/env bash
# Lays out the tree of each runtime image, OUT_DIR/NAME (the build context of docker/Dockerfile's
# runtime stage NAME, which copies it to /), from
# a build directory: the program, the health probe, the shared libraries they load
# (docker/collect-libs.sh) and, for the motion service, the file capabilities it needs as a
# non-root user (cap_net_raw for the raw EtherCAT socket, cap_sys_nice for --rt-priority).
#   docker/stage-images.sh BUILD_DIR OUT_DIR [--with-sim]
# --with-sim also stages inkcell-motiond-sim (the motion service with the slave simulator
# inside), which the container test runs in place of the production motion service; it is never
# shipped. Used by tools/images.sh (inside the builder image) and tests/container_test.sh (on the
# binaries the build just made).
set -euo pipefail
build=$1 out=$2
with_sim=${3:-}
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
probe=$build/docker/health-probe/inkcell-health-probe

# image name, program (relative to the build directory), health probe (1 = with)
images=(
  "inkcell-scand services/scan/server/inkcell-scand 1"
  "inkcell-pland services/planning/server/inkcell-pland 1"
  "inkcell-motiond services/motion/server/inkcell-motiond 1"
  "inkcell-inspectd services/inspection/server/inkcell-inspectd 1"
  "inkcell-jobd services/job/server/inkcell-jobd 1"
  "inkcell-cli tools/inkcell/inkcell 0"
)
[ "$with_sim" = --with-sim ] && images+=("inkcell-motiond-sim sim/ecat/inkcell-motiond-sim 1")

# Emptied, not removed: in tools/images.sh OUT_DIR is a volume mounted into the builder.
mkdir -p "$out"
find "$out" -mindepth 1 -delete
for row in "${images[@]}"; do
  read -r name prog with_probe <<<"$row"
  [ -x "$build/$prog" ] || { echo "stage-images: $build/$prog is not built" >&2; exit 1; }
  progs=("$build/$prog")
  # The CLI's front end executes inkcell-COMMAND beside it (tools/inkcell/main.cc).
  [ "$name" = inkcell-cli ] && progs+=("$build"/tools/inkcell/inkcell-*)
  if [ "$with_probe" = 1 ]; then
    [ -x "$probe" ] || { echo "stage-images: $probe is not built" >&2; exit 1; }
    progs+=("$probe")
  fi
  bash "$here/collect-libs.sh" "$out/$name" "${progs[@]}"
done
# The production motion service opens a raw socket and may raise its cycle thread to
# SCHED_FIFO as user inkcell: file capabilities, granted only where the container's bounding set
# holds them (compose cap_add / Kubernetes securityContext add NET_RAW and SYS_NICE for motion
# alone; anywhere else the binary does not start).
setcap cap_net_raw,cap_sys_nice+ep "$out/inkcell-motiond/usr/local/bin/inkcell-motiond"
du -sh "$out"/* | sed 's|'"$out"'/||'
