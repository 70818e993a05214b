// Colour image decoding (ReadColorImage on top of OpenCV: grey expanded, alpha dropped,
// 16-bit scaled to 8-bit).
#include "datasets/image_io.h"
#include "tests/fuzz/fuzz_target.h"

VANTAGE_FUZZ_TARGET(color_image) {
    const vantage::fuzz::TempFile file(data, size, ".jpg");
    try {
        const vantage::ColorImage c = vantage::ReadColorImage(file.path());
        VANTAGE_FUZZ_CHECK(!c.empty() && c.type() == CV_8UC3);
    } catch (const vantage::Error&) {
    }
    return 0;
}
