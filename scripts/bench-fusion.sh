#!/usr/bin/env bash
# Fusion benchmark: vantage's TSDF fusion (`vantage reconstruct`) against its Open3D 0.16 peer
# (apps/bench/open3d_fusion_peer: ScalableTSDFVolume, and VoxelBlockGrid on the CPU) on the
# built-in synthetic scene (100 depth frames) and 7-Scenes redkitchen (300 frames), at 1 and 2 cm
# voxels with a 4-voxel truncation. Both engines read the frames through vantage's readers.
#
# Installs libopen3d-dev when missing, configures and builds build-bench/ with
# -DVANTAGE_WITH_OPEN3D=ON, runs every engine one after the other with OMP_WAIT_POLICY=passive,
# scores meshes against ground truth with `vantage eval mesh` where there is one, and writes
# out/bench/fusion.json (all runs) and out/bench/fusion.md (the table it prints).
#
# Environment (defaults in brackets):
#   BENCH_BUILD_DIR [build-bench]   BENCH_OUT [out/bench]   BENCH_VOXELS ["0.01 0.02"]
#   BENCH_O3D_ENGINES ["legacy tensor"]
#   BENCH_O3D_THREADS ["1 2"]: OpenMP thread counts of the peer. With OMP_WAIT_POLICY=passive,
#     ScalableTSDFVolume (one parallel region per 16^3 unit) can be slower on 2 threads than on
#     1, so speed-ups are taken against the fastest legacy run.
#   BENCH_7SCENES [../shared/datasets/7scenes_redkitchen]   BENCH_7SCENES_FRAMES [300]
#   BENCH_SKIP_BUILD [0]: 1 reuses the existing build.
set -euo pipefail
cd "$(dirname "$0")/.."

build_dir="${BENCH_BUILD_DIR:-build-bench}"
out="${BENCH_OUT:-out/bench}"
o3d_threads="${BENCH_O3D_THREADS:-1 2}"
voxels="${BENCH_VOXELS:-0.01 0.02}"
o3d_engines="${BENCH_O3D_ENGINES:-legacy tensor}"
sevenscenes="${BENCH_7SCENES:-../shared/datasets/7scenes_redkitchen}"
sevenscenes_frames="${BENCH_7SCENES_FRAMES:-300}"
trunc_voxels=4
depth_min=0.5
depth_max=4.0

# --- set-up -----------------------------------------------------------------------------------
if [ "${BENCH_SKIP_BUILD:-0}" != 1 ]; then
  bash scripts/install-deps.sh
  o3d_status="$(dpkg-query -W -f='${Status}' libopen3d-dev 2>/dev/null || true)"
  if [ "$o3d_status" != "install ok installed" ]; then
    echo "bench-fusion: installing libopen3d-dev (the Open3D 0.16 peer)"
    SUDO=""
    if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
    $SUDO env DEBIAN_FRONTEND=noninteractive apt-get update -qq
    $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
      libopen3d-dev
  fi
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
  echo "bench-fusion: error: $peer was not built: the build must know VANTAGE_WITH_OPEN3D" \
       "(top-level option) and add apps/bench (apps/CMakeLists.txt)" >&2
  exit 1
fi

# A subcommand exists if its parent's --help lists it (`vantage nosuch --help` exits 0 too).
lists_subcommand() {  # lists_subcommand NAME CMD...
  local name="$1" help
  shift
  help="$("$@" --help 2>/dev/null || true)"
  grep -qE "^[[:space:]]+$name([[:space:]]|\$)" <<< "$help"
}
have_reconstruct=0
if lists_subcommand reconstruct "$vantage"; then have_reconstruct=1; fi
have_eval=0
if lists_subcommand eval "$vantage" && lists_subcommand mesh "$vantage" eval; then have_eval=1; fi
if [ "$have_reconstruct" = 0 ]; then
  echo "bench-fusion: note: this build has no 'vantage reconstruct': vantage's own runs are" \
       "skipped, only the Open3D peer is measured"
fi
if [ "$have_eval" = 0 ]; then
  echo "bench-fusion: note: this build has no 'vantage eval mesh': no accuracy or completeness"
fi
# Pass our depth range only if reconstruct takes it, so that both engines fuse the same depth.
reconstruct_range=()
if [ "$have_reconstruct" = 1 ] && "$vantage" reconstruct --help 2>&1 | grep -q -- "--depth-min"; then
  reconstruct_range=(--depth-min "$depth_min" --depth-max "$depth_max")
fi

# OpenMP peers on a shared 2-core machine: never spin (DESIGN-NOTES, "Peers' traps").
export OMP_WAIT_POLICY=passive
export OMP_NUM_THREADS="${OMP_NUM_THREADS:-2}"  # each peer run sets its own count

mkdir -p "$out"
scene="$out/scene"
if [ ! -f "$scene/mesh_gt.ply" ] || [ ! -f "$scene/depth.txt" ]; then
  echo "bench-fusion: writing the built-in scene to $scene (300 colour = 100 depth frames)"
  "$vantage" synth --out "$scene" --frames 300 --overwrite
fi

