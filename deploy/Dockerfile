# The headless tvapf worker that runs sweep shards (deploy/k8s).
#
#   docker build -f deploy/Dockerfile -t tvapf-worker .     (from the repository root)
#
# Build arguments:
#   RUST_VERSION    the builder's toolchain (1.95; the workspace needs 1.85 or later)
#   CARGO_FEATURES  tvapf's features (--no-default-features: no MCAP recording,
#                   live view or HTML report); set it empty for the full binary
# The image: /usr/local/bin/tvapf (the ENTRYPOINT), the repository's scenarios/,
# sweeps/, vehicles/urdf/ and roads/data/ under /opt/tvapf/, user 10001.
# deploy/Dockerfile.dockerignore keeps target/ and out/ out of the context.

ARG RUST_VERSION=1.95

FROM rust:${RUST_VERSION}-bookworm AS build
ARG CARGO_FEATURES=--no-default-features
# tvapf's built-in defaults (the default scenario, the sedan's URDF) are
# paths under the build folder (CARGO_MANIFEST_DIR/..): building in
# /opt/tvapf makes them the runtime image's copies.
WORKDIR /opt/tvapf
# Every workspace member, as cargo reads the whole workspace.
COPY Cargo.toml Cargo.lock ./
COPY roads roads
COPY vehicles vehicles
COPY plant plant
COPY planner planner
COPY sim sim
COPY tests tests
# ${CARGO_FEATURES} unquoted: empty is no argument.
RUN --mount=type=cache,target=/usr/local/cargo/registry \
    --mount=type=cache,target=/opt/tvapf/target \
    cargo build --release --locked -p sim --bin tvapf ${CARGO_FEATURES} \
    && cp target/release/tvapf /usr/local/bin/tvapf

FROM debian:bookworm-slim
RUN groupadd --system --gid 10001 tvapf \
    && useradd --system --uid 10001 --gid 10001 --home-dir /opt/tvapf --no-create-home \
       --shell /usr/sbin/nologin tvapf
COPY --from=build /usr/local/bin/tvapf /usr/local/bin/tvapf
COPY scenarios /opt/tvapf/scenarios
COPY sweeps /opt/tvapf/sweeps
COPY vehicles/urdf /opt/tvapf/vehicles/urdf
COPY roads/data /opt/tvapf/roads/data
# /opt/tvapf/sim must exist for the built-in default paths
# (/opt/tvapf/sim/../scenarios/...) to resolve; /sweeps is where the
# Kubernetes Jobs mount the claim.
RUN mkdir -p /opt/tvapf/sim /sweeps \
    && chown tvapf:tvapf /sweeps \
    && /usr/local/bin/tvapf --help >/dev/null
USER 10001:10001
WORKDIR /opt/tvapf
ENTRYPOINT ["/usr/local/bin/tvapf"]
CMD ["--help"]
