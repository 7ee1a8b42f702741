# One cell: the five services on one host (see DESIGN.md §1). Build the images with the
# Dockerfiles in docker/, put the plant CA, a server certificate/key per service and the token
# file in ./secrets (mounted read-only), then `docker compose -f deploy/compose.yaml up -d`.
# The stage services share one data volume (the planning service reads the scan service's
# results, the motion service the planning service's). The motion service drives the EtherCAT
# NIC directly: host network, CAP_NET_RAW (+ CAP_SYS_NICE for its real-time cycle thread).
# Files named in requests are opened beneath each service's --file-root only: scans a client
# names by path go in /data/scan/files (the job service's --scan-root too), the camera's images
# and the overlays in /data/camera. Tokens in secrets/tokens.txt: 32-4096 characters each.
services:
  scan:
    image: inkcell-scand
    command: [--tls-cert=/secrets/server.pem, --tls-key=/secrets/server.key, --tls-ca=/secrets/ca.pem,
              --tokens=/secrets/tokens.txt, --data-dir=/data/scan, --file-root=/data/scan/files]
    volumes: [data:/data, ./secrets:/secrets:ro]
    ports: ["7001:7001"]
  planning:
    image: inkcell-pland
    command: [--tls-cert=/secrets/server.pem, --tls-key=/secrets/server.key, --tls-ca=/secrets/ca.pem,
              --tokens=/secrets/tokens.txt, --data-dir=/data/planning, --scan-data=/data/scan]
    volumes: [data:/data, ./secrets:/secrets:ro]
    ports: ["7002:7002"]
  motion:
    image: inkcell-motiond
    network_mode: host
    cap_add: [NET_RAW, SYS_NICE]
    command: [--tls-cert=/secrets/server.pem, --tls-key=/secrets/server.key, --tls-ca=/secrets/ca.pem,
              --tokens=/secrets/tokens.txt, --data-dir=/data/motion, --plan-data=/data/planning,
              --bus=raw:eth1, --rt-priority=80]
    volumes: [data:/data, ./secrets:/secrets:ro]
  inspection:
    image: inkcell-inspectd
    command: [--tls-cert=/secrets/server.pem, --tls-key=/secrets/server.key, --tls-ca=/secrets/ca.pem,
              --tokens=/secrets/tokens.txt, --file-root=/data/camera]
    volumes: [data:/data, ./secrets:/secrets:ro]
    ports: ["7004:7004"]
  job:
    image: inkcell-jobd
    command: [--tls-cert=/secrets/server.pem, --tls-key=/secrets/server.key, --tls-ca=/secrets/ca.pem,
              --tokens=/secrets/tokens.txt, --store=/data/jobs.db, --camera-dir=/data/camera,
              --scan-root=/data/scan/files,
              --scan=scan:7001, --planning=planning:7002, --motion=host.docker.internal:7003,
              --inspection=inspection:7004, --peer-tls-ca=/secrets/ca.pem,
              --peer-tls-cert=/secrets/client.pem, --peer-tls-key=/secrets/client.key,
              --peer-token-file=/secrets/operator.token]
    volumes: [data:/data, ./secrets:/secrets:ro]
    ports: ["7005:7005"]
    extra_hosts: ["host.docker.internal:host-gateway"]
volumes:
  data: {}