# label|path|max_frames (0 = all)|ground-truth mesh ("" = none)
datasets=("synthetic|$scene|0|$scene/mesh_gt.ply")
if [ -d "$sevenscenes" ]; then
  datasets+=("7scenes_redkitchen|$sevenscenes|$sevenscenes_frames|")
else
  echo "bench-fusion: note: $sevenscenes not found, 7-Scenes skipped"
fi

load_before="$(cut -d' ' -f1-3 /proc/loadavg)"
if awk -v l="${load_before%% *}" 'BEGIN { exit !(l > 0.5) }'; then
  echo "bench-fusion: warning: load average $load_before: other work on this machine distorts" \
       "the timings"
fi

# All CPU jiffies and the stolen ones (a VM's host running other guests on our cores).
cpu_jiffies() { awk '/^cpu /{ print $2 + $3 + $4 + $5 + $6 + $7 + $8 + $9, $9 }' /proc/stat; }

manifest="$out/runs.tsv"
: > "$manifest"
run() {  # run LABEL VOXEL ENGINE DIR GT CMD...
  local label="$1" voxel="$2" engine="$3" dir="$4" gt="$5"
  shift 5
  rm -rf "$dir"
  mkdir -p "$dir"
  echo "bench-fusion: $label, voxel $voxel m, $(basename "$dir")"
  local status=ok rc=0 j0 s0 j1 s1 steal
  read -r j0 s0 < <(cpu_jiffies)
  "$@" > "$dir/log.txt" 2>&1 || rc=$?
  read -r j1 s1 < <(cpu_jiffies)
  steal="$(awk -v s="$((s1 - s0))" -v j="$((j1 - j0))" 'BEGIN { printf "%.3f", j ? s / j : 0 }')"
  if awk -v s="$steal" 'BEGIN { exit !(s > 0.05) }'; then
    echo "bench-fusion: warning: the hypervisor stole $steal of the CPU time during this run"
  fi
  if [ "$rc" != 0 ]; then
    status="failed (exit $rc)"
    echo "bench-fusion: warning: $engine on $label failed, see $dir/log.txt" >&2
  fi
  if [ "$status" = ok ] && [ -n "$gt" ] && [ "$have_eval" = 1 ] && [ -f "$dir/mesh.ply" ]; then
    if ! "$vantage" eval mesh "$dir/mesh.ply" "$gt" --json "$dir/eval.json" \
         > "$dir/eval_log.txt" 2>&1; then
      echo "bench-fusion: warning: eval of $dir/mesh.ply failed, see $dir/eval_log.txt" >&2
    fi
  fi
  printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$label" "$voxel" "$engine" "$dir" "$status" "$gt" \
    "$steal" >> "$manifest"
}

for entry in "${datasets[@]}"; do
  IFS='|' read -r label path frames gt <<< "$entry"
  frame_args=()
  if [ "$frames" != 0 ]; then frame_args=(--max-frames "$frames"); fi
  for voxel in $voxels; do
    tag="$(awk -v v="$voxel" 'BEGIN { printf "%gcm", v * 100 }')"
    for e in $o3d_engines; do
      for t in $o3d_threads; do
        dir="$out/runs/$label/open3d-$e-$tag-t$t"
        run "$label" "$voxel" "open3d-$e" "$dir" "$gt" \
          env OMP_NUM_THREADS="$t" "$peer" "$path" --engine "$e" --voxel-size "$voxel" \
          --trunc-voxels "$trunc_voxels" --depth-min "$depth_min" --depth-max "$depth_max" \
          --out "$dir" "${frame_args[@]}"
      done
    done
    if [ "$have_reconstruct" = 1 ]; then
      run "$label" "$voxel" "vantage" "$out/runs/$label/vantage-$tag" "$gt" \
        "$vantage" reconstruct "$path" --out "$out/runs/$label/vantage-$tag" \
        --voxel-size "$voxel" --trunc-voxels "$trunc_voxels" "${reconstruct_range[@]}" \
        "${frame_args[@]}"
    fi
  done
done

# --- merge: out/bench/fusion.json and the markdown table ---------------------------------------
export BENCH_GIT_SHA BENCH_GIT_DIRTY BENCH_COMPILER BENCH_BUILD_TYPE BENCH_LOAD_BEFORE
BENCH_GIT_SHA="$(git rev-parse HEAD 2>/dev/null || echo unknown)"
BENCH_GIT_DIRTY="$(if [ -n "$(git status --porcelain 2>/dev/null)" ]; then echo 1; else echo 0; fi)"
compiler="$(sed -n 's/^CMAKE_CXX_COMPILER:[A-Z]*=//p' "$build_dir/CMakeCache.txt" | head -n1)"
BENCH_COMPILER="$("${compiler:-c++}" --version 2>/dev/null | head -n1 || true)"
BENCH_BUILD_TYPE="$(sed -n 's/^CMAKE_BUILD_TYPE:[A-Z]*=//p' "$build_dir/CMakeCache.txt" | head -n1)"
BENCH_LOAD_BEFORE="$load_before"

python3 - "$manifest" "$out/fusion.json" "$out/fusion.md" "$trunc_voxels" "$depth_min" \
  "$depth_max" "$have_reconstruct" "$have_eval" <<'PY'
