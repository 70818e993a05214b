#!/usr/bin/env bash
# The main job on the built-in default scene: sets up and builds, then `vantage demo` runs the
# whole pipeline in one process: synthesizes the scene with exact ground truth, describes it,
# fuses it into a TSDF mesh, scores the mesh against the ground-truth surface, writes integrated
# depth maps under the three depth protocols, renders the view through the tablet for an eye 15
# and 20 cm away and scores it against the exact eye view, and ends with a self-contained
# report. Its run-time-against-error sweeps run Open3D 0.16 on the same frames as the fusion
# peer, so the set-up installs libopen3d-dev and builds apps/bench/open3d_fusion_peer
# (VANTAGE_NO_OPEN3D=1 skips both; the sweep then runs vantage alone and the report says so).
# Outputs go to out/default (OUT_DIR overrides); a second run replaces them.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "${VANTAGE_NO_OPEN3D:-0}" != 1 ]; then
  bash scripts/install-open3d.sh
  export CMAKE_ARGS="${CMAKE_ARGS:-} -DVANTAGE_WITH_OPEN3D=ON"
fi
bash scripts/build.sh
out="${OUT_DIR:-out/default}"
./build/apps/vantage demo --out "$out" --overwrite
echo "outputs in $out: scene/ (TUM-format sequence, GT depth, GT mesh), info.json,"
echo "  reconstruction/ (mesh.ply, tsdf.vdb, summary.json), mesh_eval.json,"
echo "  depth/{single,integrated,carved}/ (depth PNGs, index.txt, summary.json),"
echo "  dibr_15/, dibr_20/ (virtual views: color/, depth/, stages/, summary.json, view_eval.json),"
echo "  heldout_{single,integrated,carved}/ (frame i rendered into frame i-2),"
echo "  tradeoffs/ (fusion, restoration and view-size sweeps with their peers),"
echo "  demo.json (stage times, headline numbers), report.html"
