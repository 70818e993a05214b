#!/usr/bin/env bash
# The experiments of the reference thesis's chapter 5 on real data as well as the built-in scene:
# `vantage demo` (depth protocols, views, held-out views, stage breakdown, run time against
# error) on
#   - the built-in scene at 640x480 (the main job, scripts/run-default.sh, is its 320x180 run);
#   - 7-Scenes redkitchen and SUN3D studyroom at 320x180 and 640x480;
#   - Replica office0 at 320x180 (it ships a ground-truth mesh: mesh score, fusion sweep).
# Each run writes OUT_DIR/<name>/report.html and demo.json; OUT_DIR/index.txt lists the headline
# line of each. Datasets are read from ../shared/datasets (VANTAGE_DATASETS overrides); a
# missing dataset is skipped with its name. About 8 minutes on 2 cores from a built tree.
set -euo pipefail
cd "$(dirname "$0")/.."
repo="$(pwd)"
datasets="${VANTAGE_DATASETS:-$repo/../shared/datasets}"
out="${OUT_DIR:-out/experiments}"
if [ "${VANTAGE_NO_OPEN3D:-0}" != 1 ]; then
  bash scripts/install-open3d.sh
  export CMAKE_ARGS="${CMAKE_ARGS:-} -DVANTAGE_WITH_OPEN3D=ON"
fi
bash scripts/build.sh
vantage="$repo/build/apps/vantage"
mkdir -p "$out"
index="$out/index.txt"
: > "$index"
failed=0

# run NAME DATASET_FOLDER_OR_EMPTY [demo options...]
run() {
  local name="$1" dataset="$2"
  shift 2
  local args=(demo --out "$out/$name" --overwrite "$@")
  if [ -n "$dataset" ]; then
    if [ ! -d "$datasets/$dataset" ]; then
      echo "skipped $name: no $datasets/$dataset" | tee -a "$index"
      return
    fi
    args+=(--dataset "$datasets/$dataset")
  fi
  echo "== $name: vantage ${args[*]}"
  if "$vantage" "${args[@]}" > "$out/$name.log" 2>&1; then
    echo "$name: $out/$name/report.html" >> "$index"
    grep -E '^(depth |frame i rendered|stages|total)' "$out/$name.log" | sed 's/^/  /' >> "$index"
  else
    echo "FAILED $name (log: $out/$name.log)" | tee -a "$index"
    failed=1
  fi
}

run builtin_640x480 "" --size 640x480
run redkitchen_320x180 7scenes_redkitchen --frames 60 --size 320x180
run redkitchen_640x480 7scenes_redkitchen --frames 60 --size 640x480
run studyroom_320x180 sun3d_studyroom --frames 30 --size 320x180
run studyroom_640x480 sun3d_studyroom --frames 30 --size 640x480
run replica_office0_320x180 replica_office0 --frames 30 --size 320x180
cat "$index"
exit "$failed"
