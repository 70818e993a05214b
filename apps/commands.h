#pragma once
/// @file
/// The `vantage` subcommands as plain functions (colmap style): main() parses the command line
/// into an Args struct and calls Run*, and tests call Run* directly.

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "datasets/readers.h"
#include "datasets/synthetic.h"
#include "fusion/mesh_eval.h"

namespace vantage::apps {

/// `vantage info DATASET`.
struct InfoArgs {
    std::string dataset;
    ReaderOptions reader;
    double max_dt_s = 0.02;      // association window (TUM associate.py's default), > 0
    int sample_frames = 20;      // depth frames read for the depth statistics, > 0
    int reprojection_gap = 40;   // frames between the two frames of the pose check, > 0
    std::string json_out;        // also write the facts as JSON here ("" = no)
};

/// The facts `vantage info` prints, as JSON (the text form is rendered from it).
/// @throws vantage::IoError on unreadable data, vantage::InvalidArgument on bad arguments.
nlohmann::json RunInfo(const InfoArgs& args);

/// Renders RunInfo's JSON as the human-readable report.
std::string FormatInfo(const nlohmann::json& info);

/// `vantage synth --out DIR`.
struct SynthArgs {
    std::string out_dir;
    SynthOptions options;
    bool overwrite = false;  // replace an existing non-empty folder
};

/// Writes the built-in synthetic sequence; returns a summary as JSON.
/// @throws vantage::IoError if out_dir exists, is not empty and overwrite is false.
nlohmann::json RunSynth(const SynthArgs& args);

/// `vantage eval mesh MESH GT`.
struct EvalMeshArgs {
    std::string mesh_path;    // the reconstruction, PLY (world coordinates)
    std::string gt_path;      // the ground-truth surface, PLY, same world frame
    MeshEvalOptions options;  // threshold, GT sample spacing, search radius, crop
    std::string json_out;     // also write the result as JSON here ("" = no)
};

/// Reads both meshes, runs EvaluateMesh and returns the inputs, the options echo, the result
/// fields (NaN as null) and timings as JSON; writes it to json_out when that is set.
/// @throws vantage::InvalidArgument on invalid options or meshes (see EvaluateMesh).
/// @throws vantage::IoError if a PLY cannot be read or json_out cannot be written.
nlohmann::json RunEvalMesh(const EvalMeshArgs& args);

/// Renders RunEvalMesh's JSON as a short human-readable report.
std::string FormatEvalMesh(const nlohmann::json& eval);

/// `vantage report RUN_DIR`.
struct ReportArgs {
    std::string run_dir;
    std::string out;  // "" = RUN_DIR/report.html
};

/// Writes one self-contained report.html of a run folder (tables, embedded images, inline SVG
/// plots, machine context); returns its path and counts of images, tables and plots.
/// @throws vantage::InvalidArgument if run_dir is not a folder; vantage::IoError on write.
nlohmann::json RunReport(const ReportArgs& args);

/// `vantage demo --out DIR [--dataset PATH]`: the whole pipeline on the built-in scene, or on
/// an existing dataset.
struct DemoArgs {
    std::string out_dir;
    SynthOptions scene;    // the built-in scene (frames, size, seed); unused with a dataset
    std::string dataset;   // an existing dataset instead of the built-in scene ("" = none)
    ReaderOptions reader;  // how the dataset is read
    int max_frames = 0;    // with a dataset: the first N frames in every stage, 0 = all, >= 0
    int view_width = 320;  // the virtual views' size (the thesis's 320x180)
    int view_height = 180;
    int depth_width = 0;   // the depth protocols' output size, px; 0 x 0 = the colour
    int depth_height = 0;  // camera's own (the built-in scene's --scene-size)
    std::vector<double> eyes_m = {0.15, 0.20};  // eye distances in front of the screen centre
    bool tradeoffs = true;    // the run-time-against-error sweeps (DIR/tradeoffs/)
    std::string vantage_exe;  // the binary the fusion sweep runs as `vantage reconstruct`
                              // children ("" = this process's own, which callers other than
                              // vantage replace with the vantage binary or turn tradeoffs off)
    std::string open3d_peer;  // open3d_fusion_peer for the fusion sweep ("" = bench/ next to
                              // vantage_exe; missing = vantage only, with a note)
    bool overwrite = false;
    bool quiet = false;            // no progress lines
};

/// Synthesizes the scene, describes it, fuses and meshes it, scores the mesh, writes depth maps
/// under the three protocols, renders the views for every eye distance, scores each view against
/// the exact eye view of the scene (and the camera image shown unchanged as the baseline),
/// renders the held-out views (frame i into frame i-2) for each protocol, runs the
/// run-time-against-error sweeps (DIR/tradeoffs/: fusion over the voxel size with Open3D,
/// restoration over iterations and tolerance with OpenCV's fills, views over the image size),
/// writes the report and DIR/demo.json (stage timings and headline numbers), and returns it.
/// With a dataset the synthesis is left out and so are the stages that need ground truth it
/// lacks (the views' scores, the restoration and view sweeps; the mesh score and the fusion
/// sweep unless it ships a ground-truth mesh); demo.json names them under "skipped_stages".
/// @throws vantage::InvalidArgument on invalid arguments (a dataset path that is not a folder
///         or a vantage_exe that is not executable among them), before anything is written;
///         vantage::IoError as the stages do.
nlohmann::json RunDemo(const DemoArgs& args);

/// The report path and headline numbers of RunDemo's JSON, a few lines.
std::string FormatDemo(const nlohmann::json& demo);

}  // namespace vantage::apps
