# mmt images: a Debian 12 build stage, then a slim runtime stage with only the runtime
# libraries, the server as entrypoint (non-root) and the CLI.
#   buildah bud --isolation chroot --build-arg BASE=localhost/mmt-debian:12 -f deploy/Dockerfile -t mmt .
# deploy/build-image.sh makes the base with debootstrap, builds and smoke-tests the image.
ARG BASE=docker.io/library/debian:12

FROM ${BASE} AS build
COPY deploy/install-deps.sh /src/deploy/install-deps.sh
RUN /src/deploy/install-deps.sh
COPY . /src
RUN cmake -S /src -B /build -DCMAKE_BUILD_TYPE=Release -DMMT_BUILD_TESTS=OFF -DMMT_BUILD_BENCH=OFF \
 && cmake --build /build --parallel "$(nproc)" --target mmt mmt-server \
 && cmake --install /build --prefix /opt/mmt --strip

FROM ${BASE} AS runtime
RUN apt-get update -q \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends \
      ca-certificates libabsl20220623 libgrpc++1.51 libgrpc29 libprotobuf32 libspdlog1.10 libfmt9 \
      libinsighttoolkit5.2 libprometheus-cpp-core1.0 libprometheus-cpp-pull1.0 libzstd1 zlib1g libbz2-1.0 \
      libtet1.5 libcairo2 \
 && rm -rf /var/lib/apt/lists/* /var/cache/apt/archives/*.deb \
 && useradd --system --uid 10001 --home-dir /work --create-home --shell /usr/sbin/nologin mmt
COPY --from=build /opt/mmt/bin/mmt /opt/mmt/bin/mmt-server /usr/local/bin/
USER 10001
WORKDIR /work
# 50051: the gRPC service (mmt.v1.MeshService, grpc.health.v1.Health, reflection);
# 9464: Prometheus metrics at /metrics.
EXPOSE 50051 9464
ENTRYPOINT ["/usr/local/bin/mmt-server"]
CMD ["--listen", "0.0.0.0:50051", "--metrics", "0.0.0.0:9464"]
