#pragma once
/// @file
/// The screen as a window (reference thesis chapter 2 and 5.4): the user looks through the
/// tablet's display, so the image to show is what a pinhole camera at the eye sees through the
/// rectangle of the screen. That camera is off-axis: its image plane is the screen plane, its
/// pixel grid the screen's pixel grid, and its principal point is wherever the eye's foot on
/// the screen plane falls. The farther the eye, the longer the focal length (at 20 cm it is
/// 4/3 of the one at 15 cm).
///
/// Screen frame (metres, OpenGL-like, right-handed): origin at the centre of the display,
/// x to the right of the display, y up, z out of the display towards the user. The eye is in
/// front of the screen (z > 0). Screen pixel (0, 0) is the top-left one.

#include <Eigen/Core>

#include "datasets/types.h"

namespace vantage {

/// The display and where the colour camera sits relative to it. Defaults: a Project Tango
/// development tablet (7.02" 1920x1200 display, 151 x 94 mm active area, the colour camera on
/// the back above the display's top edge, looking away from the user).
struct ScreenModel {
    double width_m = 0.1512;   // active display width, m, > 0
    double height_m = 0.0945;  // active display height, m, > 0
    int width_px = 320;        // pixels of the rendered view across the display, > 0
    int height_px = 200;       // pixels of the rendered view down the display, > 0
    /// Position of the colour camera's centre in the screen frame, m.
    Eigen::Vector3d camera_in_screen_m{0.0, 0.060, -0.008};
    /// Orientation of the colour camera in the screen frame: screen_from_cam's rotation. The
    /// default is the rear camera looking along -z with image x along screen x (rotation of
    /// pi about x: camera y = -screen y, camera z = -screen z).
    Eigen::Matrix3d camera_rotation_in_screen = Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();

    /// screen_from_cam of the colour camera.
    Pose ScreenFromCamera() const;

    /// @throws vantage::InvalidArgument naming the field (non-positive sizes, a non-rigid
    ///         camera rotation, non-finite entries).
    void Validate() const;
};

/// A camera to render into: intrinsics and the pose relative to the source (colour) camera.
struct VirtualCamera {
    PinholeIntrinsics K;
    Pose source_from_virtual = Pose::Identity();  // maps virtual-camera points to the source

    /// True when rendering into it changes nothing: same intrinsics as K_source and an identity
    /// pose (within tol_m in translation and tol_rad in rotation).
    bool IsIdentity(const PinholeIntrinsics& K_source,
                    double tol_m = 1e-9,
                    double tol_rad = 1e-9) const;
};

/// The off-axis camera at eye_in_screen_m that sees the scene through the screen: its axes are
/// the screen's (x right, y down, z into the scene), its image plane the screen plane and its
/// pixel grid the screen's, so that pixel (u, v)'s ray passes through the centre of screen
/// pixel (u, v). With d = eye z, e = eye x, y:
///   fx = d W_px / W_m, fy = d H_px / H_m,
///   cx = W_px / 2 - 0.5 + e_x W_px / W_m, cy = H_px / 2 - 0.5 - e_y H_px / H_m.
/// @throws vantage::InvalidArgument if the screen is invalid or the eye is not finite, on the
///         screen plane or behind it (z <= 0), with the eye position in the message.
VirtualCamera ScreenViewCamera(const ScreenModel& screen, const Eigen::Vector3d& eye_in_screen_m);

/// Explicit mode: render into any camera K_target whose pose is world_from_target, the source
/// being at world_from_source (evaluation renders into another real frame).
/// @throws vantage::InvalidArgument if K_target is invalid or a pose is not rigid.
VirtualCamera ExplicitCamera(const PinholeIntrinsics& K_target,
                             const Pose& world_from_source,
                             const Pose& world_from_target);

/// The point of the screen plane that screen pixel coordinates (u, v) denote (pixel-centre
/// convention: (0, 0) is the centre of the top-left pixel, (-0.5, -0.5) the display's corner).
Eigen::Vector3d ScreenPoint(const ScreenModel& screen, double u, double v);

}  // namespace vantage
