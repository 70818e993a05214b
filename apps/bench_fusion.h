#pragma once
/// @file
/// `vantage bench fusion` as functions: vantage's TSDF fusion against Open3D 0.16 on the same
/// frames, one child process per engine run (see bench_fusion_command.cpp). The main job's
/// run-time-against-error sweep over the voxel size calls it too.

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace vantage::apps {

struct BenchFusionArgs {
    std::vector<std::string> datasets;  // folders, or "builtin" (the built-in scene)
    std::vector<double> voxel_sizes_m = {0.01, 0.02};
    float trunc_voxels = 4.f;
    int max_frames = 300;  // depth frames per run, 0 = all
    std::string out_dir = "out/bench/fusion";
    bool overwrite = false;
    std::string peer;  // open3d_fusion_peer; "" = bench/open3d_fusion_peer next to vantage_exe
    std::string vantage_exe;  // the vantage binary the vantage runs execute; "" = SelfExe(), the
                              // running one (an in-process caller that is not vantage sets it)
    std::vector<std::string> peer_engines = {"legacy"};
    int peer_threads = 2;            // OMP_NUM_THREADS of the peer
    int repeats = 1;                 // interleaved runs per engine and case, >= 1
    bool carve = true;               // also run vantage with --carve
    bool color = true;               // fuse colour (all engines)
    double eval_threshold_m = 0.02;  // completeness / precision threshold
    bool quiet = false;              // no line per engine run on stderr
};

/// The ground-truth mesh of a dataset folder: mesh_gt.ply (the built-in scene) or the one
/// *_mesh.ply at its top (Replica); "" when there is none.
std::string GroundTruthMesh(const std::string& folder);

/// Runs every engine on every dataset and voxel size; writes OUT/fusion.json and returns it
/// (context, notes, one row per dataset, voxel size and engine with medians over the repeats,
/// and every run). The Open3D peer is left out, with a note, when its executable is missing.
/// @throws vantage::InvalidArgument on bad arguments (a vantage_exe that is not executable
///         among them), vantage::IoError when the built-in scene or an output cannot be written.
nlohmann::json RunBenchFusion(const BenchFusionArgs& args);

/// The Markdown table of RunBenchFusion's rows and its notes.
std::string FormatBenchFusion(const nlohmann::json& result);

}  // namespace vantage::apps
