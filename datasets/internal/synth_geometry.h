#pragma once
/// @file
/// Exact ray-primitive intersections for the synthetic scene, in the primitive's local frame
/// and in double precision. A ray is o + t d with d of any non-zero length; t is returned in
/// units of |d| (so d = (x, y, 1) in a camera frame gives t = z-depth). Only t > kMinRayT
/// counts; a miss returns +inf.

#include <cmath>
#include <limits>
#include <utility>

#include <Eigen/Core>

namespace vantage::internal {

constexpr double kRayMiss = std::numeric_limits<double>::infinity();
/// Hits closer than this (in units of |d|) are ignored: the ray starts on or just off a surface.
constexpr double kMinRayT = 1e-9;
/// Tolerance of the finite extents (rectangle / box faces / cylinder caps), m. Adjacent room
/// walls meet exactly at their edges; the tolerance closes cracks left by rounding.
constexpr double kExtentTol = 1e-9;

/// Solid box |p_i| <= h_i. Returns the entry t (or the exit t when o is inside).
inline double IntersectBox(const Eigen::Vector3d& o,
                           const Eigen::Vector3d& d,
                           const Eigen::Vector3d& h) {
    double t_near = -kRayMiss, t_far = kRayMiss;
    for (int i = 0; i < 3; ++i) {
        if (d[i] == 0.0) {
            if (std::abs(o[i]) > h[i]) return kRayMiss;
            continue;
        }
        const double inv = 1.0 / d[i];
        double t0 = (-h[i] - o[i]) * inv, t1 = (h[i] - o[i]) * inv;
        if (t0 > t1) std::swap(t0, t1);
        if (t0 > t_near) t_near = t0;
        if (t1 < t_far) t_far = t1;
    }
    if (t_near > t_far || t_far <= kMinRayT) return kRayMiss;
    return t_near > kMinRayT ? t_near : t_far;
}

/// Outward normal of the box face that contains local point p (largest |p_i| / h_i).
inline Eigen::Vector3d BoxNormal(const Eigen::Vector3d& p, const Eigen::Vector3d& h) {
    int axis = 0;
    double best = -1.0;
    for (int i = 0; i < 3; ++i) {
        const double r = std::abs(p[i]) / h[i];
        if (r > best) {
            best = r;
            axis = i;
        }
    }
    Eigen::Vector3d n = Eigen::Vector3d::Zero();
    n[axis] = p[axis] >= 0.0 ? 1.0 : -1.0;
    return n;
}

/// Solid sphere |p| <= r centred at the origin. Numerically stable roots (Numerical Recipes
/// 5.6: q = -(b + sign(b) sqrt(disc)), t = q / a and c / q).
inline double IntersectSphere(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double r) {
    const double a = d.squaredNorm();
    const double b = o.dot(d);
    const double c = o.squaredNorm() - r * r;
    const double disc = b * b - a * c;
    if (disc < 0.0) return kRayMiss;
    const double q = -(b + std::copysign(std::sqrt(disc), b));
    if (q == 0.0) return kRayMiss;  // o on the surface and d tangent
    double t0 = q / a, t1 = c / q;
    if (t0 > t1) std::swap(t0, t1);
    if (t0 > kMinRayT) return t0;
    if (t1 > kMinRayT) return t1;
    return kRayMiss;
}

/// Solid capped cylinder x^2 + y^2 <= r^2, |z| <= hz. Returns the smallest t > kMinRayT over
/// the side and both caps.
inline double IntersectCylinder(const Eigen::Vector3d& o,
                                const Eigen::Vector3d& d,
                                double r,
                                double hz) {
    double best = kRayMiss;
    const double a = d.x() * d.x() + d.y() * d.y();
    if (a > 0.0) {
        const double b = o.x() * d.x() + o.y() * d.y();
        const double c = o.x() * o.x() + o.y() * o.y() - r * r;
        const double disc = b * b - a * c;
        if (disc >= 0.0) {
            const double q = -(b + std::copysign(std::sqrt(disc), b));
            if (q != 0.0) {
                const double roots[2] = {q / a, c / q};
                for (double t : roots) {
                    if (t > kMinRayT && t < best &&
                        std::abs(o.z() + t * d.z()) <= hz + kExtentTol) {
                        best = t;
                    }
                }
            }
        }
    }
    if (d.z() != 0.0) {
        for (double zc : {-hz, hz}) {
            const double t = (zc - o.z()) / d.z();
            if (t > kMinRayT && t < best) {
                const double x = o.x() + t * d.x(), y = o.y() + t * d.y();
                if (x * x + y * y <= r * r + 2.0 * r * kExtentTol) best = t;
            }
        }
    }
    return best;
}

/// Outward normal of the capped cylinder at local surface point p: a cap when p lies on a cap
/// plane (within tolerance) and inside the rim, else the side.
inline Eigen::Vector3d CylinderNormal(const Eigen::Vector3d& p, double r, double hz) {
    const double radial = std::hypot(p.x(), p.y());
    const double cap_gap = hz - std::abs(p.z());
    if (cap_gap <= r - radial) return {0.0, 0.0, p.z() >= 0.0 ? 1.0 : -1.0};
    return {p.x() / radial, p.y() / radial, 0.0};
}

/// Two-sided rectangle |x| <= hx, |y| <= hy in the plane z = 0.
inline double IntersectRectangle(const Eigen::Vector3d& o,
                                 const Eigen::Vector3d& d,
                                 double hx,
                                 double hy) {
    if (d.z() == 0.0) return kRayMiss;
    const double t = -o.z() / d.z();
    if (!(t > kMinRayT)) return kRayMiss;
    const double x = o.x() + t * d.x(), y = o.y() + t * d.y();
    if (std::abs(x) > hx + kExtentTol || std::abs(y) > hy + kExtentTol) return kRayMiss;
    return t;
}

}  // namespace vantage::internal
