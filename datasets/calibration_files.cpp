#include "datasets/calibration_files.h"

#include "datasets/internal/parse.h"

namespace vantage {

Pose ReadPoseFile(const std::string& path) { return internal::ReadPoseMatrixFile(path); }

PinholeIntrinsics ReadCameraFile(const std::string& path, int width, int height) {
    return internal::ReadIntrinsicsFile(path, width, height);
}

}  // namespace vantage
