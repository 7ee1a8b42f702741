#!/usr/bin/env bash
# The cell in containers: runtime images (docker/Dockerfile's runtime stages) built from the
# binaries this build just made, brought up with deploy/compose.yaml through podman's
# Docker-compatible socket (docker-compose 1.29, the motion service as inkcell-motiond-sim on the
# simulated bus: tests/container/compose.sim.yaml), TLS certificates and tokens made here, and one
# ball taken from CreateJob to PASSED through the containers (the test plays the MES client and
# the camera: `inkcell render` in the CLI image from the execution's feedback, at 648 x 486, as
# the e2e tests' protocol balls: this test judges the containers, not the images). Then `down -v`
# must leave no container, volume or network of the project behind. The images' library layers
# stay, tagged localhost/inkcell-ctest-libs:NAME, for the next run's layer cache.
#   bash tests/container_test.sh SOURCE_DIR BUILD_DIR
# Exit 77 (ctest: skipped) where podman, docker-compose, mmdebstrap, openssl or python3-grpcio
# is missing or the test does not run as root, saying which. The base image
# (docker/base-image.sh, mmdebstrap: 1-3 min) is made once and found by its content tag after.
# podman runs here with runc and the ulimits of a containers.conf of the test's own
# (CONTAINERS_CONF): crun cannot set rlimits or use this machine's hybrid cgroups.
set -uo pipefail
src=$(cd "$1" && pwd) build=$(cd "$2" && pwd)
skip() { echo "SKIP: $*"; exit 77; }
fail() { echo "FAIL: $*"; exit 1; }

[ "$(id -u)" -eq 0 ] || skip "needs root (podman's root storage, file capabilities on the motion image)"
for tool in podman docker-compose openssl; do
  command -v "$tool" >/dev/null || skip "$tool is not installed (tools/deps.sh installs podman, docker-compose, mmdebstrap)"
done
/usr/bin/python3 -c 'import grpc, grpc_tools' 2>/dev/null || skip "python3-grpcio / python3-grpc-tools missing"

tmp=$(mktemp -d /tmp/inkcell-ctest.XXXXXX)
chmod 755 "$tmp"
export CONTAINERS_CONF=$tmp/containers.conf
cat >"$CONTAINERS_CONF" <<'CONF'
[containers]
default_ulimits = ["nofile=20000:20000", "nproc=32768:32768"]
log_driver = "k8s-file"
[engine]
runtime = "runc"
CONF
project=inkcellct$$
tag=ctest-$$
images=(inkcell-scand inkcell-pland inkcell-motiond inkcell-motiond-sim inkcell-inspectd inkcell-jobd inkcell-cli)
compose=(docker-compose -p "$project" -f "$src/deploy/compose.yaml" -f "$src/tests/container/compose.sim.yaml")
service_pid=

