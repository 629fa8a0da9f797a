#!/usr/bin/env bash
# The main job: the benchmark on its default config (bench/configs/default.toml) into out/default
# (or the folder given): every method on the default scene, executed in the twin, scored against
# the truth; results.json, report.md and report.html in the output folder. A rerun resumes from
# the finished stages.
set -euo pipefail
cd "$(dirname "$0")/.."
# Mesa's Vulkan drivers (the wgpu backend looks for a GPU) complain without a runtime folder.
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"
bash scripts/setup.sh
out="${1:-out/default}"
cargo run --release --locked -p bench -- bench run --config bench/configs/default.toml --out "$out"
