// 7-Scenes / 3DMatch frame folders: frame-XXXXXX.{color.jpg|color.png,depth.png,pose.txt}.
#include <filesystem>
#include <map>
#include <regex>

#include "datasets/internal/parse.h"
#include "datasets/internal/readers_impl.h"

namespace vantage::internal {
namespace fs = std::filesystem;

Sequence ReadFrames(const std::string& root, const ReaderOptions& options) {
    struct Files {
        std::string color, depth, pose;
    };
    std::map<long long, Files> frames;  // by frame number
    const std::regex re(R"(frame-(\d+)\.(color\.jpg|color\.png|depth\.png|pose\.txt))");
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(root, ec)) {
        const std::string name = e.path().filename().string();
        std::smatch m;
        if (!std::regex_match(name, m, re)) continue;
        Files& f = frames[ParseFrameNumber(m[1].str(), e.path().string())];
        const std::string kind = m[2].str();
        if (kind == "depth.png") f.depth = e.path().string();
        else if (kind == "pose.txt") f.pose = e.path().string();
        else if (f.color.empty() || kind == "color.png") f.color = e.path().string();  // lossless wins
    }
    if (frames.empty()) throw IoError(root, "no frame-XXXXXX.depth.png files");

    Sequence seq;
    seq.nominal_timestamps = true;
    seq.depth_encoding.kind = DepthEncoding::Kind::kScaled;
    seq.depth_encoding.units_per_m = options.depth_scale > 0 ? options.depth_scale : 1000.0;
    seq.depth_encoding.invalid_value = 65535;  // 7-Scenes' invalid marker, besides 0
    std::vector<TimedPose> poses;
    int missing_pose = 0;
    for (const auto& [index, f] : frames) {
        const Timestamp t = NominalTimestamp(index, options.period_s);
        if (!f.depth.empty()) seq.depth.push_back({t, f.depth});
        if (!f.color.empty()) seq.color.push_back({t, f.color});
        if (!f.pose.empty()) {
            poses.push_back({t, ReadPoseMatrixFile(f.pose)});
        } else {
            ++missing_pose;
        }
    }
    if (missing_pose > 0) {
        seq.notes.push_back(std::to_string(missing_pose) + " frames have no pose.txt");
    }
    seq.trajectory = Trajectory(std::move(poses));
    if (seq.depth.empty()) throw IoError(root, "no frame-XXXXXX.depth.png files");

    const cv::Size size = ImageSize(seq.depth.front().path);
    if (!options.intrinsics_file.empty()) {
        seq.depth_K = ReadIntrinsicsFile(options.intrinsics_file, size.width, size.height);
        seq.notes.push_back("intrinsics from " + options.intrinsics_file);
    } else {
        const std::string file = FindInFolderOrParent(root, "camera-intrinsics.txt");
        if (file.empty()) {
            throw IoError(root, "no camera-intrinsics.txt in the folder or its parent "
                                "(pass --intrinsics FILE)");
        }
        seq.depth_K = ReadIntrinsicsMatrixFile(file, size.width, size.height);
        seq.notes.push_back("intrinsics from " + file);
    }
    seq.color_K = seq.depth_K;
    if (!seq.color.empty() && ImageSize(seq.color.front().path) != size) {
        // 7-Scenes colour and depth share a size; a differing one needs its own calibration.
        throw IoError(seq.color.front().path, "colour size differs from depth size");
    }
    // 3DMatch/SUN3D frames are registered; 7-Scenes colour is only approximately aligned
    // (SOURCE.txt: 10-20 px at edges) and comes with no calibration of its own.
    seq.notes.push_back("colour taken as registered to depth (one camera for both)");
    return seq;
}

}  // namespace vantage::internal
