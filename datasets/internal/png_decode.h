#pragma once
/// @file
/// A fast decoder for the PNG encodings RGB-D datasets use, with OpenCV as the fallback.
///
/// Depth and colour frames are almost always non-interlaced 16-bit grey or 8-bit RGB PNGs, and
/// decoding them was the largest cost of reading a sequence: OpenCV's libpng path inflates
/// through zlib. This decoder parses the chunks itself, inflates the image data with libdeflate
/// (Debian's libdeflate0, two to three times zlib's speed) and undoes the row filters. It
/// returns the same Mat as cv::imdecode(bytes, flags), bit for bit, or nothing; then the caller
/// decodes with OpenCV, whose messages and rules apply. "Nothing" covers every case this
/// decoder does not reproduce exactly: other colour types and depths, interlacing, ancillary
/// chunks that may change the pixels (gAMA, sRGB, iCCP, sBIT, tRNS, eXIf, ...), flags other
/// than those below, and any malformed, truncated or corrupt stream (a CRC or Adler-32 mismatch,
/// too much or too little data, a bad filter type).

#include <cstddef>
#include <cstdint>
#include <opencv2/core.hpp>
#include <optional>

namespace vantage::internal {

/// Per-thread scratch buffers larger than this are released after use rather than kept for the
/// next frame (a frame of a few megapixels stays well below it).
constexpr std::size_t kKeptScratchBytes = std::size_t{64} << 20;

/// Copies `bytes` bytes of 3-byte pixels from in to out with the first and third byte of each
/// swapped: PNG's RGB to OpenCV's BGR and back (the swap is its own inverse).
inline void SwapRedBlue(const std::uint8_t* in, std::uint8_t* out, std::size_t bytes) {
    for (std::size_t i = 0; i + 2 < bytes; i += 3) {
        out[i] = in[i + 2];
        out[i + 1] = in[i + 1];
        out[i + 2] = in[i];
    }
}

/// Decodes a whole PNG file held in memory, as cv::imdecode(bytes, flags) would, for:
///   - 8- or 16-bit greyscale with cv::IMREAD_UNCHANGED or cv::IMREAD_ANYDEPTH (with or
///     without cv::IMREAD_GRAYSCALE, which is 0): CV_8UC1 or CV_16UC1; 8-bit greyscale also
///     with cv::IMREAD_GRAYSCALE alone;
///   - 8-bit RGB with cv::IMREAD_COLOR or cv::IMREAD_UNCHANGED: CV_8UC3 in BGR order;
/// at most kMaxImagePixels pixels. std::nullopt for anything else (see the file comment).
/// Thread-safe; scratch buffers are per thread.
std::optional<cv::Mat> DecodePng(const std::uint8_t* bytes, std::size_t size, int flags);

/// The same into *out, whose buffer is reused when its size and type already match (so that a
/// caller decoding frame after frame into one scratch Mat does not fault in fresh pages each
/// time; the buffer must not be shared with a Mat the caller still reads). False (and *out
/// unspecified) where the other returns std::nullopt.
bool DecodePng(const std::uint8_t* bytes, std::size_t size, int flags, cv::Mat* out);

}  // namespace vantage::internal
