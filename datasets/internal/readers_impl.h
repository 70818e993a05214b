#pragma once
/// @file
/// One function per dataset format; OpenSequence dispatches to them.

#include <string>
#include <utility>
#include <vector>

#include "datasets/internal/parse.h"
#include "datasets/readers.h"

namespace vantage::internal {

Sequence ReadTum(const std::string& root, const ReaderOptions& options);
Sequence ReadFrames(const std::string& root, const ReaderOptions& options);
Sequence ReadRedwood(const std::string& root, const ReaderOptions& options);
Sequence ReadReplica(const std::string& root, const ReaderOptions& options);
Sequence ReadMiddlebury(const std::string& root, const ReaderOptions& options);

// Parsing cores of the text formats, on a LineReader over a file or any stream (the fuzz
// targets in tests/fuzz feed them bytes). Every failure is a vantage::IoError naming
// reader.path() and the line.

/// A TUM "timestamp filename" list (rgb.txt, depth.txt); paths are joined to root and, when
/// require_files is set, must exist.
std::vector<StreamItem> ParseTumList(LineReader& reader, const std::string& root,
                                     bool require_files);
/// A TUM groundtruth.txt ("t tx ty tz qx qy qz qw"); flip_y mirrors camera and world in y.
Trajectory ParseTumTrajectory(LineReader& reader, bool flip_y);
/// Redwood .log: per frame a metadata line "id id n" then 4 rows of a 4x4 camera-to-world.
std::vector<std::pair<long long, Pose>> ParseRedwoodLog(LineReader& reader);
/// The trajectory of a parsed .log at nominal timestamps id * period_s; `name` is the file.
Trajectory RedwoodTrajectory(const std::vector<std::pair<long long, Pose>>& log,
                             double period_s, const std::string& name);
/// Replica / NICE-SLAM traj.txt: one row-major 4x4 camera-to-world per line.
Trajectory ParseReplicaTrajectory(LineReader& reader, double period_s);
/// Replica's cam_params.json ({"camera": {w, h, fx, fy, cx, cy, scale}}); `text` is its content.
void ParseReplicaCamParams(const std::string& text, const std::string& name, PinholeIntrinsics* K,
                           double* depth_scale);

/// The frame number in a file name such as frame-000042.depth.png (digits only, as matched by
/// the reader's regex). @throws vantage::IoError naming the file when it has more than 12 digits
/// (std::stoll would throw std::out_of_range).
long long ParseFrameNumber(const std::string& digits, const std::string& file);

/// Nominal timestamp of frame index i.
Timestamp NominalTimestamp(long long index, double period_s);
/// Throws IoError(file) unless path is an existing regular file.
void RequireFile(const std::string& path, const std::string& listed_in, int line);
/// Image size of an image file (decodes it once).
cv::Size ImageSize(const std::string& path);
/// First existing file among folder/name and folder/../name, or "".
std::string FindInFolderOrParent(const std::string& folder, const std::string& name);
/// Applies options.intrinsics_file if set (keeps width/height of `fallback` for a 3x3 file).
PinholeIntrinsics OverrideIntrinsics(const ReaderOptions& options, PinholeIntrinsics K);
/// Final checks shared by all readers: non-empty streams, valid intrinsics, sorted streams.
void FinishSequence(Sequence& seq);

}  // namespace vantage::internal
