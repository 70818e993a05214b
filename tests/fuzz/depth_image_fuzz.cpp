// Depth image decoding (ReadDepthImage on top of OpenCV): 16-bit scaled depth with 7-Scenes'
// second invalid code, 32-bit float metres, and the readers' ImageSize probe.
#include "datasets/image_io.h"
#include "datasets/internal/readers_impl.h"
#include "tests/fuzz/fuzz_target.h"

namespace {

void CheckDepth(const vantage::DepthImage& d) {
    VANTAGE_FUZZ_CHECK(!d.empty());
    for (int v = 0; v < d.rows; ++v) {
        for (int u = 0; u < d.cols; ++u) {
            VANTAGE_FUZZ_CHECK(d(v, u) == 0.f || vantage::IsValidDepth(d(v, u)));
        }
    }
}

}  // namespace

VANTAGE_FUZZ_TARGET(depth_image) {
    const vantage::fuzz::TempFile file(data, size, ".png");
    vantage::DepthEncoding scaled;
    scaled.units_per_m = 1000.0;
    scaled.invalid_value = 65535;
    vantage::DepthEncoding metres;
    metres.kind = vantage::DepthEncoding::Kind::kFloatMeters;
    for (const auto& encoding : {scaled, metres}) {
        try {
            CheckDepth(vantage::ReadDepthImage(file.path(), encoding));
        } catch (const vantage::Error&) {
        }
    }
    try {
        const cv::Size s = vantage::internal::ImageSize(file.path());
        VANTAGE_FUZZ_CHECK(s.width > 0 && s.height > 0);
    } catch (const vantage::Error&) {
    }
    return 0;
}
