# The inkcell command-line tool (stages in one process). Build from the repository root:
#   docker build -f docker/inkcell-cli.Dockerfile -t inkcell-cli .
FROM debian:12 AS build
WORKDIR /src
COPY . .
RUN bash tools/deps.sh \
 && cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DINKCELL_BUILD_TESTS=OFF \
      -DINKCELL_BUILD_BENCHMARKS=OFF \
 && cmake --build build --target inkcell

FROM debian:12-slim
RUN apt-get update -qq \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
      libabsl20220623 libpng16-16 libssl3 liblzf1 \
 && rm -rf /var/lib/apt/lists/*
COPY --from=build /src/build/tools/inkcell/inkcell /usr/local/bin/inkcell
ENTRYPOINT ["/usr/local/bin/inkcell"]
