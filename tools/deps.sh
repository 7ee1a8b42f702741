#!/usr/bin/env bash
# Installs the Debian 12 packages inkcell needs to build, test and run. Idempotent: packages that
# are already installed are not touched, and apt is only called when something is missing.
# Used by the README commands, .ci/run and the Dockerfiles.
#   tools/deps.sh            build + test + run dependencies (libfcl-dev: the motion stage's
#                            collision checking; python3: the benchmark scripts;
#                            clang-16 + libclang-rt-16-dev: the libFuzzer build of tools/fuzz.sh;
#                            postgresql-15: the server the PostgreSQL job store's tests start;
#                            podman, runc, mmdebstrap, docker-compose, netavark, aardvark-dns,
#                            iptables: the container test, tests/container_test.sh;
#                            python3-prometheus-client: the metrics test's independent parser;
#                            chromium: the operator page's browser test)
#   tools/deps.sh build      only what building the production targets needs (the image
#                            builder stage, docker/builder.Dockerfile)
#   tools/deps.sh train      everything above plus python3-torch (≈ 230 MB with libtorch) for
#                            tools/train, the inspection segmenter's training; no test needs it,
#                            so the test command does not install it
#   tools/deps.sh bench      everything above but python3-torch, plus python3-open3d for the
#                            Open3D column of tools/bench/scan_compare.sh; no test needs it
set -euo pipefail

build_packages=(
  build-essential cmake ninja-build pkg-config ccache git
  libeigen3-dev libabsl-dev nlohmann-json3-dev
  libpng-dev libjpeg-dev libtiff-dev zlib1g-dev libssl-dev liblzf-dev
  libopencv-dev
  libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler grpc-proto
  libsqlite3-dev libtinyxml2-dev
  libpq-dev libpqxx-dev
  libcap2-bin
  libcpp-httplib-dev
  libfcl-dev
)
packages=(
  "${build_packages[@]}"
  libgtest-dev libgmock-dev libbenchmark-dev
  libpcl-dev
  postgresql-15
  clang-16 libclang-rt-16-dev
  iproute2 tshark
  python3 python3-numpy python3-onnx python3-grpcio python3-grpc-tools python3-prometheus-client
  chromium
  podman runc mmdebstrap docker-compose netavark aardvark-dns iptables
)
case "${1:-}" in
  "") ;;
  build) packages=("${build_packages[@]}") ;;
  train) packages+=(python3-torch) ;;
  bench) packages+=(python3-open3d) ;;
  *) echo "usage: $0 [build|train|bench]" >&2; exit 2 ;;
esac

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "deps: all ${#packages[@]} packages present"
  exit 0
fi

echo "deps: installing ${missing[*]}"
if [ "$(id -u)" -ne 0 ]; then
  SUDO=sudo
else
  SUDO=
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
echo "deps: done"
