#!/usr/bin/env bash
# Installs what both README commands need, idempotently:
#   - Debian's libsqlite3-dev and pkg-config (COLMAP database access from Rust);
#   - Debian's colmap (the COLMAP baseline; scripts/install-colmap.sh);
#   - MuJoCo 3.17.0 from its PyPI wheel (scripts/fetch-mujoco.sh), for the twin.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! dpkg -s libsqlite3-dev >/dev/null 2>&1 || ! command -v pkg-config >/dev/null 2>&1; then
    SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
    $SUDO apt-get update -q && $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends libsqlite3-dev pkg-config
fi
bash scripts/install-colmap.sh
bash scripts/fetch-mujoco.sh
