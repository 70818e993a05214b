// TUM groundtruth.txt ("t tx ty tz qx qy qz qw"), with and without the ICL-NUIM y flip, and
// interpolation on the result (trajectory.cpp).
#include <sstream>

#include "datasets/internal/readers_impl.h"
#include "tests/fuzz/fuzz_target.h"
#include "tests/fuzz/sanity.h"

VANTAGE_FUZZ_TARGET(tum_trajectory) {
    const std::string text = vantage::fuzz::AsString(data, size);
    for (const bool flip_y : {false, true}) {
        std::istringstream in(text);
        vantage::internal::LineReader reader(in, "groundtruth.txt");
        try {
            vantage::fuzz::CheckTrajectory(vantage::internal::ParseTumTrajectory(reader, flip_y));
        } catch (const vantage::Error&) {
        }
    }
    return 0;
}
