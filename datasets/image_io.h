#pragma once
/// @file
/// Image files <-> the data model. Every reader converts to metres / BGR8 once, at load, and
/// every failure names the file.

#include <cstdint>
#include <string>

#include "datasets/atomic_file.h"  // WriteTextFileAtomic, WriteFileAtomic
#include "datasets/types.h"

namespace vantage {

/// How a depth file stores depth.
struct DepthEncoding {
    enum class Kind {
        kScaled,      // uint8/uint16 value = depth_m * units_per_m (TUM: 5000, mm: 1000)
        kDisparity,   // uint8/uint16 value = disparity_px * disparity_scale; depth = fB / disparity
        kFloatMeters  // 32-bit float TIFF in metres (vantage's exact ground truth)
    };
    Kind kind = Kind::kScaled;
    double units_per_m = 1000.0;     // kScaled: stored units per metre, > 0
    std::uint32_t invalid_value = 0;  // kScaled/kDisparity: a second invalid code besides 0
                                      // (7-Scenes: 65535); 0 = none
    double disparity_scale = 1.0;    // kDisparity: stored value per pixel of disparity, > 0
    double focal_baseline_px_m = 0;  // kDisparity: focal length (px) x baseline (m), > 0

    /// @throws vantage::InvalidArgument on a non-positive or non-finite scale.
    void Validate() const;
};

/// Reads a depth image and converts it to metres (0 = invalid, never NaN).
/// @throws vantage::IoError if the file is missing, cannot be decoded, or has a pixel type the
///         encoding does not allow (e.g. an 8-bit colour PNG where 16-bit depth is expected).
DepthImage ReadDepthImage(const std::string& path, const DepthEncoding& encoding);

/// Reads a colour image as BGR8 (grey images are expanded, alpha is dropped).
/// @throws vantage::IoError if the file is missing or cannot be decoded.
ColorImage ReadColorImage(const std::string& path);

/// Writes depth as a 16-bit PNG: value = round(depth_m * units_per_m); invalid and
/// out-of-range values (> 65535 units) become 0. Written to a temporary name and renamed.
/// @throws vantage::IoError if the file cannot be written.
void WriteDepthPng(const std::string& path, const DepthImage& depth_m, double units_per_m);

/// Writes depth as a 32-bit float TIFF in metres (lossless ground truth).
/// @throws vantage::IoError if the file cannot be written.
void WriteDepthTiff(const std::string& path, const DepthImage& depth_m);

/// Writes any 8-bit image through OpenCV (format from the extension), atomically.
/// @throws vantage::IoError if the file cannot be written.
void WriteImage(const std::string& path, const cv::Mat& image);

}  // namespace vantage
