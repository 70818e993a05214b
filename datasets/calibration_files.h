#pragma once
/// @file
/// Calibration and pose files a user hands to the CLI (e.g. `vantage dibr --target-pose FILE
/// --target-intrinsics FILE`): the same parsers the dataset readers use.

#include <string>

#include "datasets/types.h"

namespace vantage {

/// A 4x4 row-major rigid transform in a text file (7-Scenes / 3DMatch `frame-*.pose.txt`
/// style), returned as world_from_cam.
/// @throws vantage::IoError on a missing or malformed file or a non-rigid matrix.
Pose ReadPoseFile(const std::string& path);

/// Pinhole intrinsics from an Open3D PinholeCameraIntrinsic JSON, or from a 3x3 camera matrix in
/// a text file (whose image size is then width x height).
/// @throws vantage::IoError on a missing or malformed file.
PinholeIntrinsics ReadCameraFile(const std::string& path, int width, int height);

}  // namespace vantage
