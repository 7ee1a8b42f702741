# One cell on one host: the five services (DESIGN.md §1) from the images of docker/Dockerfile
# (tools/images.sh builds them). The same file runs under Docker Compose and under podman's
# Docker-compatible socket (tests/container_test.sh brings a cell up with it on every test run).
#
#   INKCELL_SECRETS=/etc/inkcell/cell-1 docker compose -f deploy/compose.yaml up -d
#
# Secrets, the layout the Kubernetes base mounts (deploy/k8s/base): $INKCELL_SECRETS (default
# ./secrets beside this file) is mounted read-only at /secrets and holds
#   tls/ca.pem                  the plant CA: verifies servers and (mutual TLS) clients
#   tls/server.pem, server.key  the cell's server certificate; subjectAltName: scan, planning,
#                               motion, inspection, job, localhost, 127.0.0.1 (the health probes
#                               and the job service's calls over the host's loopback)
#   tls/client.pem, client.key  the cell's client certificate (the job service's calls to its
#                               peers, the health probes)
#   tokens/tokens.txt           'ROLE TOKEN [NAME]' per line (roles mes/operator/admin/plant; tokens
#                               32-4096 printable characters)
#   tokens/peer.token           the token the job service sends to its peers (an operator's)
# readable by uid 10001, the images' user inkcell: chown -R 10001:10001 and chmod -R go-rwx.
#
# Network: the motion service drives the EtherCAT NIC ($INKCELL_ETHERCAT_NIC, default eth1)
# through a raw socket, so it runs in the host's network namespace with NET_RAW and SYS_NICE
# (its real-time cycle thread), the only service given any capability. The job service runs
# there too, so it reaches motion on the host's loopback without any gateway alias, and the
# scan, planning and inspection services, on the compose network, through their published
# ports. Ports: INKCELL_{SCAN,PLANNING,MOTION,INSPECTION,JOB}_PORT (default 7001-7005).
#
# Data: one volume at /data shared by the stage services (planning reads the scan service's
# results, motion the planning service's, inspection the camera's images); scans a client
# names by path go in /data/scan/files (the job service's --scan-root), the camera writes
# /data/camera/<ball_id>/{before,after}.png. The images' /data is owned by uid 10001, and so a
# new volume is. The SQLite job store is /data/jobs.db; a plant's PostgreSQL instead:
# --store=postgresql://... --cell=NAME (deploy/k8s/overlays).
# `docker compose run --rm cli --help`: the inkcell tool on the same volume (profile tools).
#
# Retention (common/retention.h): each daemon's janitor keeps its kinds within a few days and a
# byte budget, some 12 GB in all at ~21 MB a ball (scan and plan results, trajectory, 7 MB of
# feedback, 5 MB of images); feedback the longest (30 days, 4 GB), because it is what a
# complaint about a ball is answered from. Nothing modified within the last hour (lease_hours=1:
# a ball is through the cell in minutes) is removed, nor anything a running job has (held until
# it passes or is cancelled, however long it waits) or a REJECTED, FAILED or IN_DOUBT job has:
# the job service holds those (--hold-dirs, the same volume's directories), the last ones until
# an operator calls JobService.ReleaseArtifacts. The job service's janitor looks after the
# camera's images. Scans a client put in /data/scan/files are the client's and never removed.
#
# Logs: every daemon writes one JSON line per event to stderr and nothing else (no log files,
# common/rpc/log.h); what bounds them is the runtime that collects stderr: here the json-file
# driver keeps at most 5 files of 10 MB per container, under Kubernetes the kubelet's
# containerLogMaxSize/containerLogMaxFiles (10Mi × 5 by default), under systemd journald's
# SystemMaxUse. tests/log_bounds_test.sh checks that every service here is bounded.
x-inkcell-service: &service
  restart: unless-stopped
  logging: &logging
    driver: json-file
    options: {max-size: 10m, max-file: "5"}
  cap_drop: [ALL]
  security_opt: [no-new-privileges:true]
  volumes:
    - data:/data
    - ${INKCELL_SECRETS:-./secrets}:/secrets:ro
