#!/usr/bin/env bash
# Builds the runtime base image with no registry: a Debian bookworm minbase root file system
# made by debootstrap from the mirror apt already uses, imported with `docker import`.
# Usage: deploy/build-base.sh [TAG]   (default hexa-base:bookworm; skipped if the tag exists)
set -euo pipefail
tag="${1:-hexa-base:bookworm}"
if docker image inspect "$tag" >/dev/null 2>&1; then
    echo "build-base: $tag exists"
    exit 0
fi
if ! command -v debootstrap >/dev/null; then
    apt-get install -y -qq --no-install-recommends debootstrap >/dev/null 2>&1 \
        || { apt-get update -qq && apt-get install -y -qq --no-install-recommends debootstrap; }
fi
# The mirror apt uses (deb822 sources first, then the one-line format), else deb.debian.org.
mirror="$(sed -n 's/^URIs: *//p' /etc/apt/sources.list.d/debian.sources 2>/dev/null | grep -v security | head -n1 || true)"
if [ -z "$mirror" ]; then
    mirror="$(awk '$1 == "deb" && $2 !~ /security/ { print $2; exit }' /etc/apt/sources.list 2>/dev/null || true)"
fi
mirror="${mirror:-http://deb.debian.org/debian}"
root="$(mktemp -d /tmp/hexa-base.XXXXXX)"
trap 'rm -rf "$root"' EXIT
echo "build-base: debootstrap bookworm from $mirror"
debootstrap --variant=minbase bookworm "$root" "$mirror" >"$root.log" 2>&1 || {
    tail -n 30 "$root.log"
    exit 1
}
rm -f "$root.log"
# Leaner and reproducible: no apt lists or caches in the image.
rm -rf "$root"/var/lib/apt/lists/* "$root"/var/cache/apt/*.bin "$root"/var/cache/apt/archives/*.deb
tar -C "$root" -c . | docker import - "$tag" >/dev/null
echo "build-base: imported $tag"
