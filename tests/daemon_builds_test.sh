#!/usr/bin/env bash
# No production daemon links a simulator (DESIGN.md §2), and the motion daemon says so: the
# production inkcell-motiond refuses --bus sim before it starts, in one line naming
# inkcell-motiond-sim, and each motion build's --help says which build it is.
#   bash tests/daemon_builds_test.sh INKCELL_MOTIOND INKCELL_MOTIOND_SIM OTHER_DAEMON...
set -uo pipefail
motiond=$1 motiond_sim=$2
shift 2
fail() { echo "FAIL: $*"; exit 1; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# The simulators' namespaces (sim/): none may be defined in a production daemon.
for daemon in "$motiond" "$@"; do
  symbols=$(nm -C --defined-only "$daemon" 2>/dev/null) || fail "nm cannot read $daemon"
  [[ -n $symbols ]] || fail "$daemon has no symbols to check (stripped?)"
  linked=$(grep -E 'inkcell::(sim|render|ecat_sim|cell)::' <<<"$symbols" | head -3)
  [[ -z $linked ]] || fail "$(basename "$daemon") links a simulator:"$'\n'"$linked"
done

"$motiond" --listen 127.0.0.1:0 --data-dir "$tmp/data" --plan-data "$tmp/plans" --bus sim \
  >"$tmp/out" 2>"$tmp/err" </dev/null
code=$?
[[ $code -ne 0 ]] || fail "inkcell-motiond --bus sim exited 0"
[[ $code -eq 1 ]] || fail "inkcell-motiond --bus sim exited $code, not 1"
[[ $(wc -l <"$tmp/err") -eq 1 ]] || fail "not one line on stderr: $(cat "$tmp/err")"
grep -q 'no slave simulator' "$tmp/err" || fail "stderr says nothing of the simulator: $(cat "$tmp/err")"
grep -q 'inkcell-motiond-sim' "$tmp/err" || fail "stderr names no inkcell-motiond-sim: $(cat "$tmp/err")"
grep -q 'raw:IFNAME' "$tmp/err" || fail "stderr names no raw:IFNAME: $(cat "$tmp/err")"
[[ ! -e $tmp/data ]] || fail "inkcell-motiond created its data dir before refusing --bus sim"
echo "inkcell-motiond --bus sim: exit $code, $(cat "$tmp/err")"

"$motiond" --help >"$tmp/help" 2>&1 || fail "inkcell-motiond --help failed"
grep -q 'production build' "$tmp/help" || fail "inkcell-motiond --help does not say it is the production build"
"$motiond_sim" --help >"$tmp/help_sim" 2>&1 || fail "inkcell-motiond-sim --help failed"
grep -q 'This is inkcell-motiond-sim' "$tmp/help_sim" ||
  fail "inkcell-motiond-sim --help does not say which build it is"
echo "daemon builds: no simulator in the production daemons; each motion build says which it is"
