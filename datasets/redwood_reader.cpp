// Redwood / Open3D RGB-D folders: color/, depth/, rgbd.match, trajectory.log, camera JSON.
#include <algorithm>
#include <cmath>
#include <filesystem>

#include "datasets/internal/parse.h"
#include "datasets/internal/readers_impl.h"

namespace vantage::internal {
namespace fs = std::filesystem;

std::vector<std::pair<long long, Pose>> ParseRedwoodLog(LineReader& reader) {
    const std::string& path = reader.path();
    std::vector<std::pair<long long, Pose>> out;
    std::vector<std::string> tok;
    while (reader.NextTokens(tok)) {
        if (tok.size() != 3) reader.Fail("expected a metadata line 'id id n'");
        double id = 0;
        // A frame index: integral, and small enough for a nominal timestamp (2^31 frames at
        // 30 Hz are two years).
        if (!ParseFiniteDouble(tok[0], &id) || id < 0 || id != std::floor(id) ||
            id > 2147483647.0) {
            reader.Fail("bad frame id '" + tok[0] + "'");
        }
        const int meta_line = reader.line();
        double m[16];
        for (int r = 0; r < 4; ++r) {
            if (!reader.NextTokens(tok)) reader.Fail("truncated: a 4x4 matrix row is missing");
            if (tok.size() != 4) reader.Fail("expected 4 numbers in a matrix row");
            for (int c = 0; c < 4; ++c) {
                if (!ParseFiniteDouble(tok[c], &m[4 * r + c])) {
                    reader.Fail("bad or non-finite number '" + tok[c] + "'");
                }
            }
        }
        out.emplace_back(static_cast<long long>(id), PoseFromRowMajor4x4(m, path, meta_line + 1));
    }
    return out;
}

Trajectory RedwoodTrajectory(const std::vector<std::pair<long long, Pose>>& log,
                             double period_s, const std::string& name) {
    std::vector<TimedPose> poses;
    for (const auto& [id, pose] : log) poses.push_back({NominalTimestamp(id, period_s), pose});
    std::sort(poses.begin(), poses.end(),
              [](const TimedPose& a, const TimedPose& b) { return a.t < b.t; });
    try {
        return Trajectory(std::move(poses));
    } catch (const InvalidArgument& e) {
        throw IoError(name, e.what());
    }
}

namespace {

std::vector<std::string> SortedImages(const fs::path& dir) {
    std::vector<std::string> out;
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(dir, ec)) {
        const std::string ext = e.path().extension().string();
        if (e.is_regular_file() && (ext == ".png" || ext == ".jpg" || ext == ".jpeg")) {
            out.push_back(e.path().string());
        }
    }
    std::sort(out.begin(), out.end());
    return out;
}

}  // namespace

Sequence ReadRedwood(const std::string& root, const ReaderOptions& options) {
    const fs::path r(root);
    Sequence seq;
    seq.nominal_timestamps = true;
    seq.depth_encoding.kind = DepthEncoding::Kind::kScaled;
    seq.depth_encoding.units_per_m = options.depth_scale > 0 ? options.depth_scale : 1000.0;

    std::vector<std::pair<std::string, std::string>> pairs;  // depth, colour
    const std::string match = (r / "rgbd.match").string();
    if (fs::exists(match)) {
        LineReader reader(match);
        std::vector<std::string> tok;
        while (reader.NextTokens(tok)) {
            if (tok.size() != 2) reader.Fail("expected 'depth/file color/file'");
            const std::string d = (r / tok[0]).string(), c = (r / tok[1]).string();
            RequireFile(d, match, reader.line());
            RequireFile(c, match, reader.line());
            pairs.emplace_back(d, c);
        }
    } else {
        fs::path color_dir = r / "color";
        if (!fs::is_directory(color_dir)) color_dir = r / "image";
        if (!fs::is_directory(color_dir)) color_dir = r / "rgb";
        const auto depths = SortedImages(r / "depth"), colors = SortedImages(color_dir);
        if (depths.size() != colors.size()) {
            throw IoError(root, "depth/ has " + std::to_string(depths.size()) + " images but " +
                                    color_dir.filename().string() + "/ has " +
                                    std::to_string(colors.size()) + " and there is no rgbd.match");
        }
        for (std::size_t i = 0; i < depths.size(); ++i) pairs.emplace_back(depths[i], colors[i]);
    }
    if (pairs.empty()) throw IoError(root, "no frames");
    for (std::size_t i = 0; i < pairs.size(); ++i) {
        const Timestamp t = NominalTimestamp(static_cast<long long>(i), options.period_s);
        seq.depth.push_back({t, pairs[i].first});
        seq.color.push_back({t, pairs[i].second});
    }

    const std::string log = (r / "trajectory.log").string();
    if (fs::exists(log)) {
        LineReader reader(log);
        seq.trajectory = RedwoodTrajectory(ParseRedwoodLog(reader), options.period_s, log);
    } else {
        seq.notes.push_back("no trajectory.log: frames have no poses");
    }

    const cv::Size size = ImageSize(seq.depth.front().path);
    std::string json;
    for (const fs::path& dir : {r, r.parent_path()}) {
        std::error_code ec;
        std::vector<std::string> candidates;
        for (const auto& e : fs::directory_iterator(dir, ec)) {
            if (e.path().extension() == ".json" && IsOpen3dCameraJson(e.path().string())) {
                candidates.push_back(e.path().string());
            }
        }
        std::sort(candidates.begin(), candidates.end());
        if (!candidates.empty()) {
            json = candidates.front();
            break;
        }
    }
    if (!options.intrinsics_file.empty()) {
        seq.depth_K = ReadIntrinsicsFile(options.intrinsics_file, size.width, size.height);
        seq.notes.push_back("intrinsics from " + options.intrinsics_file);
    } else if (!json.empty()) {
        seq.depth_K = ReadOpen3dCameraJson(json);
        seq.notes.push_back("intrinsics from " + json);
    } else {
        seq.depth_K = {525.f, 525.f, 319.5f, 239.5f, size.width, size.height};
        seq.notes.push_back("no camera JSON: Open3D's PrimeSense default 525/525/319.5/239.5");
    }
    seq.color_K = seq.depth_K;
    return seq;
}

}  // namespace vantage::internal
