#!/usr/bin/env bash
# The main job on the built-in default scene: sets up and builds, synthesizes the scene with
# exact ground truth, describes it, fuses it into a TSDF mesh, scores the mesh against the
# ground-truth surface, and writes integrated depth maps under the three depth protocols. Outputs go to out/default (OUT_DIR overrides).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/build.sh
out="${OUT_DIR:-out/default}"
vantage=./build/apps/vantage
mkdir -p "$out"
$vantage synth --out "$out/scene" --overwrite
$vantage info "$out/scene" --json "$out/info.json"
$vantage reconstruct "$out/scene" --out "$out/reconstruction" --overwrite
$vantage eval mesh "$out/reconstruction/mesh.ply" "$out/scene/mesh_gt.ply" --crop \
  --json "$out/mesh_eval.json"
# Depth aligned to the colour frames under the three protocols, scored against the exact depth.
$vantage depth "$out/scene" --protocol all --out "$out/depth" --overwrite
echo "outputs in $out: scene/ (TUM-format sequence, GT depth, GT mesh), info.json,"
echo "  reconstruction/ (mesh.ply, tsdf.vdb, summary.json), mesh_eval.json,"
echo "  depth/{single,integrated,carved}/ (depth PNGs, index.txt, summary.json)"
