# syntax=docker/dockerfile:1
# inkcell's container images, one file: a builder stage shared by every image (the Debian
# packages installed once, every production target built once) and one small runtime stage per
# program. Build them with tools/images.sh, which runs the three steps:
#   1. docker build -f docker/Dockerfile --target builder -t inkcell-builder .   (context: repo)
#   2. docker run --rm -v "$PWD/out/images:/stage" inkcell-builder \
#        bash docker/stage-images.sh /build /stage            (a tree per image, libraries by ldd)
#   3. docker build -f docker/Dockerfile --target inkcell-scand -t inkcell-scand \
#        out/images/inkcell-scand      (and so on; context: that image's staged tree, so the
#                                       builder stage is not built again)
# A runtime image copies its tree in two layers: the libraries (with their ld.so.cache) first,
# the programs as the stage's last step. Everything before that changes only with the Debian
# packages, so a rebuild after a code change takes it from the layer cache (images with the same
# libraries, scand and pland, motiond and motiond-sim, share it) and copies only the programs'
# few MB. (COPY makes root-owned files whatever USER says, so its place changes no file.)
# The container test (tests/container_test.sh) runs step 3 on trees staged from the binaries the
# build just made, in seconds. podman: `--format docker` (OCI images drop HEALTHCHECK).
#
# Every runtime image: Debian 12 (RUNTIME_BASE), the program and inkcell-health-probe in
# /usr/local/bin, exactly the shared libraries they load in /usr/local/lib/inkcell (with a
# MANIFEST naming each one's Debian package and version; found through ld.so.cache, which
# the loader also reads for the motion service's capability-raised start, where it ignores
# LD_LIBRARY_PATH), user inkcell (uid/gid 10001) owning
# /data (the working directory, so a relative --data-dir lands there too), TLS and tokens read
# from /secrets/tls/{ca.pem,server.pem,server.key,client.pem,client.key} and
# /secrets/tokens/{tokens.txt,peer.token} (deploy/compose.yaml, deploy/k8s/), and a health
# check on grpc.health.v1. The default command serves TLS on 0.0.0.0; the daemons refuse
# insecure mode off loopback.
ARG BUILDER_BASE=debian:12
ARG RUNTIME_BASE=debian:12-slim

