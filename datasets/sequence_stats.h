#pragma once
/// @file
/// Facts about a sequence for `vantage info` and for checking a reader: depth range and valid
/// fraction, association of the streams, pose coverage and a reprojection check of the pose
/// convention.

#include <cstddef>
#include <optional>
#include <vector>

#include "datasets/sequence.h"

namespace vantage {

/// Depth statistics over a frame sample.
struct DepthStats {
    int frames_sampled = 0;
    double valid_fraction = 0;  // valid pixels / all pixels over the sample
    float min_m = 0, max_m = 0;  // over valid pixels
    float median_m = 0;          // median of valid pixels (subsampled)
};

/// Depth-colour association statistics (TUM associate.py rule).
struct AssociationStats {
    Timestamp max_dt_ns = 0;
    std::size_t pairs = 0;
    std::size_t unmatched_depth = 0;
    std::size_t unmatched_color = 0;
    Timestamp median_abs_dt_ns = 0;
    Timestamp max_abs_dt_ns = 0;
    Timestamp mean_dt_ns = 0;  // colour minus depth; > 0 means colour later
};

/// How well the trajectory covers the streams.
struct PoseCoverage {
    std::size_t depth_with_pose = 0;
    std::size_t color_with_pose = 0;
    Timestamp trajectory_begin_ns = 0, trajectory_end_ns = 0;
    double path_length_m = 0;
};

/// Result of projecting frame a's depth into frame b with both poses.
struct ReprojectionCheck {
    std::size_t points = 0;             // pixels of a that land on valid depth in b
    double median_abs_dz_m = 0;         // median |z_b(measured) - z_b(predicted)|
    double inlier_fraction = 0;         // fraction with |dz| < 5 cm
};

/// Depth statistics on up to max_frames depth frames spread over the sequence.
/// @throws vantage::IoError if a sampled image cannot be read.
DepthStats ComputeDepthStats(const Sequence& seq, int max_frames);

AssociationStats ComputeAssociationStats(const Sequence& seq, Timestamp max_dt_ns);

PoseCoverage ComputePoseCoverage(const Sequence& seq);

/// Projects every `stride`-th valid pixel of a into b and compares depths: a wrong pose
/// convention (camera-to-world read as world-to-camera) shows up as decimetres of |dz|.
ReprojectionCheck CheckReprojection(const DepthFrame& a, const DepthFrame& b, int stride = 2);

}  // namespace vantage
