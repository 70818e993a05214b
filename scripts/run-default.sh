#!/usr/bin/env bash
# The main job on the built-in default scene: sets up and builds, synthesizes the scene with
# exact ground truth into out/default/scene, and describes it with `vantage info`.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
out="${OUT_DIR:-out/default}"
mkdir -p "$out"
./build/apps/vantage synth --out "$out/scene" --overwrite
./build/apps/vantage info "$out/scene" --json "$out/info.json"
echo "outputs in $out: scene/ (TUM-format sequence, GT depth, GT mesh), info.json"
