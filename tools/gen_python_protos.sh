#!/usr/bin/env bash
# Generates the Python modules of the inkcell API (proto/inkcell/v1/*.proto) and of the gRPC
# health protocol into OUTDIR, with Debian's python3-grpc-tools (/usr/bin/python3, not a pyenv
# python that lacks the Debian packages).
#   tools/gen_python_protos.sh OUTDIR
#   PYTHONPATH=OUTDIR /usr/bin/python3 -c 'from inkcell.v1 import scan_pb2_grpc'
# Modules: inkcell/v1/{common,scan,planning,motion,inspection,job}_pb2(_grpc).py and
# grpc_health_v1/health_pb2(_grpc).py: grpc.health.v1 from the grpc-proto package, under its own
# top-level name so it never shadows the grpc package itself.
set -euo pipefail

if [ $# -ne 1 ]; then
  echo "usage: $0 OUTDIR" >&2
  exit 2
fi
out=$1
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
python=${INKCELL_PYTHON:-/usr/bin/python3}
mkdir -p "$out"

"$python" -m grpc_tools.protoc -I "$root/proto" \
  --python_out="$out" --grpc_python_out="$out" "$root"/proto/inkcell/v1/*.proto

health=/usr/share/grpc-proto/grpc/health/v1/health.proto
if [ -f "$health" ]; then
  tmp=$(mktemp -d)
  trap 'rm -rf "$tmp"' EXIT
  mkdir -p "$tmp/grpc_health_v1"
  cp "$health" "$tmp/grpc_health_v1/health.proto"
  "$python" -m grpc_tools.protoc -I "$tmp" \
    --python_out="$out" --grpc_python_out="$out" "$tmp/grpc_health_v1/health.proto"
fi

# Packages for Python 3's import system (protoc does not write __init__.py files).
for d in inkcell inkcell/v1 grpc_health_v1; do
  [ -d "$out/$d" ] && touch "$out/$d/__init__.py"
done
echo "python protos: $out"
