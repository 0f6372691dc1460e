#!/usr/bin/env bash
# Builds the hexa runtime image with no registry: the base from debootstrap (build-base.sh),
# then deploy/Dockerfile's runtime stage over it, fed with the release binary cargo built.
# Skips the build when the image already carries the same binary and configuration hash.
# Usage: deploy/build-image.sh [TAG]   (default hexa:local; needs target/release/hexa)
set -euo pipefail
cd "$(dirname "$0")/.."
tag="${1:-hexa:local}"
base="hexa-base:bookworm"
bin="target/release/hexa"
[ -x "$bin" ] || { echo "build-image: $bin missing: run cargo build --release first" >&2; exit 1; }
hash="$( { sha256sum "$bin"; find deploy/Dockerfile deploy/scenarios deploy/models deploy/services \
    deploy/zenoh deploy/bridge -type f -print0 | sort -z | xargs -0 sha256sum; } | sha256sum | cut -c1-16)"
have="$(docker image inspect --format '{{ index .Config.Labels "hexa.hash" }}' "$tag" 2>/dev/null || true)"
if [ "$have" = "$hash" ]; then
    echo "build-image: $tag is up to date ($hash)"
    exit 0
fi
deploy/build-base.sh "$base"
ctx="$(mktemp -d /tmp/hexa-image.XXXXXX)"
trap 'rm -rf "$ctx"' EXIT
mkdir -p "$ctx/target/release"
# Debug info makes the binary ~8x larger and is of no use in the image.
strip --strip-debug -o "$ctx/target/release/hexa" "$bin"
mkdir -p "$ctx/deploy"
cp -r deploy/Dockerfile deploy/scenarios deploy/models deploy/services deploy/zenoh deploy/bridge "$ctx/deploy/"
DOCKER_BUILDKIT=0 docker build --quiet -f "$ctx/deploy/Dockerfile" \
    --build-arg BUILDER="$base" --build-arg BASE="$base" \
    --label "hexa.hash=$hash" -t "$tag" "$ctx" >/dev/null
# The builder stage's image and the previous runtime image are now untagged: drop them (only
# ours, by label).
docker image prune -f --filter label=hexa.stage=builder >/dev/null
docker image prune -f --filter label=hexa.hash >/dev/null
echo "build-image: built $tag ($hash)"
