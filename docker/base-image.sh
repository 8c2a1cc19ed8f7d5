#!/usr/bin/env bash
# Build a local Debian bookworm base image with Python 3 (debootstrap + docker import), for
# machines that cannot pull from a registry. Skips the work when the image already exists.
#
# usage: docker/base-image.sh [IMAGE]     (default jde-nav-base:bookworm; env JDE_BASE_IMAGE)
# Needs root, debootstrap and a running Docker engine; reaches only the Debian mirror that
# apt is configured with (env JDE_DEBIAN_MIRROR overrides it).
set -euo pipefail

image="${1:-${JDE_BASE_IMAGE:-jde-nav-base:bookworm}}"
mirror="${JDE_DEBIAN_MIRROR:-http://deb.debian.org/debian}"

if docker image inspect "$image" >/dev/null 2>&1; then
    echo "base image $image exists: skipping debootstrap"
    exit 0
fi
command -v debootstrap >/dev/null || { echo "base-image.sh: debootstrap is missing" >&2; exit 2; }

rootfs="$(mktemp -d /var/tmp/jde-rootfs.XXXXXX)"
trap 'rm -rf "$rootfs"' EXIT
start=$SECONDS
debootstrap --variant=minbase --include=python3,python3-venv,python3-pip,ca-certificates \
    bookworm "$rootfs" "$mirror" >"$rootfs.log" 2>&1 || {
    tail -20 "$rootfs.log" >&2; rm -f "$rootfs.log"; exit 1; }
rm -f "$rootfs.log"
# apt caches and lists are not needed in an image that never installs packages.
rm -rf "$rootfs"/var/cache/apt/archives/*.deb "$rootfs"/var/lib/apt/lists/*
tar -C "$rootfs" -c . | docker import --change 'CMD ["/bin/bash"]' - "$image" >/dev/null
echo "base image $image built in $((SECONDS - start)) s"
