// Middlebury ground-truth disparity maps (dispN.pgm|png) decoded to depth as ReadMiddlebury
// sets them up: nominal focal = image width, baseline 0.1 m, disparity scale 4.
#include "datasets/image_io.h"
#include "datasets/internal/readers_impl.h"
#include "tests/fuzz/fuzz_target.h"

VANTAGE_FUZZ_TARGET(middlebury_disparity) {
    const vantage::fuzz::TempFile file(data, size, ".pgm");
    try {
        const cv::Size s = vantage::internal::ImageSize(file.path());
        VANTAGE_FUZZ_CHECK(s.width > 0 && s.height > 0);
        vantage::DepthEncoding disparity;
        disparity.kind = vantage::DepthEncoding::Kind::kDisparity;
        disparity.disparity_scale = 4.0;
        disparity.focal_baseline_px_m = s.width * 0.1;
        const vantage::DepthImage d = vantage::ReadDepthImage(file.path(), disparity);
        VANTAGE_FUZZ_CHECK(d.size() == s);
        for (int v = 0; v < d.rows; ++v) {
            for (int u = 0; u < d.cols; ++u) {
                VANTAGE_FUZZ_CHECK(d(v, u) == 0.f || vantage::IsValidDepth(d(v, u)));
            }
        }
    } catch (const vantage::Error&) {
    }
    return 0;
}