services:
  scan:
    <<: *service
    image: inkcell-scand:${INKCELL_TAG:-latest}
    command: [--listen=0.0.0.0:7001, --data-dir=/data/scan, --file-root=/data/scan/files,
              "--retention=uploads:days=1,bytes=1G,lease_hours=1;scans:days=7,bytes=1G,lease_hours=1",
              --tls-cert=/secrets/tls/server.pem, --tls-key=/secrets/tls/server.key,
              --tls-ca=/secrets/tls/ca.pem, --tokens=/secrets/tokens/tokens.txt]
    ports: ["${INKCELL_SCAN_PORT:-7001}:7001"]
  planning:
    <<: *service
    image: inkcell-pland:${INKCELL_TAG:-latest}
    command: [--listen=0.0.0.0:7002, --data-dir=/data/planning, --scan-data=/data/scan,
              "--retention=plans:days=7,bytes=1G,lease_hours=1",
              --tls-cert=/secrets/tls/server.pem, --tls-key=/secrets/tls/server.key,
              --tls-ca=/secrets/tls/ca.pem, --tokens=/secrets/tokens/tokens.txt]
    ports: ["${INKCELL_PLANNING_PORT:-7002}:7002"]
  inspection:
    <<: *service
    image: inkcell-inspectd:${INKCELL_TAG:-latest}
    command: [--listen=0.0.0.0:7004, --file-root=/data/camera,
              --tls-cert=/secrets/tls/server.pem, --tls-key=/secrets/tls/server.key,
              --tls-ca=/secrets/tls/ca.pem, --tokens=/secrets/tokens/tokens.txt]
    ports: ["${INKCELL_INSPECTION_PORT:-7004}:7004"]
  motion:
    <<: *service
    image: inkcell-motiond:${INKCELL_TAG:-latest}
    network_mode: host
    cap_add: [NET_RAW, SYS_NICE]
    # no no-new-privileges: inkcell-motiond gets NET_RAW and SYS_NICE from its file
    # capabilities, which that flag would ignore.
    security_opt: []
    command: ["--listen=0.0.0.0:${INKCELL_MOTION_PORT:-7003}", --data-dir=/data/motion,
              --plan-data=/data/planning, "--bus=raw:${INKCELL_ETHERCAT_NIC:-eth1}",
              "--retention=trajectories:days=7,bytes=2G,lease_hours=1;executions:days=30,bytes=4G,lease_hours=1",
              --rt-priority=80,
              --tls-cert=/secrets/tls/server.pem, --tls-key=/secrets/tls/server.key,
              --tls-ca=/secrets/tls/ca.pem, --tokens=/secrets/tokens/tokens.txt]
    healthcheck:
      test: [CMD, /usr/local/bin/inkcell-health-probe, "--addr=127.0.0.1:${INKCELL_MOTION_PORT:-7003}",
             --service=inkcell.v1.MotionService]
      interval: 10s
      timeout: 5s
      retries: 3
  job:
    <<: *service
    image: inkcell-jobd:${INKCELL_TAG:-latest}
    network_mode: host
    depends_on: [scan, planning, motion, inspection]
    command: ["--listen=0.0.0.0:${INKCELL_JOB_PORT:-7005}", --store=/data/jobs.db,
              --camera-dir=/data/camera, --scan-root=/data/scan/files,
              "--retention=images:days=7,bytes=3G,lease_hours=1",
              "--hold-dirs=scans=/data/scan/scans,plans=/data/planning/plans,trajectories=/data/motion/trajectories,executions=/data/motion/executions,images=/data/camera",
              "--scan=127.0.0.1:${INKCELL_SCAN_PORT:-7001}",
              "--planning=127.0.0.1:${INKCELL_PLANNING_PORT:-7002}",
              "--motion=127.0.0.1:${INKCELL_MOTION_PORT:-7003}",
              "--inspection=127.0.0.1:${INKCELL_INSPECTION_PORT:-7004}",
              --tls-cert=/secrets/tls/server.pem, --tls-key=/secrets/tls/server.key,
              --tls-ca=/secrets/tls/ca.pem, --tokens=/secrets/tokens/tokens.txt,
              --peer-tls-ca=/secrets/tls/ca.pem, --peer-tls-cert=/secrets/tls/client.pem,
              --peer-tls-key=/secrets/tls/client.key, --peer-token-file=/secrets/tokens/peer.token]
    healthcheck:
      test: [CMD, /usr/local/bin/inkcell-health-probe, "--addr=127.0.0.1:${INKCELL_JOB_PORT:-7005}",
             --service=inkcell.v1.JobService]
      interval: 10s
      timeout: 5s
      retries: 3
  cli:
    image: inkcell-cli:${INKCELL_TAG:-latest}
    profiles: [tools]
    network_mode: none
    logging: *logging
    cap_drop: [ALL]
    security_opt: [no-new-privileges:true]
    volumes: [data:/data]
volumes:
  data: {}
