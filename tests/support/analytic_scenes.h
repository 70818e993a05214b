#pragma once
// Analytic scenes with exact depth rendering at any pose and camera, and their exact SDFs
// (STYLE.md section 7: plane, sphere, box with a sphere).
#include <cmath>
#include <limits>
#include <vector>

#include "datasets/types.h"

namespace vantage::testing {

/// A scene of spheres and (one-sided) infinite planes n . x = offset, normal towards the camera.
struct AnalyticScene {
    struct Sphere {
        Eigen::Vector3d centre;
        double radius;
    };
    struct Plane {
        Eigen::Vector3d normal;  // unit, pointing to free space
        double offset;           // n . x = offset on the plane
    };
    std::vector<Sphere> spheres;
    std::vector<Plane> planes;

    /// Ray distance to the nearest surface (+inf on a miss).
    double Cast(const Eigen::Vector3d& o, const Eigen::Vector3d& dir) const {
        double best = std::numeric_limits<double>::infinity();
        for (const auto& s : spheres) {
            const Eigen::Vector3d oc = o - s.centre;
            const double b = oc.dot(dir), c = oc.squaredNorm() - s.radius * s.radius;
            const double disc = b * b - c;
            if (disc < 0) continue;
            const double t = -b - std::sqrt(disc);
            if (t > 1e-9 && t < best) best = t;
        }
        for (const auto& p : planes) {
            const double den = p.normal.dot(dir);
            if (den >= 0) continue;  // seen from behind or parallel
            const double t = (p.offset - p.normal.dot(o)) / den;
            if (t > 1e-9 && t < best) best = t;
        }
        return best;
    }

    /// Exact z-depth image at pixel centres (0 on a miss).
    DepthImage Render(const PinholeIntrinsics& K, const Pose& world_from_cam) const {
        DepthImage d(K.height, K.width, 0.f);
        const Eigen::Matrix3d R = world_from_cam.linear();
        const Eigen::Vector3d o = world_from_cam.translation();
        for (int v = 0; v < K.height; ++v) {
            for (int u = 0; u < K.width; ++u) {
                const Eigen::Vector3d ray((u - K.cx) / K.fx, (v - K.cy) / K.fy, 1.0);
                const double len = ray.norm();
                const double t = Cast(o, R * ray / len);
                if (std::isfinite(t)) d(v, u) = static_cast<float>(t / len);
            }
        }
        return d;
    }

    /// Distance of p to the nearest surface (unsigned).
    double SurfaceDistance(const Eigen::Vector3d& p) const {
        double best = std::numeric_limits<double>::infinity();
        for (const auto& s : spheres) best = std::min(best, std::abs((p - s.centre).norm() - s.radius));
        for (const auto& pl : planes) best = std::min(best, std::abs(pl.normal.dot(p) - pl.offset));
        return best;
    }
};

/// A camera at `eye` looking at `target` (OpenCV axes; world `up` maps to -y in the image).
inline Pose LookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target,
                   const Eigen::Vector3d& up = Eigen::Vector3d(0, 1, 0)) {
    const Eigen::Vector3d z = (target - eye).normalized();
    Eigen::Vector3d x = z.cross(up);
    if (x.norm() < 1e-9) x = z.cross(Eigen::Vector3d(1, 0, 0));
    x.normalize();
    const Eigen::Vector3d y = z.cross(x);
    Pose p = Pose::Identity();
    p.linear().col(0) = x;
    p.linear().col(1) = y;
    p.linear().col(2) = z;
    p.translation() = eye;
    return p;
}

inline PinholeIntrinsics SmallCamera(int w = 160, int h = 120) {
    return {static_cast<float>(0.9 * w), static_cast<float>(0.9 * w), (w - 1) * 0.5f,
            (h - 1) * 0.5f, w, h};
}

}  // namespace vantage::testing
