#!/usr/bin/env bash
# Fusion benchmark: builds vantage with its Open3D 0.16 peer (apps/bench/open3d_fusion_peer,
# -DVANTAGE_WITH_OPEN3D=ON, installing libopen3d-dev when missing) in build-bench/ and runs
# `vantage bench fusion`, which fuses the built-in scene, 7-Scenes redkitchen (300 frames) and
# Replica office0 at 1 and 2 cm voxels (truncation 4 voxels) with vantage (plain and --carve) and
# Open3D ScalableTSDFVolume on the same frames, one child process per run, peers with
# OMP_WAIT_POLICY=passive, and writes out/bench/fusion/fusion.json and fusion.md.
#
# Usage: scripts/bench-fusion.sh [vantage bench fusion options...], e.g. --repeats 3 or
#        --peer-engine legacy --peer-engine tensor.
# Environment: BENCH_BUILD_DIR [build-bench]   BENCH_OUT [out/bench/fusion]
#              BENCH_SKIP_BUILD [0]: 1 reuses the existing build.
set -euo pipefail
cd "$(dirname "$0")/.."

build_dir="${BENCH_BUILD_DIR:-build-bench}"
out="${BENCH_OUT:-out/bench/fusion}"

# --- set-up -----------------------------------------------------------------------------------
if [ "${BENCH_SKIP_BUILD:-0}" != 1 ]; then
  bash scripts/install-deps.sh
  bash scripts/install-open3d.sh
  cmake -S . -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=Release -DVANTAGE_WITH_OPEN3D=ON \
    -DVANTAGE_BUILD_TESTS=OFF
  cmake --build "$build_dir" -j "$(nproc)"
fi

vantage="$build_dir/apps/vantage"
peer="$build_dir/apps/bench/open3d_fusion_peer"
if [ ! -x "$vantage" ]; then
  echo "bench-fusion: error: $vantage was not built" >&2
  exit 1
fi
if [ ! -x "$peer" ]; then
  echo "bench-fusion: error: $peer was not built: configure with -DVANTAGE_WITH_OPEN3D=ON" >&2
  exit 1
fi
load="$(cut -d' ' -f1-3 /proc/loadavg)"
if awk -v l="${load%% *}" 'BEGIN { exit !(l > 0.5) }'; then
  echo "bench-fusion: warning: load average $load: other work on this machine distorts the" \
       "timings (the table's ratios are between runs interleaved in one invocation)"
fi
exec "$vantage" bench fusion --peer "$peer" --out "$out" --overwrite "$@"
