#pragma once
/// @file
/// A recorded RGB-D sequence: depth stream and colour stream kept apart, each with its own
/// timestamps, plus the trajectory, so that synchronization is an explicit step (on the Tango
/// tablet depth arrives later than colour). Images are read lazily, one frame at a time.

#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "datasets/image_io.h"
#include "datasets/sync.h"
#include "datasets/trajectory.h"
#include "datasets/types.h"

namespace vantage {

/// One image of a stream: its capture time and absolute file path.
struct StreamItem {
    Timestamp t = 0;
    std::string path;
};

/// A sequence as the readers produce it. A plain description (public data) plus lazy loading;
/// copying it copies file lists, not pixels. Thread-safe for concurrent const use.
struct Sequence {
    std::string format;  // reader that produced it: "tum", "frames", "redwood", "replica", ...
    std::string root;    // folder it was read from

    PinholeIntrinsics depth_K;  // depth camera
    PinholeIntrinsics color_K;  // colour camera (equal to depth_K when registered)
    Pose color_from_depth = Pose::Identity();  // extrinsics; identity when registered
    DepthEncoding depth_encoding;

    std::vector<StreamItem> depth;     // sorted by t
    std::vector<StreamItem> color;     // sorted by t
    std::vector<StreamItem> gt_depth;  // exact depth in the colour camera, sorted by t; may be empty
    DepthEncoding gt_depth_encoding;

    Trajectory trajectory;  // world_from_cam of the DEPTH camera
    Timestamp max_pose_gap_ns = 0;  // interpolation refuses to bridge larger gaps; 0 = no limit
    bool nominal_timestamps = false;  // true when t = frame index x a nominal period
    std::vector<std::string> notes;    // facts a user should know (presets used, conventions)

    /// Depth of frame i in metres.
    /// @throws vantage::IoError if the file is unreadable or its size differs from depth_K.
    DepthImage ReadDepth(std::size_t i) const;
    /// Colour of frame i, BGR8.
    /// @throws vantage::IoError if the file is unreadable or its size differs from color_K.
    ColorImage ReadColor(std::size_t i) const;
    /// Ground-truth depth i (colour camera), metres.
    /// @throws vantage::IoError as ReadDepth.
    DepthImage ReadGtDepth(std::size_t i) const;

    /// world_from_cam of the depth camera at t; std::nullopt outside the trajectory.
    std::optional<Pose> DepthPoseAt(Timestamp t) const;
    /// world_from_cam of the colour camera at t; std::nullopt outside the trajectory.
    std::optional<Pose> ColorPoseAt(Timestamp t) const;

    /// Depth frame i with its pose; std::nullopt when the trajectory does not cover it (the
    /// frame is dropped, never given a made-up pose).
    /// @throws vantage::IoError as ReadDepth.
    std::optional<DepthFrame> LoadDepthFrame(std::size_t i) const;
    /// Colour frame i with its pose; std::nullopt when the trajectory does not cover it.
    /// @throws vantage::IoError as ReadColor.
    std::optional<ColorFrame> LoadColorFrame(std::size_t i) const;

    std::vector<Timestamp> DepthTimestamps() const;
    std::vector<Timestamp> ColorTimestamps() const;
    /// Depth-colour pairs by nearest timestamp (TUM associate.py); first = depth index.
    std::vector<Association> AssociateDepthToColor(Timestamp max_dt_ns) const;
};

}  // namespace vantage
