#pragma once
/// @file
/// Opening RGB-D datasets: the format is detected from the folder, or forced.

#include <string>
#include <vector>

#include "datasets/sequence.h"

namespace vantage {

enum class DatasetFormat {
    kAuto,        // detect from the folder's files
    kTum,         // TUM RGB-D and ICL-NUIM's TUM variant: rgb.txt, depth.txt, groundtruth.txt
    kFrames,      // 7-Scenes / 3DMatch: frame-XXXXXX.{color.jpg|color.png,depth.png,pose.txt}
    kRedwood,     // Redwood / Open3D: color/, depth/, rgbd.match, trajectory.log, camera JSON
    kReplica,     // Replica in the NICE-SLAM layout: results/, traj.txt, cam_params.json
    kMiddlebury,  // Middlebury rectified stereo: imN.png|viewN.png + dispN.png|pgm
};

/// "auto", "tum", "frames", "redwood", "replica", "middlebury".
std::string ToString(DatasetFormat format);
/// Inverse of ToString; also accepts "7scenes", "3dmatch", "icl", "open3d", "nice-slam".
/// @throws vantage::InvalidArgument on an unknown name.
DatasetFormat ParseDatasetFormat(const std::string& name);

/// Reader options; every subcommand that takes a DATASET accepts them.
struct ReaderOptions {
    DatasetFormat format = DatasetFormat::kAuto;
    std::string intrinsics_file;    // overrides the folder's intrinsics (.json Open3D or 3x3 text)
    std::string tum_camera = "auto";  // TUM preset: auto|fr1|fr2|fr3|ros|icl
    double depth_scale = 0;         // stored units per metre; 0 = the format's own
    double period_s = 1.0 / 30.0;   // nominal frame period for folders without timestamps, > 0
    double max_pose_gap_s = 0.5;    // never interpolate a pose across a larger gap; 0 = no limit
    // Middlebury
    double disparity_scale = 4.0;   // stored value per pixel of disparity, > 0
    double focal_px = 0;            // focal length, px; 0 = nominal (the image width)
    double baseline_m = 0.1;        // baseline between the GT pair, metres, > 0

    /// @throws vantage::InvalidArgument naming the field.
    void Validate() const;
};

/// The format of the dataset at path, or kAuto when nothing matches.
DatasetFormat DetectFormat(const std::string& path);

/// Opens the dataset at path. A folder whose single sub-folder holds a dataset (e.g.
/// sun3d_studyroom/fragment-1-rgbd-frames) is opened through it. All listed files are checked
/// for existence and every text file is parsed here, so errors surface before any frame is used.
/// @throws vantage::IoError on a missing or malformed file, an unknown format or no frames.
/// @throws vantage::InvalidArgument on bad options.
Sequence OpenSequence(const std::string& path, const ReaderOptions& options = {});

}  // namespace vantage
