// Middlebury rectified stereo: viewN.png or imN.png with dispN.png|pgm ground-truth disparity.
// The lower-numbered view of the GT pair is frame 0 at the origin, the other is frame 1 at +B
// along x; other views follow as frames 2, 3, ... in view order, placed on the same equal
// spacing (the views of a Middlebury set are equally spaced along x).
#include <algorithm>
#include <filesystem>
#include <map>
#include <regex>

#include "datasets/internal/parse.h"
#include "datasets/internal/readers_impl.h"

namespace vantage::internal {
namespace fs = std::filesystem;

Sequence ReadMiddlebury(const std::string& root, const ReaderOptions& options) {
    std::map<int, std::string> images, disps;
    const std::regex re(R"((view|im|disp)(\d+)\.(png|pgm|ppm))");
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(root, ec)) {
        std::smatch m;
        const std::string name = e.path().filename().string();
        if (!std::regex_match(name, m, re)) continue;
        const long long number = ParseFrameNumber(m[2].str(), e.path().string());
        if (number > 1'000'000) throw IoError(e.path().string(), "view number out of range");
        const int view = static_cast<int>(number);
        if (m[1].str() == "disp") {
            disps[view] = e.path().string();
        } else if (m[3].str() != "pgm" && (images.count(view) == 0 || m[3].str() == "png")) {
            images[view] = e.path().string();
        }
    }
    if (disps.size() < 2) {
        throw IoError(root, "Middlebury needs ground-truth disparity for two views "
                            "(dispN.png|pgm), found " + std::to_string(disps.size()));
    }
    const int v0 = disps.begin()->first, v1 = disps.rbegin()->first;
    for (const auto& [v, p] : disps) {
        if (images.count(v) == 0) {
            throw IoError(p, "no image (imN.png or viewN.png) for this disparity map");
        }
    }
    // Frame order: the GT pair first, then the remaining views.
    std::vector<int> order = {v0, v1};
    for (const auto& [v, p] : images) {
        if (v != v0 && v != v1) order.push_back(v);
    }

    const cv::Size size = ImageSize(images.at(v0));
    Sequence seq;
    seq.nominal_timestamps = true;
    const double f = options.focal_px > 0 ? options.focal_px : size.width;
    seq.depth_K = {static_cast<float>(f), static_cast<float>(f),
                   static_cast<float>((size.width - 1) * 0.5),
                   static_cast<float>((size.height - 1) * 0.5), size.width, size.height};
    seq.depth_K = OverrideIntrinsics(options, seq.depth_K);
    seq.color_K = seq.depth_K;
    seq.depth_encoding.kind = DepthEncoding::Kind::kDisparity;
    seq.depth_encoding.disparity_scale = options.disparity_scale;
    seq.depth_encoding.focal_baseline_px_m = seq.depth_K.fx * options.baseline_m;
    if (options.focal_px <= 0) {
        seq.notes.push_back("no --focal: nominal focal length = image width (" +
                            std::to_string(size.width) + " px); depth scale is nominal");
    }

    std::vector<TimedPose> poses;
    for (std::size_t i = 0; i < order.size(); ++i) {
        const int v = order[i];
        const Timestamp t = NominalTimestamp(static_cast<long long>(i), options.period_s);
        seq.color.push_back({t, images.at(v)});
        if (disps.count(v)) seq.depth.push_back({t, disps.at(v)});
        Pose pose = Pose::Identity();
        pose.translation().x() = options.baseline_m * (v - v0) / static_cast<double>(v1 - v0);
        poses.push_back({t, pose});
    }
    std::sort(poses.begin(), poses.end(),
              [](const TimedPose& a, const TimedPose& b) { return a.t < b.t; });
    seq.trajectory = Trajectory(std::move(poses));
    return seq;
}

}  // namespace vantage::internal
