#pragma once
/// @file
/// A fast PNG encoder for the images vantage writes (depth maps, colour views), with OpenCV as
/// the fallback for every other type.
///
/// cv::imwrite's default PNG encoding (libpng, the Sub filter, zlib at level 1 with run-length
/// matching) was about 3 ms of every 320x180 view the stream writes. This encoder uses the same
/// filter and deflates with libdeflate at its level 1, which gives files of about the same
/// size in about two thirds of the time (`vantage bench decode` reports both). The files are
/// plain non-interlaced PNGs (IHDR, one IDAT, IEND) that any reader decodes.

#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

namespace vantage::internal {

/// Encodes a CV_8UC1 or CV_16UC1 image as greyscale or a CV_8UC3 one (BGR, OpenCV's order) as
/// RGB, 8 or 16 bits per sample, into *out (replaced): the pixels cv::imread(..,
/// cv::IMREAD_UNCHANGED) gives back. False, *out unspecified, for any other type or an empty
/// image (the caller writes those with OpenCV). Thread-safe; per-thread scratch buffers.
bool EncodePng(const cv::Mat& image, std::vector<std::uint8_t>* out);

}  // namespace vantage::internal
