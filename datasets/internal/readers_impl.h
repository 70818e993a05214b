#pragma once
/// @file
/// One function per dataset format; OpenSequence dispatches to them.

#include <string>

#include "datasets/readers.h"

namespace vantage::internal {

Sequence ReadTum(const std::string& root, const ReaderOptions& options);
Sequence ReadFrames(const std::string& root, const ReaderOptions& options);
Sequence ReadRedwood(const std::string& root, const ReaderOptions& options);
Sequence ReadReplica(const std::string& root, const ReaderOptions& options);
Sequence ReadMiddlebury(const std::string& root, const ReaderOptions& options);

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
