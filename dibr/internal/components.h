#pragma once
/// @file
/// Connected components of the variables of an inpainting problem: the unknown pixels, plus the
/// known pixels within ring_px of them when a data term makes those variables too.

#include <opencv2/core.hpp>
#include <vector>

namespace vantage::dibr_internal {

/// Components of one image. Component c has label c + 1 in labels (0 = not a variable).
struct Components {
    cv::Mat1i labels;
    std::vector<cv::Rect> boxes;  // bounding box of each component's variables
    std::vector<int> areas;       // variables per component
    std::vector<int> order;       // components by decreasing area, then increasing index
};

/// Labels the variables with 8-connectivity, which separates components that share no dual
/// node: the forward-difference gradient at x couples x, x + (1, 0) and x + (0, 1), so two
/// variables in one node are at most a diagonal step apart. Deterministic.
void FindComponents(const cv::Mat1b& known, int ring_px, Components* out);

}  // namespace vantage::dibr_internal
