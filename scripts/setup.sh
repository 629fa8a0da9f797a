#!/usr/bin/env bash
# Installs what both README commands need, idempotently:
#   - Debian's libsqlite3-dev and pkg-config (COLMAP database access from Rust);
#   - Debian's colmap (the COLMAP baseline; scripts/install-colmap.sh);
#   - Debian's mesa-vulkan-drivers and libvulkan1: lavapipe, a CPU Vulkan device, so that the
#     wgpu NeRF backend runs (and is tested) on a machine without a GPU;
#   - MuJoCo 3.17.0 from its PyPI wheel (scripts/fetch-mujoco.sh), for the twin.
set -euo pipefail
cd "$(dirname "$0")/.."
missing=()
for pkg in libsqlite3-dev pkg-config mesa-vulkan-drivers libvulkan1; do
    dpkg -s "$pkg" >/dev/null 2>&1 || missing+=("$pkg")
done
if [ "${#missing[@]}" -gt 0 ]; then
    SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
    $SUDO apt-get update -q && $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends "${missing[@]}"
fi
bash scripts/install-colmap.sh
bash scripts/fetch-mujoco.sh
