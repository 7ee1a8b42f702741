#!/usr/bin/env bash
# The operator page's browser test (hmi_browser_test.mjs) as a CTest entry: makes a test PKI
# with openssl, installs playwright-core from npm into the build tree (ignored, never committed;
# once), and runs the test against Debian's chromium. Skips (77) only when chromium is not
# installed and cannot be (tools/deps.sh installs it).
#   hmi_browser_test.sh SOURCE_DIR BUILD_DIR FIXTURE INKCELL-HMI OUT_DIR
set -euo pipefail
src=$1 build=$2 fixture=$3 hmi=$4 out=$5
if [ ! -x /usr/bin/chromium ]; then
  if [ "$(id -u)" -eq 0 ]; then
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends chromium \
      > /dev/null 2>&1 || true
  fi
  if [ ! -x /usr/bin/chromium ]; then
    echo "SKIP: /usr/bin/chromium is not installed and cannot be (apt-get install chromium)"
    exit 77
  fi
fi
command -v node > /dev/null || { echo "node is missing (nodejs)"; exit 1; }
node_dir=$build/tests/hmi-node
if [ ! -f "$node_dir/node_modules/playwright-core/package.json" ]; then
  mkdir -p "$node_dir"
  npm install --silent --no-audit --no-fund --prefix "$node_dir" playwright-core@1.66.0
fi
work=$(mktemp -d /tmp/inkcell-hmi-test.XXXXXX)
trap 'rm -rf "$work"' EXIT
pki=$work/pki
mkdir -p "$pki"
ec="-newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes"
(
  cd "$pki"
  openssl req -x509 $ec -keyout ca.key -out ca.pem -days 2 -subj /CN=inkcell-hmi-test-ca
  printf 'subjectAltName=DNS:localhost,IP:127.0.0.1\n' > server.ext
  openssl req $ec -keyout server.key -out server.csr -subj /CN=localhost
  openssl x509 -req -in server.csr -CA ca.pem -CAkey ca.key -CAcreateserial -days 2 \
    -extfile server.ext -out server.pem
) > "$work/openssl.log" 2>&1 || { cat "$work/openssl.log"; exit 1; }
rm -rf "$out"
cd "$node_dir"  # node resolves playwright-core from here
cp "$src/tests/hmi/hmi_browser_test.mjs" "$node_dir/"
if ! node "$node_dir/hmi_browser_test.mjs" "$fixture" "$work/cell" "$pki/ca.pem" \
    "$pki/server.pem" "$pki/server.key" "$hmi" "$out"; then
  echo "--- logs of the cell (tails) ---"
  for f in "$work"/cell/logs/*.log; do echo "== $f"; tail -n 15 "$f"; done
  exit 1
fi
