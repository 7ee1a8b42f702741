#!/usr/bin/env bash
# Link launcher (RULE_LAUNCH_LINK) for programs that use Abseil and no other library that does
# (the CLI's point-cloud commands): runs the link command it is given with every Abseil shared
# object replaced by its static archive from the same directory (libabsl-dev ships both), in one
# --start-group at the end. The program then maps 10 shared objects at start instead of ~48:
# about 8 ms less CPU per process (`inkcell plan --help`, one core). A library without an archive
# stays shared. Never use it for a program that also loads gRPC: it links the shared Abseil, and
# two copies of it in one process do not work (OpenCV, protobuf, FCL and the image libraries link
# no Abseil: `ldd` on Debian 12's).
#   set_target_properties(inkcell-plan PROPERTIES RULE_LAUNCH_LINK "bash .../link_absl_static.sh")
set -euo pipefail
args=()
archives=()
for a in "$@"; do
  case "$a" in
    */libabsl_*.so | */libabsl_*.so.*)
      archive="${a%%.so*}.a"
      if [ -f "$archive" ]; then
        archives+=("$archive")
        continue
      fi
      ;;
  esac
  args+=("$a")
done
if [ ${#archives[@]} -gt 0 ]; then
  args+=(-Wl,--start-group "${archives[@]}" -Wl,--end-group)
fi
exec "${args[@]}"
