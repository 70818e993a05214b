// Replica in the NICE-SLAM layout: results/frameNNNNNN.jpg, results/depthNNNNNN.png, traj.txt
// (one row-major 4x4 camera-to-world per line), cam_params.json in the folder or its parent.
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>

#include <nlohmann/json.hpp>

#include "datasets/internal/parse.h"
#include "datasets/internal/readers_impl.h"

namespace vantage::internal {
namespace fs = std::filesystem;

Sequence ReadReplica(const std::string& root, const ReaderOptions& options) {
    const fs::path r(root);
    Sequence seq;
    seq.nominal_timestamps = true;

    const std::string cam = FindInFolderOrParent(root, "cam_params.json");
    if (cam.empty()) throw IoError(root, "no cam_params.json in the folder or its parent");
    PinholeIntrinsics K;
    double scale = 0;
    try {
        std::ifstream in(cam);
        const auto j = nlohmann::json::parse(in).at("camera");
        K.width = j.at("w").get<int>();
        K.height = j.at("h").get<int>();
        K.fx = j.at("fx").get<float>();
        K.fy = j.at("fy").get<float>();
        K.cx = j.at("cx").get<float>();
        K.cy = j.at("cy").get<float>();
        scale = j.at("scale").get<double>();
    } catch (const nlohmann::json::exception& e) {
        throw IoError(cam, std::string("malformed cam_params.json: ") + e.what());
    }
    seq.depth_K = seq.color_K = OverrideIntrinsics(options, K);
    seq.depth_encoding.kind = DepthEncoding::Kind::kScaled;
    seq.depth_encoding.units_per_m = options.depth_scale > 0 ? options.depth_scale : scale;
    seq.notes.push_back("intrinsics and depth scale from " + cam);

    std::map<long long, std::string> color, depth;
    const std::regex re(R"((frame|depth)(\d+)\.(jpg|png))");
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(r / "results", ec)) {
        std::smatch m;
        const std::string name = e.path().filename().string();
        if (!std::regex_match(name, m, re)) continue;
        (m[1].str() == "frame" ? color : depth)[std::stoll(m[2].str())] = e.path().string();
    }
    for (const auto& [i, p] : depth) {
        seq.depth.push_back({NominalTimestamp(i, options.period_s), p});
    }
    for (const auto& [i, p] : color) {
        seq.color.push_back({NominalTimestamp(i, options.period_s), p});
    }
    // Replica's rendered depth is exact: it is its own ground truth (colour camera = depth's).
    seq.gt_depth = seq.depth;
    seq.gt_depth_encoding = seq.depth_encoding;

    const std::string traj = (r / "traj.txt").string();
    LineReader reader(traj);
    std::vector<TimedPose> poses;
    std::vector<std::string> tok;
    long long index = 0;
    while (reader.NextTokens(tok)) {
        if (tok.size() != 16) reader.Fail("expected 16 numbers (a row-major 4x4)");
        double m[16];
        for (int k = 0; k < 16; ++k) {
            if (!ParseFiniteDouble(tok[k], &m[k])) {
                reader.Fail("bad or non-finite number '" + tok[k] + "'");
            }
        }
        poses.push_back({NominalTimestamp(index++, options.period_s),
                         PoseFromRowMajor4x4(m, traj, reader.line())});
    }
    seq.trajectory = Trajectory(std::move(poses));
    return seq;
}

}  // namespace vantage::internal