import json, os, sys

manifest, json_out, md_out = sys.argv[1:4]
trunc_voxels, depth_min, depth_max = map(float, sys.argv[4:7])
env = os.environ.get
context = {
    "git_sha": env("BENCH_GIT_SHA"), "git_dirty": env("BENCH_GIT_DIRTY") == "1",
    "compiler": env("BENCH_COMPILER"), "build_type": env("BENCH_BUILD_TYPE"),
    "omp_num_threads": env("OMP_NUM_THREADS"), "omp_wait_policy": env("OMP_WAIT_POLICY"),
    "cpus": os.cpu_count(), "load_average_before": env("BENCH_LOAD_BEFORE", "").split(),
    "load_average_after": open("/proc/loadavg").read().split()[:3],
    "trunc_voxels": trunc_voxels, "depth_min_m": depth_min, "depth_max_m": depth_max,
    "vantage_reconstruct": sys.argv[7] == "1", "vantage_eval_mesh": sys.argv[8] == "1",
}


def load(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def number(x):
    return x if isinstance(x, (int, float)) and not isinstance(x, bool) else None


def accuracy(ev):
    """(median_m, p90_m, completeness fraction, threshold_m) from `vantage eval mesh --json`:
    {"options": {"threshold_m"}, "result": {"accuracy_median_m", "accuracy_p90_m",
    "completeness"}} (null for a statistic over an empty set)."""
    if not isinstance(ev, dict):
        return None, None, None, None
    r = ev.get("result") or {}
    return (number(r.get("accuracy_median_m")), number(r.get("accuracy_p90_m")),
            number(r.get("completeness")), number((ev.get("options") or {}).get("threshold_m")))


def fmt(v, spec):
    return "-" if v is None else format(v, spec)


runs = []
with open(manifest) as f:
    for line in f:
        label, voxel, engine, out_dir, status, gt, steal = line.rstrip("\n").split("\t")
        summary = load(os.path.join(out_dir, "summary.json")) if status == "ok" else None
        if status == "ok" and summary is None:
            status = "no summary.json"
        if isinstance(summary, dict):
            summary.pop("integrate_ms_per_frame", None)  # stays in the run's own summary.json
        runs.append({"dataset": label, "voxel_size_m": float(voxel), "engine": engine,
                     "out": out_dir, "status": status, "gt_mesh": gt or None,
                     "cpu_steal_fraction": float(steal),
                     "summary": summary, "eval": load(os.path.join(out_dir, "eval.json"))})


def integrate_ms(run, key):
    return number(((run["summary"] or {}).get("integrate_ms") or {}).get(key))


# Speed-ups are against the fastest Open3D legacy run (over thread counts) of the same case.
baseline = {}
for r in runs:
    med = integrate_ms(r, "median")
    key = (r["dataset"], r["voxel_size_m"])
    if r["engine"] == "open3d-legacy" and med is not None:
        baseline[key] = min(med, baseline.get(key, med))
rows = ["| dataset | voxel | engine | threads | frames | integrate median ms | p90 ms | speed-up "
        "vs O3D legacy | mesh s | peak RSS MB | acc median mm | acc p90 mm | completeness |",
        "|" + "---|" * 13]
for r in runs:
    s = r["summary"] or {}
    med, p90 = integrate_ms(r, "median"), integrate_ms(r, "p90")
    base = baseline.get((r["dataset"], r["voxel_size_m"]))
    r["speedup_vs_open3d_legacy"] = base / med if base and med else None
    a_med, a_p90, comp, thr = accuracy(r["eval"])
    r.update(accuracy_median_m=a_med, accuracy_p90_m=a_p90, completeness=comp,
             completeness_threshold_m=thr)
    rss = number(s.get("peak_rss_bytes"))
    engine = r["engine"] if r["status"] == "ok" else "%s (%s)" % (r["engine"], r["status"])
    completeness = fmt(comp, ".3f")
    if comp is not None and thr is not None:
        completeness += " (%g cm)" % (thr * 100)
    rows.append("| " + " | ".join([
        r["dataset"], "%g cm" % (r["voxel_size_m"] * 100), engine,
        fmt(number(s.get("threads")), "d"), fmt(number(s.get("frames_fused")), "d"), fmt(med, ".1f"), fmt(p90, ".1f"),
        fmt(r["speedup_vs_open3d_legacy"], ".2f"), fmt(number(s.get("mesh_seconds")), ".2f"),
        fmt(rss / 1e6 if rss else None, ".0f"),
        fmt(a_med * 1e3 if a_med is not None else None, ".2f"),
        fmt(a_p90 * 1e3 if a_p90 is not None else None, ".2f"), completeness]) + " |")

with open(json_out + ".tmp", "w") as f:
    json.dump({"context": context, "runs": runs}, f, indent=2)
    f.write("\n")
os.replace(json_out + ".tmp", json_out)
table = "\n".join(rows) + "\n"
with open(md_out, "w") as f:
    f.write(table)
print(table, end="")
PY
echo "bench-fusion: wrote $out/fusion.json and $out/fusion.md (runs in $out/runs/)"