elapsed() { awk -v a="$1" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f", b - a }'; }
# CPU seconds (user + system) of this shell and the children it has waited for (podman, the
# clients), for the phase summary; not the containers' (conmon is no child of ours) nor the podman
# service's until it ends (compose's work shows there: in the last phase). `times` runs in this
# shell itself: a command substitution would be a fresh process that has used none.
cpu_now() {
  times >"$tmp/times"
  cpu=$(tr 'ms' '  ' <"$tmp/times" | awk '{ s += $1 * 60 + $2 + $3 * 60 + $4 } END { printf "%.1f", s }')
}
t_start=$(date +%s.%N)
t_phase=$t_start
cpu_now
c_phase=$cpu
phase_name=
summary=()
phase() {  # phase NAME: closes the phase before (its time goes in the summary), opens NAME
  local now took cpu
  now=$(date +%s.%N)
  cpu_now
  if [ -n "$phase_name" ]; then
    took=$(elapsed "$t_phase")
    summary+=("$phase_name ${took} s (cpu $(awk -v a="$c_phase" -v b="$cpu" 'BEGIN { printf "%.1f", b - a }'))")
    echo "    ... ${took} s"
  fi
  [ -n "${1:-}" ] && printf '[%6s s] %s\n' "$(elapsed "$t_start")" "$1"
  phase_name=${2:-${1:-}}
  t_phase=$now
  c_phase=$cpu
}

cleanup() {
  if [ -n "$service_pid" ]; then
    "${compose[@]}" down -v --remove-orphans >/dev/null 2>&1
    kill "$service_pid" 2>/dev/null
    wait "$service_pid" 2>/dev/null
  fi
  # One call for all (each costs a second or more); the library layers stay (tagged above).
  local names=()
  for i in "${images[@]}"; do names+=("localhost/$i:$tag"); done
  podman rmi -f "${names[@]}" >/dev/null 2>&1
  rm -rf "$tmp"
}
trap cleanup EXIT

logs() {
  echo "--- compose ps / logs"
  "${compose[@]}" ps 2>&1 | tail -20
  "${compose[@]}" logs --no-color --tail=30 2>&1 | tail -150
}

phase "base image (docker/base-image.sh)" base
if ! base=$(bash "$src/docker/base-image.sh" podman); then
  command -v mmdebstrap >/dev/null || skip "mmdebstrap is not installed and no base image exists"
  fail "could not make the base image"
fi

phase "staging the image trees from $build" staging
bash "$src/docker/stage-images.sh" "$build" "$tmp/stage" --with-sim >"$tmp/stage.log" 2>&1 ||
  { cat "$tmp/stage.log"; fail "staging failed (are all targets built?)"; }
sed 's/^/  /' "$tmp/stage.log"

phase "runtime images (${images[*]}) on $base" images
# Two at a time (2 cores): each is a layer of its libraries (with ld.so.cache), its settings and,
# last, a layer of its programs (docker/Dockerfile). What comes before the programs is kept
# between runs (tagged localhost/inkcell-ctest-libs:NAME below), so after a code change only the
# programs are copied.
build_one() {
  podman build --pull=never --format docker --build-arg "RUNTIME_BASE=$base" \
    -f "$src/docker/Dockerfile" --target "$1" -t "localhost/$1:$tag" "$tmp/stage/$1" \
    >"$tmp/build-$1.log" 2>&1 || { cat "$tmp/build-$1.log"; echo "podman build --target $1 failed"; return 1; }
}
# The runtime stage (user, /data) first, once, so that the parallel builds find it cached; the
# images that share a library layer with an earlier one (pland with scand, motiond-sim with
# motiond) last, so that they find it cached too.
build_one inkcell-scand || fail "image build"
pids=()
for i in inkcell-motiond inkcell-inspectd inkcell-jobd inkcell-cli inkcell-pland inkcell-motiond-sim; do
  build_one "$i" &
  pids+=($!)
  if [ ${#pids[@]} -ge 2 ]; then wait "${pids[0]}" || fail "image build"; pids=("${pids[@]:1}"); fi
done
for p in "${pids[@]}"; do wait "$p" || fail "image build"; done
# Keeps each image's last step before its programs (from the build's log: the "--> ID" before
# the programs' COPY) for the next run; one that a new one replaced is removed once no name
# holds it.
for i in "${images[@]}"; do
  kept=$(awk '/^--> /{id=$NF} /STEP [0-9]+\/[0-9]+: COPY usr\/local\/bin /{print id; exit}' \
         "$tmp/build-$i.log")
  [ -n "$kept" ] || continue
  old=$(podman image inspect --format '{{.Id}}' "localhost/inkcell-ctest-libs:$i" 2>/dev/null)
  podman tag "$kept" "localhost/inkcell-ctest-libs:$i"
  if [ -n "$old" ] && [ "${old:0:${#kept}}" != "$kept" ]; then podman rmi "$old" >/dev/null 2>&1; fi
done
podman images --format '  {{.Repository}}:{{.Tag}} {{.Size}}' | grep ":$tag "

phase "image checks" image-checks
# The production motion image starts only with the EtherCAT capabilities; no other image has any.
# All at once: each podman run costs a second or more, mostly waiting.
podman run --rm "localhost/inkcell-motiond:$tag" --help >"$tmp/check-motiond-nocap" 2>&1 &
nocap=$!
podman run --rm --cap-drop ALL --cap-add NET_RAW,SYS_NICE "localhost/inkcell-motiond:$tag" --help \
  >"$tmp/check-motiond-caps" 2>&1 &
caps=$!
podman run --rm "localhost/inkcell-cli:$tag" --help >/dev/null 2>&1 &
cli_help=$!
pids=()
for i in inkcell-scand inkcell-pland inkcell-inspectd inkcell-jobd inkcell-motiond-sim; do
  podman run --rm --cap-drop ALL "localhost/$i:$tag" --help >/dev/null 2>&1 &
  pids+=($!)
done
wait "$nocap" && fail "inkcell-motiond started without NET_RAW/SYS_NICE"
echo "  inkcell-motiond without NET_RAW, SYS_NICE: refused ($(grep -o 'operation not permitted' "$tmp/check-motiond-nocap" | head -1))"
wait "$caps"
grep -q 'production build' "$tmp/check-motiond-caps" ||
  fail "inkcell-motiond --help with NET_RAW, SYS_NICE did not run: $(cat "$tmp/check-motiond-caps")"
echo "  inkcell-motiond with exactly NET_RAW, SYS_NICE: runs"
for p in "${pids[@]}"; do wait "$p" || fail "a daemon's --help failed with no capability"; done
echo "  scand, pland, inspectd, jobd, motiond-sim: run with no capability at all"
wait "$cli_help" || fail "the CLI image does not start"
for i in inkcell-scand inkcell-jobd; do
  hc=$(podman image inspect --format '{{json .Config.Healthcheck.Test}}' "localhost/$i:$tag")
  grep -q inkcell-health-probe <<<"$hc" || fail "$i has no health check: $hc"
done

phase "secrets (CA, server and client certificates, tokens)" secrets
sec=$tmp/secrets
mkdir -p "$sec/tls" "$sec/tokens"
(
  cd "$sec/tls" || exit 1
  openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:P-256 -nodes -days 2 -subj /CN=inkcell-test-ca \
    -keyout ca.key -out ca.pem
  san="DNS:scan,DNS:planning,DNS:motion,DNS:inspection,DNS:job,DNS:localhost,IP:127.0.0.1"
  for who in server client; do
    openssl req -newkey ec -pkeyopt ec_paramgen_curve:P-256 -nodes -subj "/CN=inkcell-$who" \
      -keyout "$who.key" -out "$who.csr"
    printf 'subjectAltName=%s\nextendedKeyUsage=serverAuth,clientAuth\n' "$san" >"$who.ext"
    openssl x509 -req -in "$who.csr" -CA ca.pem -CAkey ca.key -CAcreateserial -days 2 \
      -extfile "$who.ext" -out "$who.pem"
  done
  rm -f ./*.csr ./*.ext ca.key ca.srl
) >"$tmp/openssl.log" 2>&1 || { cat "$tmp/openssl.log"; fail "openssl"; }
mes=$(openssl rand -hex 24) operator=$(openssl rand -hex 24) admin=$(openssl rand -hex 24)
printf '# role token name\nmes %s mes-test\noperator %s peer\nadmin %s admin-test\n' \
  "$mes" "$operator" "$admin" >"$sec/tokens/tokens.txt"
echo "$operator" >"$sec/tokens/peer.token"
echo "$mes" >"$tmp/mes.token"
chown -R 10001:10001 "$sec"
chmod -R go-rwx "$sec"
chmod 755 "$sec"

phase "podman system service, compose up" up
ports=($(/usr/bin/python3 - <<'PY'
import socket
socks = [socket.socket() for _ in range(5)]
for s in socks: s.bind(("127.0.0.1", 0))
print(" ".join(str(s.getsockname()[1]) for s in socks))
PY
))
export INKCELL_TAG=$tag INKCELL_SECRETS=$sec INKCELL_SCAN_PORT=${ports[0]} \
  INKCELL_PLANNING_PORT=${ports[1]} INKCELL_MOTION_PORT=${ports[2]} \
  INKCELL_INSPECTION_PORT=${ports[3]} INKCELL_JOB_PORT=${ports[4]}
export DOCKER_HOST=unix://$tmp/podman.sock COMPOSE_INTERACTIVE_NO_CLI=1
podman system service --time=0 "$DOCKER_HOST" >"$tmp/podman-service.log" 2>&1 &
service_pid=$!
for _ in $(seq 100); do [ -S "$tmp/podman.sock" ] && break; sleep 0.1; done
[ -S "$tmp/podman.sock" ] || { cat "$tmp/podman-service.log"; fail "podman system service did not start"; }
echo "  ports: scan $INKCELL_SCAN_PORT planning $INKCELL_PLANNING_PORT motion $INKCELL_MOTION_PORT" \
  "inspection $INKCELL_INSPECTION_PORT job $INKCELL_JOB_PORT"
"${compose[@]}" up -d --no-build >"$tmp/up.log" 2>&1 || { cat "$tmp/up.log"; logs; fail "compose up"; }

phase "health (grpc.health.v1 through each container's health check)" health
for svc in scan planning motion inspection job; do
  id=$(podman ps -q --filter "label=com.docker.compose.project=$project" \
    --filter "label=com.docker.compose.service=$svc")
  [ -n "$id" ] || { logs; fail "no container for $svc"; }
  ok= t0=$(date +%s.%N) tries=0
  for _ in $(seq 120); do
    tries=$((tries + 1))
    if podman healthcheck run "$id" >/dev/null 2>&1; then ok=1; break; fi
    [ "$(podman inspect --format '{{.State.Running}}' "$id")" = true ] || break
    sleep 0.5
  done
  [ -n "$ok" ] || { logs; fail "$svc never became healthy"; }
  # Its user, and the capabilities it may hold: the bounding set of its process (bit 13
  # NET_RAW, bit 23 SYS_NICE). One exec: each costs a second or more on a busy machine.
  read -r user bnd < <(podman exec "$id" /bin/sh -c 'echo "$(id -u) $(awk "/^CapBnd/{print \$2}" /proc/1/status)"')
  bnd=$((16#$bnd))
  caps=
  (( bnd & (1 << 13) )) && caps+=" NET_RAW"
  (( bnd & (1 << 23) )) && caps+=" SYS_NICE"
  printf '  %-10s healthy after %4.1f s (%d probes)  uid %s  capability bounding set %#x%s\n' "$svc" \
    "$(elapsed "$t0")" "$tries" "$user" "$bnd" \
    "${caps:+ (}${caps# }${caps:+)}"
  [ "$user" = 10001 ] || fail "$svc runs as uid $user, not 10001"
  case $svc in
    motion) [ "$caps" = " NET_RAW SYS_NICE" ] || fail "motion lacks its capabilities" ;;
    *) [ -z "$caps" ] || fail "$svc has EtherCAT capabilities:$caps" ;;
  esac
done

phase "a ball: simulate-scan in the CLI image into the data volume" ball
services=$("${compose[@]}" config --services 2>&1)
grep -qx cli <<<"$services" || fail "compose.yaml has no cli service: $services"
# The CLI image on the cell's volume (plain podman run: docker-compose 1.29's `run` through the
# socket costs ~60 s here, waiting on the attach).
cli=(podman run --rm --network none -v "${project}_data:/data" "localhost/inkcell-cli:$tag")
"${cli[@]}" simulate-scan --out /data/scan/files/ball-1 --on-holder \
  --seed 2 >"$tmp/sim.log" 2>&1 || { cat "$tmp/sim.log"; fail "simulate-scan in the CLI image"; }
tail -1 "$tmp/sim.log" | sed 's/^/  /'

py=$tmp/py
bash "$src/tools/gen_python_protos.sh" "$py" >/dev/null 2>&1 || fail "tools/gen_python_protos.sh"
client=(env PYTHONPATH="$py" /usr/bin/python3 "$src/tests/container/job_client.py"
        --target "127.0.0.1:$INKCELL_JOB_PORT" --tls "$tmp/client-tls" --token-file "$tmp/mes.token")
mkdir -p "$tmp/client-tls"
cp "$sec/tls/ca.pem" "$sec/tls/client.pem" "$sec/tls/client.key" "$tmp/client-tls/"

phase "CreateJob over mutual TLS with an MES token; scan, plan, execute" scan-plan-execute
"${client[@]}" forbidden | sed 's/^/  /' || fail "a call without a token was not refused"
job=$("${client[@]}" create ball-1 ball-1.ply) || { logs; fail "CreateJob"; }
echo "  job $job"
"${client[@]}" wait "$job" executed --timeout-s 120 >"$tmp/wait1.log" 2>&1
rc=$?
sed '$d' "$tmp/wait1.log"
[ $rc -eq 0 ] || { tail -1 "$tmp/wait1.log"; logs; fail "the job did not reach EXECUTED"; }
feedback=$(tail -1 "$tmp/wait1.log" | /usr/bin/python3 -c 'import json,sys; print(json.load(sys.stdin)["feedback_csv_path"])')
echo "  feedback: $feedback"

phase "the camera: inkcell render in the CLI image from the execution's feedback" camera
podman run --rm --network none -v "${project}_data:/data" --entrypoint /bin/sh "localhost/inkcell-cli:$tag" -c "
  set -e; d=/data/camera/.render-ball-1; mkdir -p \$d /data/camera/ball-1
  inkcell render --out \$d/pair --truth /data/scan/files/ball-1.truth.json --feedback '$feedback' \
    --width 648 --height 486 >/dev/null
  mv \$d/pair.before.png /data/camera/ball-1/before.png
  mv \$d/pair.after.png /data/camera/ball-1/after.png
  rm -rf \$d" >"$tmp/render.log" 2>&1 || { cat "$tmp/render.log"; fail "render in the CLI image"; }

phase "inspection" inspection
"${client[@]}" wait "$job" passed --timeout-s 90 >"$tmp/wait2.log" 2>&1
rc=$?
sed '$d' "$tmp/wait2.log"
tail -1 "$tmp/wait2.log" | sed 's/^/  /'
[ $rc -eq 0 ] || { logs; fail "the job did not reach PASSED"; }

phase "compose down -v" down
"${compose[@]}" down -v --remove-orphans >"$tmp/down.log" 2>&1 || { cat "$tmp/down.log"; fail "compose down -v"; }
left=$(podman ps -a --filter "label=com.docker.compose.project=$project" --format '{{.Names}}')
[ -z "$left" ] || fail "containers left after down -v: $left"
left=$(podman volume ls --format '{{.Name}}' | grep "^${project}_" || true)
[ -z "$left" ] || fail "volumes left after down -v: $left"
left=$(podman network ls --format '{{.Name}}' | grep "^${project}_" || true)
[ -z "$left" ] || fail "networks left after down -v: $left"
echo "  no container, volume or network of $project left"
kill "$service_pid" 2>/dev/null
wait "$service_pid" 2>/dev/null
service_pid=
phase ""
echo "phase times: $(IFS=,; echo "${summary[*]}" | sed 's/,/, /g')"
echo "container test: one ball CreateJob -> PASSED through the containers in $(elapsed "$t_start") s"
