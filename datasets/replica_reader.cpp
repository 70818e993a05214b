// Replica in the NICE-SLAM layout: results/frameNNNNNN.jpg, results/depthNNNNNN.png, traj.txt
// (one row-major 4x4 camera-to-world per line), cam_params.json in the folder or its parent.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <sstream>

#include <nlohmann/json.hpp>

#include "datasets/internal/parse.h"
#include "datasets/internal/readers_impl.h"

namespace vantage::internal {
namespace fs = std::filesystem;

void ParseReplicaCamParams(const std::string& text, const std::string& name, PinholeIntrinsics* K,
                           double* depth_scale) {
    try {
        const auto j = nlohmann::json::parse(text).at("camera");
        K->width = CheckedImageSide(j.at("w").get<double>(), name, "w");
        K->height = CheckedImageSide(j.at("h").get<double>(), name, "h");
        K->fx = CheckedFloat(j.at("fx").get<double>(), name, "fx");
        K->fy = CheckedFloat(j.at("fy").get<double>(), name, "fy");
        K->cx = CheckedFloat(j.at("cx").get<double>(), name, "cx");
        K->cy = CheckedFloat(j.at("cy").get<double>(), name, "cy");
        *depth_scale = j.at("scale").get<double>();
        if (!std::isfinite(*depth_scale)) throw IoError(name, "scale is not finite");
    } catch (const nlohmann::json::exception& e) {
        throw IoError(name, std::string("malformed cam_params.json: ") + e.what());
    }
}

Trajectory ParseReplicaTrajectory(LineReader& reader, double period_s) {
    const std::string& traj = reader.path();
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
        poses.push_back({NominalTimestamp(index++, period_s),
                         PoseFromRowMajor4x4(m, traj, reader.line())});
    }
    return Trajectory(std::move(poses));
}

Sequence ReadReplica(const std::string& root, const ReaderOptions& options) {
    const fs::path r(root);
    Sequence seq;
    seq.nominal_timestamps = true;

    const std::string cam = FindInFolderOrParent(root, "cam_params.json");
    if (cam.empty()) throw IoError(root, "no cam_params.json in the folder or its parent");
    PinholeIntrinsics K;
    double scale = 0;
    {
        std::ifstream in(cam, std::ios::binary);
        if (!in) throw IoError(cam, "cannot open the file");
        std::stringstream text;
        text << in.rdbuf();
        ParseReplicaCamParams(text.str(), cam, &K, &scale);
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
        const long long number = ParseFrameNumber(m[2].str(), e.path().string());
        (m[1].str() == "frame" ? color : depth)[number] = e.path().string();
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

    LineReader reader((r / "traj.txt").string());
    seq.trajectory = ParseReplicaTrajectory(reader, options.period_s);
    return seq;
}

}  // namespace vantage::internal
