#pragma once
/// @file
/// The one place vantage hands image files to OpenCV's decoders. The header is checked first,
/// so that a corrupt or hostile file claiming a huge image is a clear IoError instead of a
/// multi-gigabyte allocation, and OpenCV's exceptions become IoErrors naming the file.

#include <string>

#include <opencv2/core.hpp>

namespace vantage::internal {

/// The largest image vantage decodes: 2^25 pixels (8K UHD, 7680 x 4320, fits).
constexpr long long kMaxImagePixels = 1LL << 25;

/// The image size in the file's header, without decoding the pixels. Knows the formats vantage
/// reads: PNG, JPEG, PNM (PBM/PGM/PPM, P1-P6), TIFF and BMP.
/// @throws vantage::IoError if the file cannot be read, is in another format, has a malformed
///         header, or claims an empty image or more than kMaxImagePixels pixels.
cv::Size ReadImageHeaderSize(const std::string& path);

/// cv::imread(path, flags) after ReadImageHeaderSize's checks. Never returns an empty Mat.
/// @throws vantage::IoError if the file does not exist, fails those checks, or cannot be
///         decoded (truncated or corrupt).
cv::Mat DecodeImageFile(const std::string& path, int flags);

/// The same into *out, reusing its buffer where the decoder can (see DecodePng): for a
/// per-thread scratch Mat that is converted, not kept.
void DecodeImageFile(const std::string& path, int flags, cv::Mat* out);

}  // namespace vantage::internal