FROM ${BUILDER_BASE} AS builder
WORKDIR /src
COPY tools/deps.sh tools/deps.sh
RUN bash tools/deps.sh build && rm -rf /var/lib/apt/lists/*
COPY . .
RUN cmake -S . -B /build -G Ninja -DCMAKE_BUILD_TYPE=Release -DINKCELL_BUILD_TESTS=OFF \
      -DINKCELL_BUILD_BENCHMARKS=OFF \
 && cmake --build /build --target inkcell-scand inkcell-pland inkcell-motiond inkcell-inspectd \
      inkcell-jobd inkcell inkcell-health-probe

FROM ${RUNTIME_BASE} AS runtime
RUN groupadd --system --gid 10001 inkcell \
 && useradd --system --uid 10001 --gid inkcell --home-dir /data --no-create-home \
      --shell /usr/sbin/nologin inkcell \
 && install -d -o inkcell -g inkcell -m 0750 /data /data/scan /data/scan/files /data/planning \
      /data/motion /data/camera \
 && echo /usr/local/lib/inkcell >/etc/ld.so.conf.d/inkcell.conf
WORKDIR /data
LABEL org.opencontainers.image.vendor="inkcell" \
      org.opencontainers.image.source="docker/Dockerfile"

FROM runtime AS inkcell-scand
COPY usr/local/lib /usr/local/lib
RUN ["/sbin/ldconfig"]
# glibc's heap on transparent huge pages (common/allocator_tuning.h): big clouds and images.
ENV GLIBC_TUNABLES=glibc.malloc.hugetlb=1
USER 10001:10001
EXPOSE 7001
HEALTHCHECK --interval=10s --timeout=5s --start-period=30s --retries=3 \
  CMD ["/usr/local/bin/inkcell-health-probe", "--addr=127.0.0.1:7001", "--service=inkcell.v1.ScanService"]
ENTRYPOINT ["/usr/local/bin/inkcell-scand"]
CMD ["--listen=0.0.0.0:7001", "--data-dir=/data/scan", "--file-root=/data/scan/files", \
     "--tls-cert=/secrets/tls/server.pem", "--tls-key=/secrets/tls/server.key", \
     "--tls-ca=/secrets/tls/ca.pem", "--tokens=/secrets/tokens/tokens.txt"]
COPY usr/local/bin /usr/local/bin

FROM runtime AS inkcell-pland
COPY usr/local/lib /usr/local/lib
RUN ["/sbin/ldconfig"]
USER 10001:10001
EXPOSE 7002
HEALTHCHECK --interval=10s --timeout=5s --start-period=30s --retries=3 \
  CMD ["/usr/local/bin/inkcell-health-probe", "--addr=127.0.0.1:7002", "--service=inkcell.v1.PlanningService"]
ENTRYPOINT ["/usr/local/bin/inkcell-pland"]
CMD ["--listen=0.0.0.0:7002", "--data-dir=/data/planning", "--scan-data=/data/scan", \
     "--tls-cert=/secrets/tls/server.pem", "--tls-key=/secrets/tls/server.key", \
     "--tls-ca=/secrets/tls/ca.pem", "--tokens=/secrets/tokens/tokens.txt"]
COPY usr/local/bin /usr/local/bin

# The production motion service (no simulator linked). inkcell-motiond carries the file
# capabilities cap_net_raw (raw EtherCAT socket) and cap_sys_nice (--rt-priority): it starts
# only in a container given NET_RAW and SYS_NICE (compose cap_add, Kubernetes securityContext),
# and no other image has or needs them.
FROM runtime AS inkcell-motiond
COPY usr/local/lib /usr/local/lib
RUN ["/sbin/ldconfig"]
USER 10001:10001
LABEL io.inkcell.capabilities="NET_RAW,SYS_NICE"
EXPOSE 7003
HEALTHCHECK --interval=10s --timeout=5s --start-period=30s --retries=3 \
  CMD ["/usr/local/bin/inkcell-health-probe", "--addr=127.0.0.1:7003", "--service=inkcell.v1.MotionService"]
ENTRYPOINT ["/usr/local/bin/inkcell-motiond"]
CMD ["--listen=0.0.0.0:7003", "--data-dir=/data/motion", "--plan-data=/data/planning", \
     "--bus=raw:eth1", "--rt-priority=80", \
     "--tls-cert=/secrets/tls/server.pem", "--tls-key=/secrets/tls/server.key", \
     "--tls-ca=/secrets/tls/ca.pem", "--tokens=/secrets/tokens/tokens.txt"]
COPY usr/local/bin /usr/local/bin

# Tests only, never shipped: the motion service with the EtherCAT slave simulator inside
# (--bus sim, virtual time), staged by `stage-images.sh --with-sim`; no capabilities.
FROM runtime AS inkcell-motiond-sim
COPY usr/local/lib /usr/local/lib
RUN ["/sbin/ldconfig"]
USER 10001:10001
EXPOSE 7003
HEALTHCHECK --interval=10s --timeout=5s --start-period=30s --retries=3 \
  CMD ["/usr/local/bin/inkcell-health-probe", "--addr=127.0.0.1:7003", "--service=inkcell.v1.MotionService"]
ENTRYPOINT ["/usr/local/bin/inkcell-motiond-sim"]
CMD ["--listen=0.0.0.0:7003", "--data-dir=/data/motion", "--plan-data=/data/planning", \
     "--bus=sim", \
     "--tls-cert=/secrets/tls/server.pem", "--tls-key=/secrets/tls/server.key", \
     "--tls-ca=/secrets/tls/ca.pem", "--tokens=/secrets/tokens/tokens.txt"]
COPY usr/local/bin /usr/local/bin

FROM runtime AS inkcell-inspectd
COPY usr/local/lib /usr/local/lib
RUN ["/sbin/ldconfig"]
# glibc's heap on transparent huge pages (common/allocator_tuning.h): big clouds and images.
ENV GLIBC_TUNABLES=glibc.malloc.hugetlb=1
USER 10001:10001
EXPOSE 7004
HEALTHCHECK --interval=10s --timeout=5s --start-period=30s --retries=3 \
  CMD ["/usr/local/bin/inkcell-health-probe", "--addr=127.0.0.1:7004", "--service=inkcell.v1.InspectionService"]
ENTRYPOINT ["/usr/local/bin/inkcell-inspectd"]
CMD ["--listen=0.0.0.0:7004", "--file-root=/data/camera", \
     "--tls-cert=/secrets/tls/server.pem", "--tls-key=/secrets/tls/server.key", \
     "--tls-ca=/secrets/tls/ca.pem", "--tokens=/secrets/tokens/tokens.txt"]
COPY usr/local/bin /usr/local/bin

FROM runtime AS inkcell-jobd
COPY usr/local/lib /usr/local/lib
RUN ["/sbin/ldconfig"]
USER 10001:10001
EXPOSE 7005
HEALTHCHECK --interval=10s --timeout=5s --start-period=30s --retries=3 \
  CMD ["/usr/local/bin/inkcell-health-probe", "--addr=127.0.0.1:7005", "--service=inkcell.v1.JobService"]
ENTRYPOINT ["/usr/local/bin/inkcell-jobd"]
CMD ["--listen=0.0.0.0:7005", "--store=/data/jobs.db", "--camera-dir=/data/camera", \
     "--scan-root=/data/scan/files", "--scan=scan:7001", "--planning=planning:7002", \
     "--motion=motion:7003", "--inspection=inspection:7004", \
     "--tls-cert=/secrets/tls/server.pem", "--tls-key=/secrets/tls/server.key", \
     "--tls-ca=/secrets/tls/ca.pem", "--tokens=/secrets/tokens/tokens.txt", \
     "--peer-tls-ca=/secrets/tls/ca.pem", "--peer-tls-cert=/secrets/tls/client.pem", \
     "--peer-tls-key=/secrets/tls/client.key", "--peer-token-file=/secrets/tokens/peer.token"]
COPY usr/local/bin /usr/local/bin

# The inkcell command-line tool (every stage in one process; `inkcell --help`): the front end
# and its inkcell-COMMAND programs.
FROM runtime AS inkcell-cli
COPY usr/local/lib /usr/local/lib
RUN ["/sbin/ldconfig"]
# glibc's heap on transparent huge pages (common/allocator_tuning.h): big clouds and images.
ENV GLIBC_TUNABLES=glibc.malloc.hugetlb=1
USER 10001:10001
ENTRYPOINT ["/usr/local/bin/inkcell"]
CMD ["--help"]
COPY usr/local/bin /usr/local/bin
