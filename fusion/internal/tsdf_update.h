#pragma once
/// @file
/// Per-voxel TSDF maths as small pure functions, unit-tested on their own.

#include <algorithm>

#include "fusion/tsdf_volume.h"

namespace vantage::internal {

/// Weight of one observation at signed distance sdf_m (> 0 in front of the surface).
/// Returns 0 for observations that must not count.
inline float ObservationWeight(Weighting mode, float sdf_m, float trunc_m) {
    if (sdf_m < -trunc_m) return 0.f;
    if (mode == Weighting::kConstant || sdf_m >= 0.f) return 1.f;
    return 1.f + sdf_m / trunc_m;  // linear from 1 at the surface to 0 at -trunc
}

/// Running weighted average of a TSDF voxel (Curless and Levoy 1996):
/// D' = (W D + w d) / (W + w), W' = min(W + w, max_weight) (no cap when max_weight <= 0).
struct VoxelUpdate {
    float tsdf;
    float weight;
};
inline VoxelUpdate FuseVoxel(float tsdf, float weight, float sdf_obs, float w_obs,
                             float max_weight) {
    const float w_sum = weight + w_obs;
    VoxelUpdate out;
    out.tsdf = (weight * tsdf + w_obs * sdf_obs) / w_sum;
    out.weight = max_weight > 0.f ? std::min(w_sum, max_weight) : w_sum;
    return out;
}

}  // namespace vantage::internal
