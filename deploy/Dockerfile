# hexa: one image for every service; the command selects it (`plant-sim`, `controller`,
# `obstacle-gen`, `logger`, `bridge`, `bus router`, ...). Build from the repository root:
#
#   docker build -f deploy/Dockerfile -t hexa:local .
#
# Without a registry (this project's machines and CI), deploy/build-image.sh builds the same
# runtime stage from binaries cargo already built, over a Debian base made by debootstrap:
# it passes BUILDER and BASE below as local images, and a context holding only
# target/release/hexa and deploy/, so the builder stage's cargo step is skipped.
ARG BUILDER=rust:1-bookworm
ARG BASE=debian:bookworm-slim

# --- builder: the release binary ---------------------------------------------------------------
FROM ${BUILDER} AS builder
# Lets build-image.sh remove this stage's image once the runtime image is built.
LABEL hexa.stage=builder
WORKDIR /src
COPY . .
RUN if [ ! -x target/release/hexa ]; then \
        cargo build --release --locked -p hexa && strip --strip-debug target/release/hexa; \
    fi

# --- runtime: slim Debian, the binary, the shipped configuration ------------------------------
FROM ${BASE} AS runtime
# One unprivileged user for every service: iceoryx2 shared memory across containers needs the
# same uid in all of them (and the shared /dev/shm and /tmp/iceoryx2, see deploy/compose.yaml;
# a new volume at /tmp/iceoryx2 takes this directory's owner).
RUN useradd --uid 10001 --user-group --no-create-home --home-dir /var/lib/hexa hexa \
    && mkdir -p /var/lib/hexa /log /etc/hexa/certs /tmp/iceoryx2 \
    && chown hexa:hexa /var/lib/hexa /log /tmp/iceoryx2
COPY --from=builder /src/target/release/hexa /usr/local/bin/hexa
COPY --from=builder /src/deploy/scenarios /etc/hexa/scenarios
COPY --from=builder /src/deploy/models /etc/hexa/models
COPY --from=builder /src/deploy/services /etc/hexa/services
COPY --from=builder /src/deploy/zenoh /etc/hexa/zenoh
COPY --from=builder /src/deploy/bridge /etc/hexa/bridge
USER hexa
WORKDIR /var/lib/hexa
# iceoryx2 logs "No config file was loaded" otherwise.
ENV RUST_LOG=warn
ENTRYPOINT ["/usr/local/bin/hexa"]
CMD ["--help"]
