#!/usr/bin/env bash
# The test command: installs what the tests need (scripts/setup.sh) and runs every test of the
# workspace, optimised (see [profile.test] in Cargo.toml), the benchmark's smoke run included,
# after `cargo fmt --check` and `cargo clippy -D warnings`.
set -euo pipefail
cd "$(dirname "$0")/.."
# Mesa's Vulkan drivers (the wgpu backend looks for a GPU) complain without a runtime folder.
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"
bash scripts/setup.sh
# Style and lints first (the lints the project disagrees with are allowed in Cargo.toml).
cargo fmt --all --check
cargo clippy --workspace --all-targets --locked -- -D warnings
# colmap was just installed: its end-to-end test must run, not skip.
export GLASSGRASP_REQUIRE_COLMAP=1
# So was lavapipe: the wgpu backend's tests must find a Vulkan adapter, not skip.
export GLASSGRASP_REQUIRE_GPU=1
cargo test --workspace --locked "$@"
