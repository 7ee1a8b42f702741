#!/usr/bin/env bash
# The Kubernetes manifests (deploy/k8s): `kubectl kustomize` renders the base and every overlay,
# and tests/k8s_manifests_check.py checks the rendered objects: kinds and apiVersions, required
# fields, selectors matching their pods, images, ports and probes, the Secrets' keys against the
# files the daemons are given, the motion pod's placement and capabilities (and no other pod's),
# the plant's cells on one PostgreSQL with distinct --cell names, and every flag a container is
# given against the --help of the binary its image runs (the binaries of this build).
#   bash tests/k8s_manifests_test.sh SOURCE_DIR BUILD_DIR
# Exit 77 (ctest: skipped) without kubectl (with kustomize) or python3-yaml, saying which.
set -uo pipefail
src=$(cd "$1" && pwd) build=$(cd "$2" && pwd)
command -v kubectl >/dev/null || { echo "SKIP: kubectl is not installed"; exit 77; }
kubectl kustomize --help >/dev/null 2>&1 || { echo "SKIP: this kubectl has no kustomize"; exit 77; }
/usr/bin/python3 -c 'import yaml' 2>/dev/null || { echo "SKIP: python3-yaml is missing"; exit 77; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

declare -A bins=(
  [inkcell-scand]=services/scan/server/inkcell-scand
  [inkcell-pland]=services/planning/server/inkcell-pland
  [inkcell-motiond]=services/motion/server/inkcell-motiond
  [inkcell-inspectd]=services/inspection/server/inkcell-inspectd
  [inkcell-jobd]=services/job/server/inkcell-jobd
  [inkcell-health-probe]=docker/health-probe/inkcell-health-probe
)
for name in "${!bins[@]}"; do
  "$build/${bins[$name]}" --help >"$tmp/$name.help" 2>&1 || { echo "FAIL: $name --help"; exit 1; }
done
renders=()
for dir in "$src"/deploy/k8s/base "$src"/deploy/k8s/overlays/*/; do
  dir=${dir%/}
  name=${dir#"$src"/deploy/k8s/}
  out=$tmp/${name//\//_}.yaml
  kubectl kustomize "$dir" >"$out" 2>"$tmp/err" || { cat "$tmp/err"; echo "FAIL: kubectl kustomize $name"; exit 1; }
  echo "rendered $name: $(grep -c '^kind:' "$out") objects"
  renders+=("$name=$out")
done
exec /usr/bin/python3 "$src/tests/k8s_manifests_check.py" --help-dir "$tmp" "${renders[@]}"
