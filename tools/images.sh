#!/usr/bin/env bash
# The full image build from source (not part of the default test run: the builder installs the
# -dev packages and builds every production target, ~10 min on 2 cores): docker/Dockerfile's
# builder stage once, its staged trees (docker/stage-images.sh inside the builder), then the six
# runtime images, and their sizes.
#   bash tools/images.sh [--engine podman|docker] [--tag TAG] [--mmdebstrap-base]
# --engine: default podman when installed, else docker. --tag: default latest.
# --mmdebstrap-base: build on a Debian 12 base made here by docker/base-image.sh (machines that
# reach Debian's archive but no image registry, like this project's) instead of debian:12 /
# debian:12-slim from a registry; podman then builds with --pull=never.
# Images: inkcell-scand, inkcell-pland, inkcell-motiond, inkcell-inspectd, inkcell-jobd,
# inkcell-cli (TAG each); deploy/compose.yaml runs them (INKCELL_TAG=TAG).
set -euo pipefail
cd "$(dirname "$0")/.."
engine= tag=latest own_base=
while [ $# -gt 0 ]; do
  case $1 in
    --engine) engine=$2; shift 2 ;;
    --tag) tag=$2; shift 2 ;;
    --mmdebstrap-base) own_base=1; shift ;;
    *) echo "usage: $0 [--engine podman|docker] [--tag TAG] [--mmdebstrap-base]" >&2; exit 2 ;;
  esac
done
[ -n "$engine" ] || { command -v podman >/dev/null && engine=podman || engine=docker; }
images=(inkcell-scand inkcell-pland inkcell-motiond inkcell-inspectd inkcell-jobd inkcell-cli)
build_args=()
flags=()
if [ "$engine" = podman ]; then
  flags+=(--format docker)  # OCI images drop HEALTHCHECK
  if [ -z "${CONTAINERS_CONF:-}" ] && [ ! -f /etc/containers/containers.conf ]; then
    # As the container test runs podman on this kind of machine: runc, explicit ulimits.
    export CONTAINERS_CONF=${TMPDIR:-/tmp}/inkcell-images-containers.conf
    printf '[containers]\ndefault_ulimits = ["nofile=20000:20000", "nproc=32768:32768"]\n[engine]\nruntime = "runc"\n' \
      >"$CONTAINERS_CONF"
  fi
fi
if [ -n "$own_base" ]; then
  base=$(bash docker/base-image.sh "$engine")
  build_args+=(--build-arg "BUILDER_BASE=$base" --build-arg "RUNTIME_BASE=$base")
  [ "$engine" = podman ] && flags+=(--pull=never)
fi
t0=$(date +%s)
echo "images: builder stage (deps once, every target once)"
"$engine" build "${flags[@]}" "${build_args[@]}" -f docker/Dockerfile --target builder \
  -t "inkcell-builder:$tag" .
echo "images: builder done in $(( $(date +%s) - t0 )) s; staging the image trees"
stage=$PWD/out/images
rm -rf "$stage"
mkdir -p "$stage"
"$engine" run --rm -v "$stage:/stage" "inkcell-builder:$tag" bash /src/docker/stage-images.sh /build /stage
for i in "${images[@]}"; do
  "$engine" build "${flags[@]}" "${build_args[@]}" -f docker/Dockerfile --target "$i" \
    -t "$i:$tag" "$stage/$i" >/dev/null
done
echo "images: done in $(( $(date +%s) - t0 )) s"
for i in "${images[@]}"; do
  printf '  %-18s %s\n' "$i:$tag" "$("$engine" image inspect --format '{{.Size}}' "$i:$tag" |
    awk '{printf "%.0f MB", $1 / 1e6}')"
done
