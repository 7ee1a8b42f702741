# inkcell-motiond, the motion service (see DESIGN.md §1), the production build: no simulator is
# linked, the bus is --bus raw:IFNAME (inkcell-motiond-sim, for simulated cells, is not shipped).
# Build from the repository root:
#   docker build -f docker/inkcell-motiond.Dockerfile -t inkcell-motiond .
# The image listens on 0.0.0.0:7003 and therefore needs TLS (--tls-cert/--tls-key, see
# deploy/compose.yaml); insecure mode is refused off loopback.
FROM debian:12 AS build
WORKDIR /src
COPY . .
RUN bash tools/deps.sh \
 && cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DINKCELL_BUILD_TESTS=OFF \
      -DINKCELL_BUILD_BENCHMARKS=OFF \
 && cmake --build build --target inkcell-motiond \
 && bash docker/collect-libs.sh /out build/services/motion/server/inkcell-motiond

FROM debian:12-slim
COPY --from=build /out/bin/ /usr/local/bin/
COPY --from=build /out/lib/ /usr/local/lib/inkcell/
ENV LD_LIBRARY_PATH=/usr/local/lib/inkcell
RUN useradd --system --home /var/lib/inkcell --create-home inkcell
USER inkcell
EXPOSE 7003
HEALTHCHECK NONE
ENTRYPOINT ["/usr/local/bin/inkcell-motiond", "--listen", "0.0.0.0:7003"]
