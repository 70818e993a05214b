#!/usr/bin/env bash
# The main job on the built-in default scene: sets up and builds, synthesizes the scene with
# exact ground truth, describes it, fuses it into a TSDF mesh, scores the mesh against the
# ground-truth surface, writes integrated depth maps under the three depth protocols, renders
# the view through the tablet for an eye 15 and 20 cm away, and ends with a self-contained report. Outputs go to out/default (OUT_DIR overrides).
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
# The view through the tablet (eye 15 and 20 cm in front of the screen centre) at the thesis's
# 320x180: virtual colour and depth per colour frame, the pipeline's stages, timings.
for cm in 15 20; do
  $vantage dibr "$out/scene" --out "$out/dibr_$cm" --eye "0,0,0.$cm" --size 320x180 \
    --save-stages --overwrite --quiet
done
# One self-contained HTML page of everything above (tables, figures, plots, machine context).
$vantage report "$out"
echo "outputs in $out: scene/ (TUM-format sequence, GT depth, GT mesh), info.json,"
echo "  reconstruction/ (mesh.ply, tsdf.vdb, summary.json), mesh_eval.json,"
echo "  depth/{single,integrated,carved}/ (depth PNGs, index.txt, summary.json),"
echo "  dibr_15/, dibr_20/ (virtual views: color/, depth/, stages/, summary.json)"
echo "  report.html"
