// Camera JSON files: Open3D's PinholeCameraIntrinsic (Redwood, `--intrinsics x.json`, TUM
// camera.json) and Replica's cam_params.json. Both parsers see every input.
#include "datasets/internal/readers_impl.h"
#include "tests/fuzz/fuzz_target.h"
#include "tests/fuzz/sanity.h"

VANTAGE_FUZZ_TARGET(camera_json) {
    const std::string text = vantage::fuzz::AsString(data, size);
    try {
        const vantage::PinholeIntrinsics K =
                vantage::internal::ParseOpen3dCameraJson(text, "camera.json");
        vantage::fuzz::CheckFinite(K);
        VANTAGE_FUZZ_CHECK(K.width > 0 && K.height > 0);
    } catch (const vantage::Error&) {
    }
    try {
        vantage::PinholeIntrinsics K;
        double scale = 0;
        vantage::internal::ParseReplicaCamParams(text, "cam_params.json", &K, &scale);
        vantage::fuzz::CheckFinite(K);
        VANTAGE_FUZZ_CHECK(K.width > 0 && K.height > 0);
        VANTAGE_FUZZ_CHECK(std::isfinite(scale));
    } catch (const vantage::Error&) {
    }
    return 0;
}
