// 4x4 row-major pose files: 7-Scenes / 3DMatch frame-XXXXXX.pose.txt and `--target-pose FILE`.
#include <sstream>

#include "datasets/internal/parse.h"
#include "tests/fuzz/fuzz_target.h"
#include "tests/fuzz/sanity.h"

VANTAGE_FUZZ_TARGET(pose_matrix) {
    std::istringstream in(vantage::fuzz::AsString(data, size));
    try {
        vantage::fuzz::CheckRigid(vantage::internal::ParsePoseMatrix(in, "frame-000000.pose.txt"));
    } catch (const vantage::Error&) {
    }
    return 0;
}
