# tdbn server image. Build from the repository root:
#   docker build -t tdbn -f docker/Dockerfile .
#   docker run --rm -p 50051:50051 tdbn
# Build stage: Debian's packages only. The default model is trained here, at build time.
FROM debian:bookworm AS build
RUN apt-get update -q \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends \
      g++ cmake ninja-build pkg-config \
      libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler \
      libeigen3-dev libabsl-dev \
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
USER tdbn
EXPOSE 50051
HEALTHCHECK --interval=10s --timeout=3s --start-period=5s --retries=3 \
  CMD ["/opt/tdbn/bin/tdbn-client", "health", "--server=127.0.0.1:50051"]
ENTRYPOINT ["/opt/tdbn/bin/tdbn-server"]
CMD ["--models=/opt/tdbn/models", "--listen=0.0.0.0:50051"]
