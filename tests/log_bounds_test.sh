#!/usr/bin/env bash
# Logs never fill the disk. The choice (common/rpc/log.h, deploy/compose.yaml): every daemon
# logs to stderr only, one JSON object per line, and the runtime that collects stderr bounds it
# (compose's json-file driver, the kubelet, journald). Checked here:
#   1. every service of deploy/compose.yaml (and the container test's override) has a json-file
#      logging driver with max-size and max-file set;
#   2. a daemon that starts, serves and stops writes its log lines to stderr, each a JSON object,
#      and creates no file anywhere but its data directory (no log file in its working
#      directory, its data directory or TMPDIR).
#   bash tests/log_bounds_test.sh SOURCE_DIR INKCELL_PLAND
# Exit 77 (ctest: skipped) without python3-yaml.
set -uo pipefail
src=$(cd "$1" && pwd) pland=$(realpath "$2")
fail() { echo "FAIL: $*"; exit 1; }
/usr/bin/python3 -c 'import yaml' 2>/dev/null || { echo "SKIP: python3-yaml is missing"; exit 77; }
tmp=$(mktemp -d)
trap 'kill "$pid" 2>/dev/null; rm -rf "$tmp"' EXIT

/usr/bin/python3 - "$src/deploy/compose.yaml" "$src/tests/container/compose.sim.yaml" <<'EOF' ||
import sys, yaml
base = yaml.safe_load(open(sys.argv[1]))
override = yaml.safe_load(open(sys.argv[2]))
bad = []
for name, svc in base["services"].items():
    merged = dict(svc, **override.get("services", {}).get(name, {}))
    log = merged.get("logging") or {}
    opts = log.get("options") or {}
    if log.get("driver") != "json-file" or not opts.get("max-size") or not opts.get("max-file"):
        bad.append(f"{name}: logging {log!r}")
    else:
        print(f"compose {name}: json-file, max-size {opts['max-size']}, max-file {opts['max-file']}")
if bad:
    print("unbounded logs:", *bad, sep="\n  ")
    sys.exit(1)
EOF
  fail "deploy/compose.yaml has a service whose logs are not bounded"

mkdir -p "$tmp/cwd" "$tmp/data" "$tmp/scan" "$tmp/tmpdir"
touch "$tmp/before"
(cd "$tmp/cwd" && TMPDIR="$tmp/tmpdir" exec "$pland" --listen 127.0.0.1:0 \
  --data-dir "$tmp/data" --scan-data "$tmp/scan" --log-format json >"$tmp/out" 2>"$tmp/err" </dev/null) &
pid=$!
for _ in $(seq 1 100); do
  grep -q 'listening on' "$tmp/out" 2>/dev/null && break
  sleep 0.1
done
grep -q 'listening on' "$tmp/out" || fail "inkcell-pland did not start: $(cat "$tmp/err")"
kill -TERM "$pid"
wait "$pid" || fail "inkcell-pland exited $? after SIGTERM"
pid=
lines=$(wc -l <"$tmp/err")
[[ $lines -ge 2 ]] || fail "expected log lines on stderr, got $lines: $(cat "$tmp/err")"
/usr/bin/python3 -c '
import json, sys
for n, line in enumerate(open(sys.argv[1]), 1):
    j = json.loads(line)
    assert "time" in j and "level" in j and "msg" in j, f"line {n}: {line}"
' "$tmp/err" || fail "a stderr line is not a JSON log object: $(cat "$tmp/err")"
# Files the daemon made outside its data directory's own layout.
made=$(find "$tmp/cwd" "$tmp/tmpdir" "$tmp/scan" -newer "$tmp/before" -type f)
[[ -z $made ]] || fail "inkcell-pland wrote files outside its data directory: $made"
logs=$(find "$tmp/data" -type f \( -name '*.log' -o -name '*log*' \))
[[ -z $logs ]] || fail "inkcell-pland wrote a log file: $logs"
echo "inkcell-pland: $lines JSON lines on stderr, no file outside $tmp/data, no log file"
