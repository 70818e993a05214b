#pragma once
/// @file
/// vantage's data model (STYLE.md section 2): units and frames are in the names.
/// Depth is in metres with 0 = invalid, colour is 8-bit BGR, timestamps are integer nanoseconds,
/// poses are rigid `target_from_source` transforms in double precision.

#include <cmath>
#include <cstdint>
#include <string>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "datasets/error.h"

namespace vantage {

/// A rigid transform, always named target_from_source (world_from_cam maps camera points to world).
using Pose = Eigen::Isometry3d;
/// Depth in metres, 0 = invalid. NaN is never stored.
using DepthImage = cv::Mat_<float>;
/// 8-bit colour in OpenCV's BGR order.
using ColorImage = cv::Mat_<cv::Vec3b>;
/// Nanoseconds since an arbitrary epoch: exact ordering and exact keys.
using Timestamp = std::int64_t;

constexpr Timestamp kNanosPerSecond = 1'000'000'000;

/// True for a depth value that encodes a measurement.
inline bool IsValidDepth(float d) { return d > 0.f && std::isfinite(d); }

/// Pinhole camera. Integer pixel (u, v) = (col, row) is the pixel CENTRE (OpenCV/TUM convention):
/// the image spans u in [-0.5, width - 0.5]. Camera frame: x right, y down, z forward.
struct PinholeIntrinsics {
    float fx = 0, fy = 0;  // focal lengths, pixels, > 0
    float cx = 0, cy = 0;  // principal point, pixels
    int width = 0, height = 0;  // image size, pixels, > 0

    /// Projects a camera-frame point to pixel coordinates. Requires p_in_cam.z() > 0.
    Eigen::Vector2f Project(const Eigen::Vector3f& p_in_cam) const {
        VANTAGE_DCHECK(p_in_cam.z() > 0.f);
        return {fx * p_in_cam.x() / p_in_cam.z() + cx, fy * p_in_cam.y() / p_in_cam.z() + cy};
    }
    /// The camera-frame point at pixel (u, v) whose z equals depth_m.
    Eigen::Vector3f Unproject(float u, float v, float depth_m) const {
        return {(u - cx) / fx * depth_m, (v - cy) / fy * depth_m, depth_m};
    }
    /// True when pixel coordinates (u, v) fall inside the image (pixel-centre convention).
    bool Contains(float u, float v) const {
        return u >= -0.5f && v >= -0.5f && u < width - 0.5f && v < height - 0.5f;
    }
    /// Same camera for an image scaled by s (pixel-centre convention preserved).
    PinholeIntrinsics Scaled(double s) const {
        PinholeIntrinsics k;
        k.fx = static_cast<float>(fx * s);
        k.fy = static_cast<float>(fy * s);
        k.cx = static_cast<float>((cx + 0.5) * s - 0.5);
        k.cy = static_cast<float>((cy + 0.5) * s - 0.5);
        k.width = static_cast<int>(std::lround(width * s));
        k.height = static_cast<int>(std::lround(height * s));
        return k;
    }
    bool operator==(const PinholeIntrinsics& o) const {
        return fx == o.fx && fy == o.fy && cx == o.cx && cy == o.cy && width == o.width &&
               height == o.height;
    }
    bool operator!=(const PinholeIntrinsics& o) const { return !(*this == o); }

    /// @throws vantage::InvalidArgument unless focal lengths are finite and > 0, the size is
    ///         positive and the principal point is finite.
    void Validate() const {
        VANTAGE_CHECK_ARG(std::isfinite(fx) && fx > 0.f, "PinholeIntrinsics::fx = " << fx);
        VANTAGE_CHECK_ARG(std::isfinite(fy) && fy > 0.f, "PinholeIntrinsics::fy = " << fy);
        VANTAGE_CHECK_ARG(std::isfinite(cx) && std::isfinite(cy),
                          "PinholeIntrinsics principal point = (" << cx << ", " << cy << ")");
        VANTAGE_CHECK_ARG(width > 0 && height > 0,
                          "PinholeIntrinsics size = " << width << "x" << height);
    }
};

/// One depth measurement with its camera and pose (the depth camera's world_from_cam).
struct DepthFrame {
    Timestamp t = 0;
    DepthImage depth;  // metres, 0 = invalid, size K.width x K.height
    PinholeIntrinsics K;
    Pose world_from_cam = Pose::Identity();
};

/// One colour image with its camera and pose (the colour camera's world_from_cam).
struct ColorFrame {
    Timestamp t = 0;
    ColorImage image;  // BGR8, size K.width x K.height
    PinholeIntrinsics K;
    Pose world_from_cam = Pose::Identity();
};

/// A depth frame and the colour frame that synchronization paired it with.
struct RgbdFrame {
    DepthFrame depth;
    ColorFrame color;
};

/// Throws InvalidArgument unless pose is finite and its rotation is orthonormal with det +1
/// within tol. `what` names the pose in the message.
inline void ValidatePose(const Pose& pose, const std::string& what, double tol = 1e-4) {
    const Eigen::Matrix4d& m = pose.matrix();
    VANTAGE_CHECK_ARG(m.allFinite(), what << " has non-finite entries");
    const Eigen::Matrix3d r = pose.linear();
    const double ortho = (r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
    VANTAGE_CHECK_ARG(ortho <= tol, what << " rotation is not orthonormal: max |R^T R - I| = "
                                         << ortho << " > " << tol);
    VANTAGE_CHECK_ARG(r.determinant() > 0, what << " rotation is a reflection (det < 0)");
}

}  // namespace vantage
