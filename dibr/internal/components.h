#pragma once
/// @file
/// Connected components of the variables of an inpainting problem: the unknown pixels, plus the
/// known pixels within ring_px of them when a data term makes those variables too.

#include <opencv2/core.hpp>
#include <vector>

namespace vantage::dibr_internal {

/// A run of variables in one image row: columns [x0, x1].
struct Run {
    int y, x0, x1;
};

/// Components of one image. Component c has label c + 1 in labels (0 = not a variable);
/// components are numbered in raster order of their first pixel.
struct Components {
    cv::Mat1i labels;
    std::vector<cv::Rect> boxes;  // bounding box of each component's variables
    std::vector<int> areas;       // variables per component
    std::vector<int> order;       // components by decreasing area, then increasing index
    std::vector<Run> runs;        // the variables' runs in raster order
    std::vector<int> row_runs;    // row y's runs are runs[row_runs[y], row_runs[y + 1])
    std::vector<int> run_label;   // component of each run
    // Component c's runs, in raster order, are runs[component_runs[k]] for k in
    // [component_runs_begin[c], component_runs_begin[c + 1]).
    std::vector<int> component_runs, component_runs_begin;
    std::vector<int> scratch;
};

/// Labels the variables with 8-connectivity, which separates components that share no dual
/// node: the forward-difference gradient at x couples x, x + (1, 0) and x + (0, 1), so two
/// variables in one node are at most a diagonal step apart. Deterministic. Runs of variables row
/// by row, joined by union-find with the runs of the row above that they touch: the cost is a
/// scan of the mask (8 known pixels at a time) plus the runs, not a pass over every pixel's
/// neighbours.
void FindComponents(const cv::Mat1b& known, int ring_px, Components* out);

}  // namespace vantage::dibr_internal
