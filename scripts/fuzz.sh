#!/usr/bin/env bash
# libFuzzer runs of every reader and parser (tests/fuzz). Builds build-fuzz with clang
# (-fsanitize=fuzzer,address,undefined), builds seed corpora from ../shared/datasets (or
# $VANTAGE_DATASETS) into the build folder, runs each target for FUZZ_SECONDS (two at a time),
# and prints per target the executions and exec/s from libFuzzer's final statistics.
# A crashing, leaking, hanging or out-of-memory input is copied to
# tests/fuzz/regressions/<target>/, where the ordinary build's fuzz_replay test keeps it; the
# script then exits 1.
#
#   scripts/fuzz.sh [TARGET...]        (default: all targets)
#   FUZZ_SECONDS=60 FUZZ_JOBS=2 FUZZ_BUILD=build-fuzz FUZZ_NO_INSTALL=1
set -euo pipefail

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
datasets="${VANTAGE_DATASETS:-$repo/../shared/datasets}"
build="${FUZZ_BUILD:-$repo/build-fuzz}"
seconds="${FUZZ_SECONDS:-60}"
jobs="${FUZZ_JOBS:-2}"
(( jobs >= 1 && jobs <= 2 )) || { echo "FUZZ_JOBS must be 1 or 2" >&2; exit 2; }

all_targets=(tum_list tum_trajectory pose_matrix intrinsics_matrix camera_json redwood_log
             replica_traj depth_image color_image middlebury_disparity png_decode cli_config)
