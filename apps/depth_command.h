#pragma once
/// @file
/// `vantage depth DATASET --protocol single|integrated|carved --out DIR`: depth maps aligned to
/// the colour frames under each protocol, with completeness, accuracy (where ground truth
/// exists) and timings.

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "datasets/readers.h"
#include "raycast/depth_protocols.h"

namespace vantage::apps {

struct DepthArgs {
    std::string dataset;
    ReaderOptions reader;
    std::string out_dir;
    std::vector<DepthProtocol> protocols = {DepthProtocol::kIntegrated};
    DepthProtocolOptions options;  // its protocol is set per run
    int stride = 1;                // an output every stride-th depth frame (all are fused), >= 1
    int max_frames = 0;            // output frames per protocol, 0 = all, >= 0
    bool overwrite = false;
    bool quiet = false;
};

/// Depth accuracy of one map against ground truth (pixels valid in both).
struct DepthErrorStats {
    std::size_t compared = 0;  // pixels valid in both
    std::size_t gt_valid = 0;  // pixels valid in the ground truth
    double median_abs_m = 0, p90_abs_m = 0, rmse_m = 0;
    double frac_over_2cm = 0;  // of compared pixels
};
/// @throws vantage::InvalidArgument if the sizes differ.
DepthErrorStats CompareDepth(const DepthImage& depth, const DepthImage& gt);

/// Runs every protocol in args.protocols; with one protocol the outputs go to out_dir, with
/// several to out_dir/<protocol>/. Each folder gets depth/<t>.png (16-bit mm, 0 invalid),
/// index.txt ("t colour_file depth_file", TUM style) and summary.json; returns
/// {"protocols": [summary, ...]}.
/// @throws vantage::IoError on unreadable data or existing outputs without overwrite.
nlohmann::json RunDepth(const DepthArgs& args);

/// One row of a depth folder's index.txt.
struct DepthIndexRow {
    std::string t;           // the colour frame's timestamp as written (seconds, the map's stem)
    std::string color_file;  // the colour frame's file, as the dataset names it
    std::string depth_file;  // the depth map, relative to the folder (depth/<t>.png)
};

/// The rows of dir/index.txt as RunDepth writes it, in file order: one "t colour_file
/// depth_file" per line (the colour file may hold blanks: the fields are the first word, the
/// last word and what lies between); blank lines and lines starting with '#' are skipped.
/// @throws vantage::IoError if the file cannot be opened, or on a malformed line (fewer than
///         three fields, or a timestamp that is not a number; the message names file and line).
std::vector<DepthIndexRow> ReadDepthIndex(const std::string& dir);

/// One line per protocol: frames, completeness, accuracy, ms per frame.
std::string FormatDepth(const nlohmann::json& result);

}  // namespace vantage::apps
