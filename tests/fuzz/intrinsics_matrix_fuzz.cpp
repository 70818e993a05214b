// 3x3 camera matrices: 7-Scenes / 3DMatch camera-intrinsics.txt and `--intrinsics FILE`.
#include <sstream>

#include "datasets/internal/parse.h"
#include "tests/fuzz/fuzz_target.h"
#include "tests/fuzz/sanity.h"

VANTAGE_FUZZ_TARGET(intrinsics_matrix) {
    std::istringstream in(vantage::fuzz::AsString(data, size));
    try {
        const vantage::PinholeIntrinsics K =
                vantage::internal::ParseIntrinsicsMatrix(in, "camera-intrinsics.txt", 640, 480);
        vantage::fuzz::CheckFinite(K);
        VANTAGE_FUZZ_CHECK(K.width == 640 && K.height == 480);
    } catch (const vantage::Error&) {
    }
    return 0;
}