targets=("$@")
(( ${#targets[@]} )) || targets=("${all_targets[@]}")

# --- toolchain: Debian 12's clang ships libFuzzer in libclang-rt-<ver>-dev ------------------
have_libfuzzer() {
    command -v clang++ >/dev/null || return 1
    local tmp; tmp="$(mktemp -d)"
    echo 'extern "C" int LLVMFuzzerTestOneInput(const unsigned char*, unsigned long) { return 0; }' \
        > "$tmp/t.cpp"
    clang++ -fsanitize=fuzzer,address,undefined "$tmp/t.cpp" -o "$tmp/t" >/dev/null 2>&1
    local rc=$?; rm -rf "$tmp"; return $rc
}
if ! have_libfuzzer; then
    if [[ -n "${FUZZ_NO_INSTALL:-}" ]]; then
        echo "fuzz.sh: clang with libFuzzer is missing (apt-get install clang libclang-rt-dev)" >&2
        exit 2
    fi
    sudo_cmd=(); (( EUID == 0 )) || sudo_cmd=(sudo)
    "${sudo_cmd[@]}" apt-get update
    "${sudo_cmd[@]}" apt-get install -y --no-install-recommends clang libclang-rt-dev llvm
    have_libfuzzer || { echo "fuzz.sh: clang still cannot link libFuzzer" >&2; exit 2; }
fi

# --- build -------------------------------------------------------------------------------------
# ccache keys on paths relative to the clone, so every clone of the repository shares one cache.
# The build has -g, so ccache would also key on the build folder's absolute path (debug info
# records it); the fuzzers do not need it right, and clones elsewhere then share the cache.
export CCACHE_BASEDIR="${CCACHE_BASEDIR:-$repo}" CCACHE_NOHASHDIR="${CCACHE_NOHASHDIR:-1}"
# Debug + -O1: assertions (Eigen's, VANTAGE_DCHECK) stay on; -O1 keeps the fuzzers fast.
CC=clang CXX=clang++ cmake -S "$repo" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Debug \
    -DCMAKE_CXX_FLAGS_DEBUG="-O1 -g" -DVANTAGE_FUZZ=ON >/dev/null
build_targets=(fuzz_make_image_seeds)
for t in "${targets[@]}"; do build_targets+=("fuzz_$t"); done
cmake --build "$build" -j2 --target "${build_targets[@]}"

# --- seed corpora (in the build folder; never copied into the repository) ----------------------
corpus_root="$build/fuzz-corpus"
seed() {  # seed TARGET FILE...: copies text files, the first 200 lines of each
    local dir="$corpus_root/$1"; shift
    mkdir -p "$dir"
    local f
    for f in "$@"; do
        [[ -f "$f" ]] || continue
        head -n 200 "$f" > "$dir/$(echo "$f" | md5sum | cut -c1-12)_$(basename "$f")"
    done
}
if [[ ! -d "$datasets" ]]; then
    echo "fuzz.sh: no datasets at $datasets: hand-written seeds only" >&2
fi
ds="$datasets"
seven=("$ds"/7scenes_redkitchen/frame-0000[0-4]0.pose.txt)
sun=("$ds"/sun3d_studyroom/fragment-1-rgbd-frames/frame-0009[3-4]5.pose.txt)
seed pose_matrix "${seven[@]}" "${sun[@]}"
seed intrinsics_matrix "$ds"/7scenes_redkitchen/camera-intrinsics.txt \
    "$ds"/sun3d_studyroom/camera-intrinsics.txt
seed camera_json "$ds"/icl_nuim_livingroom1_open3d/camera_primesense.json \
    "$ds"/replica_office0/cam_params.json
seed redwood_log "$ds"/icl_nuim_livingroom1_open3d/RGBD/trajectory.log \
    "$ds"/icl_nuim_livingroom1_open3d/RGBD/odometry.log
seed replica_traj "$ds"/replica_office0/office0/traj.txt
# TUM lists: the Redwood pairing list has the same two-column shape; TUM trajectories come from
# the hand-written seeds only (no TUM sequence in the shared datasets).
seed tum_list "$ds"/icl_nuim_livingroom1_open3d/RGBD/rgbd.match
seed cli_config
seed tum_trajectory
images() {  # images TARGET KIND FILE...
    local target="$1" kind="$2"; shift 2
    local files=() f
    for f in "$@"; do [[ -f "$f" ]] && files+=("$f"); done
    (( ${#files[@]} )) || { mkdir -p "$corpus_root/$target"; return 0; }
    "$build/tests/fuzz/fuzz_make_image_seeds" "$corpus_root/$target" "$kind" "${files[@]}" \
        >/dev/null
}
images depth_image depth "$ds"/7scenes_redkitchen/frame-000000.depth.png \
    "$ds"/sun3d_studyroom/fragment-1-rgbd-frames/frame-000935.depth.png \
    "$ds"/replica_office0/office0/results/depth000000.png \
    "$ds"/icl_nuim_livingroom1_open3d/RGBD/other_formats/TUM_depth.png \
    "$ds"/icl_nuim_livingroom1_open3d/RGBD/other_formats/NYU_depth.pgm
images color_image color "$ds"/7scenes_redkitchen/frame-000000.color.jpg \
    "$ds"/sun3d_studyroom/fragment-1-rgbd-frames/frame-000935.color.png \
    "$ds"/icl_nuim_livingroom1_open3d/RGBD/other_formats/NYU_color.ppm \
    "$ds"/middlebury2003_teddy_cones/teddy/im2.png
images png_decode depth "$ds"/7scenes_redkitchen/frame-000000.depth.png \
    "$ds"/replica_office0/office0/results/depth000000.png
images png_decode color "$ds"/sun3d_studyroom/fragment-1-rgbd-frames/frame-000935.color.png \
    "$ds"/middlebury2003_teddy_cones/teddy/im2.png
images middlebury_disparity disparity "$ds"/middlebury2003_teddy_cones/teddy/disp2.pgm \
    "$ds"/middlebury2003_teddy_cones/cones/disp6.pgm
for t in "${targets[@]}"; do
    mkdir -p "$corpus_root/$t"
    if [[ -d "$repo/tests/fuzz/seeds/$t" ]]; then cp -f "$repo/tests/fuzz/seeds/$t"/* "$corpus_root/$t/"; fi
    if [[ -d "$repo/tests/fuzz/regressions/$t" ]]; then
        cp -f "$repo/tests/fuzz/regressions/$t"/* "$corpus_root/$t/" 2>/dev/null || true
    fi
done

# --- runs ----------------------------------------------------------------------------------------
max_len_of() {
    case "$1" in
        depth_image|color_image|middlebury_disparity|png_decode) echo 16384 ;;
        *) echo 4096 ;;
    esac
}
logs="$build/fuzz-logs"
artifacts="$build/fuzz-artifacts"
mkdir -p "$logs"
run_one() {
    local t="$1"
    rm -rf "$artifacts/$t"  # only this run's findings count
    mkdir -p "$artifacts/$t"
    # -rss_limit_mb: a decoder that believes a header claiming a huge image is a bug (OOM);
    # -timeout: one input taking > 10 s is a hang. Leak detection stays on.
    "$build/tests/fuzz/fuzz_$t" "$corpus_root/$t" -max_total_time="$seconds" \
        -max_len="$(max_len_of "$t")" -rss_limit_mb=2048 -malloc_limit_mb=2048 -timeout=10 \
        -print_final_stats=1 -artifact_prefix="$artifacts/$t/" > "$logs/$t.log" 2>&1
}
failed=()
pids=() names=()
wait_one() {
    local pid="${pids[0]}" name="${names[0]}"
    if ! wait "$pid"; then failed+=("$name"); fi
    pids=("${pids[@]:1}"); names=("${names[@]:1}")
}
for t in "${targets[@]}"; do
    (( ${#pids[@]} < jobs )) || wait_one
    echo "fuzz.sh: $t for ${seconds}s"
    run_one "$t" & pids+=($!); names+=("$t")
done
while (( ${#pids[@]} )); do wait_one; done

# --- report ----------------------------------------------------------------------------------
printf '\n%-22s %12s %10s %8s  %s\n' target executions exec/s seconds result
status=0
for t in "${targets[@]}"; do
    log="$logs/$t.log"
    execs="$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)"
    rate="$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -1)"
    result=ok
    shopt -s nullglob
    found=("$artifacts/$t"/crash-* "$artifacts/$t"/leak-* "$artifacts/$t"/timeout-* \
           "$artifacts/$t"/oom-* "$artifacts/$t"/slow-unit-*)
    shopt -u nullglob
    if (( ${#found[@]} )) || [[ " ${failed[*]} " == *" $t "* ]]; then
        result="FAILED (log: $log)"
        status=1
        mkdir -p "$repo/tests/fuzz/regressions/$t"
        for f in "${found[@]}"; do
            cp "$f" "$repo/tests/fuzz/regressions/$t/"
            result+=" kept $(basename "$f")"
        done
    fi
    printf '%-22s %12s %10s %8s  %s\n' "$t" "${execs:-?}" "${rate:-?}" "$seconds" "$result"
done
exit $status
