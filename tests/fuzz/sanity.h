#pragma once
// Cheap checks on what a parser returned: finite rigid poses, finite intrinsics.
#include <cmath>
#include <limits>

#include "datasets/trajectory.h"
#include "datasets/types.h"
#include "tests/fuzz/fuzz_target.h"

namespace vantage::fuzz {

inline void CheckRigid(const Pose& pose) {
    VANTAGE_FUZZ_CHECK(pose.matrix().allFinite());
    const Eigen::Matrix3d r = pose.linear();
    VANTAGE_FUZZ_CHECK((r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() <
                       1e-6);
    VANTAGE_FUZZ_CHECK(r.determinant() > 0);
}

inline void CheckFinite(const PinholeIntrinsics& K) {
    VANTAGE_FUZZ_CHECK(std::isfinite(K.fx) && std::isfinite(K.fy) && std::isfinite(K.cx) &&
                       std::isfinite(K.cy));
}

/// Every sample is rigid with strictly increasing time, and At() between samples interpolates
/// to a rigid pose (trajectory.cpp).
inline void CheckTrajectory(const Trajectory& trajectory) {
    const auto& s = trajectory.samples();
    for (std::size_t i = 0; i < s.size(); ++i) {
        CheckRigid(s[i].world_from_cam);
        if (i == 0) continue;
        VANTAGE_FUZZ_CHECK(s[i].t > s[i - 1].t);
        const Timestamp mid = s[i - 1].t + (s[i].t - s[i - 1].t) / 2;
        const auto p = trajectory.At(mid);
        VANTAGE_FUZZ_CHECK(p.has_value());
        CheckRigid(*p);
    }
    if (!s.empty()) {
        VANTAGE_FUZZ_CHECK(trajectory.At(s.front().t).has_value());
        if (s.back().t < std::numeric_limits<Timestamp>::max()) {
            VANTAGE_FUZZ_CHECK(!trajectory.At(s.back().t + 1).has_value());  // no extrapolation
        }
    }
}

}  // namespace vantage::fuzz
