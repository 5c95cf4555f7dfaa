# tdbn server image. Build from the repository root:
#   docker build -t tdbn -f docker/Dockerfile .
#   docker run --rm --init -p 50051:50051 tdbn [more tdbn-server flags]
# Build stage: Debian's packages only. The default model is trained here, at build time.
FROM debian:bookworm AS build
RUN apt-get update -q \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends \
      g++ cmake ninja-build pkg-config \
      libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler \
      libeigen3-dev libabsl-dev libssl-dev \
 && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY . .
RUN cmake -S . -B /build -G Ninja -DCMAKE_BUILD_TYPE=Release \
      -DTDBN_BUILD_TESTS=OFF -DTDBN_BUILD_BENCH=OFF \
 && cmake --build /build --target tdbn-server tdbn-client tdbn-train -j"$(nproc)" \
 && cmake --install /build --prefix /opt/tdbn --component service \
 && mkdir -p /opt/tdbn/models \
 && /opt/tdbn/bin/tdbn-train --recipe models/default.recipe --out /opt/tdbn/models/default.tdbn

# Runtime stage: only the shared libraries the binaries link against.
FROM debian:bookworm-slim
RUN apt-get update -q \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends \
      libgrpc++1.51 libgrpc29 libprotobuf32 libabsl20220623 libre2-9 libc-ares2 libssl3 zlib1g \
 && rm -rf /var/lib/apt/lists/* \
 && useradd --system --uid 10001 --home-dir /opt/tdbn --shell /usr/sbin/nologin tdbn
COPY --from=build /opt/tdbn /opt/tdbn
# The server's user owns the models directory, so a model can be trained or copied into it from
# inside the container too; the binaries stay root's.
RUN chown tdbn:tdbn /opt/tdbn/models
USER tdbn
WORKDIR /opt/tdbn
EXPOSE 50051
# TDBN_HEALTH_PORT: the port the health check asks, for a server started with another --listen.
ENV TDBN_HEALTH_PORT=50051
HEALTHCHECK --interval=10s --timeout=6s --start-period=5s --retries=3 \
  CMD ["/bin/sh", "-c", "exec /opt/tdbn/bin/tdbn-client health --server=127.0.0.1:${TDBN_HEALTH_PORT} --timeout=5s"]
# The defaults are in the entry point, so that flags given after the image name add to them (a
# flag given twice takes its last value) instead of replacing them.
ENTRYPOINT ["/opt/tdbn/bin/tdbn-server", "--models=/opt/tdbn/models", "--listen=0.0.0.0:50051"]
CMD []
