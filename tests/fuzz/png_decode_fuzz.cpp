// The fast PNG decoder against OpenCV on the same bytes: whenever it decodes, it must give
// OpenCV's result bit for bit (OpenCV may still fail where it decodes: the check is one-way).
// Each input is tried as it is and with every chunk's CRC recomputed, so that mutations reach
// the inflater and the row filters instead of stopping at a CRC mismatch.
#include <libdeflate.h>

#include <opencv2/imgcodecs.hpp>
#include <vector>

#include "datasets/internal/png_decode.h"
#include "tests/fuzz/fuzz_target.h"

namespace {

std::uint32_t Be32(const std::uint8_t* p) {
    return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) |
           p[3];
}

/// The bytes with the CRC of every complete chunk after the signature made to match.
std::vector<std::uint8_t> WithFixedCrcs(const std::uint8_t* data, std::size_t size) {
    std::vector<std::uint8_t> b(data, data + size);
    std::size_t pos = 8;
    while (pos + 12 <= b.size()) {
        const std::uint32_t len = Be32(&b[pos]);
        if (len > b.size() - pos - 12) break;
        const auto crc = static_cast<std::uint32_t>(libdeflate_crc32(0, &b[pos + 4], len + 4));
        for (int k = 0; k < 4; ++k)
            b[pos + 8 + len + k] = static_cast<std::uint8_t>(crc >> (24 - 8 * k));
        pos += 12 + static_cast<std::size_t>(len);
    }
    return b;
}

void Check(const std::uint8_t* data, std::size_t size) {
    const int all_flags[] = {cv::IMREAD_ANYDEPTH | cv::IMREAD_GRAYSCALE, cv::IMREAD_COLOR,
                             cv::IMREAD_UNCHANGED, cv::IMREAD_GRAYSCALE};
    for (const int flags : all_flags) {
        const std::optional<cv::Mat> fast = vantage::internal::DecodePng(data, size, flags);
        if (!fast) continue;
        VANTAGE_FUZZ_CHECK(!fast->empty() && fast->isContinuous());
        // Only now is OpenCV given the bytes: the fast decoder has checked the size limit.
        cv::Mat ref;
        try {
            ref = cv::imdecode(
                cv::Mat(1, static_cast<int>(size), CV_8U, const_cast<std::uint8_t*>(data)), flags);
        } catch (const cv::Exception&) {
        }
        if (ref.empty()) continue;
        VANTAGE_FUZZ_CHECK(ref.type() == fast->type() && ref.size() == fast->size());
        VANTAGE_FUZZ_CHECK(cv::norm(ref, *fast, cv::NORM_INF) == 0);
    }
}

}  // namespace

VANTAGE_FUZZ_TARGET(png_decode) {
    Check(data, size);
    const std::vector<std::uint8_t> fixed = WithFixedCrcs(data, size);
    Check(fixed.data(), fixed.size());
    return 0;
}
