#include "dibr/viewpoint.h"

#include <cmath>

namespace vantage {

Pose ScreenModel::ScreenFromCamera() const {
    Pose p = Pose::Identity();
    p.linear() = camera_rotation_in_screen;
    p.translation() = camera_in_screen_m;
    return p;
}

void ScreenModel::Validate() const {
    VANTAGE_CHECK_ARG(std::isfinite(width_m) && width_m > 0, "ScreenModel::width_m = " << width_m);
    VANTAGE_CHECK_ARG(std::isfinite(height_m) && height_m > 0,
                      "ScreenModel::height_m = " << height_m);
    VANTAGE_CHECK_ARG(width_px > 0 && height_px > 0,
                      "ScreenModel pixels = " << width_px << "x" << height_px << ", need > 0");
    VANTAGE_CHECK_ARG(camera_in_screen_m.allFinite(),
                      "ScreenModel::camera_in_screen_m has non-finite entries");
    ValidatePose(ScreenFromCamera(), "ScreenModel camera pose");
}

bool VirtualCamera::IsIdentity(const PinholeIntrinsics& K_source,
                               double tol_m,
                               double tol_rad) const {
    if (K != K_source) return false;
    if (source_from_virtual.translation().norm() > tol_m) return false;
    const Eigen::AngleAxisd aa(source_from_virtual.linear());
    return std::abs(aa.angle()) <= tol_rad;
}

VirtualCamera ScreenViewCamera(const ScreenModel& screen, const Eigen::Vector3d& eye_in_screen_m) {
    screen.Validate();
    const Eigen::Vector3d& e = eye_in_screen_m;
    VANTAGE_CHECK_ARG(e.allFinite(), "eye (" << e.transpose() << ") has non-finite coordinates");
    VANTAGE_CHECK_ARG(e.z() > 0, "eye (" << e.x() << ", " << e.y() << ", " << e.z()
                                         << ") m is "
                                         << (e.z() == 0 ? "on the screen plane" : "behind the screen")
                                         << ": it must be in front of it (z > 0)");
    const double d = e.z();
    const double sx = screen.width_px / screen.width_m;   // px per m across
    const double sy = screen.height_px / screen.height_m;  // px per m down
    VirtualCamera cam;
    cam.K.width = screen.width_px;
    cam.K.height = screen.height_px;
    cam.K.fx = static_cast<float>(d * sx);
    cam.K.fy = static_cast<float>(d * sy);
    cam.K.cx = static_cast<float>(screen.width_px / 2.0 - 0.5 + e.x() * sx);
    cam.K.cy = static_cast<float>(screen.height_px / 2.0 - 0.5 - e.y() * sy);
    // screen_from_virtual: axes x right, y down, z into the scene, centre at the eye.
    Pose screen_from_virtual = Pose::Identity();
    screen_from_virtual.linear() = Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();
    screen_from_virtual.translation() = e;
    cam.source_from_virtual = screen.ScreenFromCamera().inverse() * screen_from_virtual;
    return cam;
}

VirtualCamera ExplicitCamera(const PinholeIntrinsics& K_target,
                             const Pose& world_from_source,
                             const Pose& world_from_target) {
    K_target.Validate();
    ValidatePose(world_from_source, "world_from_source");
    ValidatePose(world_from_target, "world_from_target");
    VirtualCamera cam;
    cam.K = K_target;
    cam.source_from_virtual = world_from_source.inverse() * world_from_target;
    return cam;
}

Eigen::Vector3d ScreenPoint(const ScreenModel& screen, double u, double v) {
    return {(u + 0.5) * screen.width_m / screen.width_px - screen.width_m / 2,
            screen.height_m / 2 - (v + 0.5) * screen.height_m / screen.height_px, 0.0};
}

}  // namespace vantage
