#pragma once
/// @file
/// `vantage reconstruct DATASET --out DIR`: fuse a sequence into a TSDF, mesh it, write
/// DIR/mesh.ply, DIR/tsdf.vdb and DIR/summary.json.

#include <string>

#include <nlohmann/json.hpp>

#include "datasets/readers.h"
#include "fusion/tsdf_volume.h"

namespace vantage::apps {

struct ReconstructArgs {
    std::string dataset;
    ReaderOptions reader;
    std::string out_dir;
    FusionOptions fusion;
    int max_frames = 0;        // depth frames to fuse after striding, 0 = all, >= 0
    int stride = 1;            // fuse every stride-th depth frame, >= 1
    double color_max_dt_s = 0.02;  // colour paired with depth within this window, > 0
    int progress_every = 50;   // without a terminal, one progress line per this many frames
    bool overwrite = false;    // replace existing outputs
    bool quiet = false;        // no progress output
};

/// Runs the reconstruction and returns summary.json's content.
/// @throws vantage::IoError on unreadable data or existing outputs without overwrite,
///         vantage::InvalidArgument on bad arguments.
nlohmann::json RunReconstruct(const ReconstructArgs& args);

/// Peak resident set size of this process, bytes.
std::size_t PeakRssBytes();

}  // namespace vantage::apps
