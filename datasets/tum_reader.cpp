// TUM RGB-D benchmark format (Sturm et al. 2012) and ICL-NUIM's TUM-compatible variant.
#include <filesystem>

#include "datasets/internal/parse.h"
#include "datasets/internal/readers_impl.h"

namespace vantage::internal {
namespace fs = std::filesystem;

std::vector<StreamItem> ParseTumList(LineReader& reader, const std::string& root,
                                     bool require_files) {
    std::vector<StreamItem> items;
    std::vector<std::string> tok;
    while (reader.NextTokens(tok)) {
        if (tok.size() < 2) reader.Fail("expected 'timestamp filename'");
        StreamItem item;
        if (!ParseSecondsToNanos(tok[0], &item.t)) {
            reader.Fail("bad timestamp '" + tok[0] + "'");
        }
        if (!items.empty() && item.t <= items.back().t) {
            reader.Fail("timestamps must increase (" + tok[0] + " follows " +
                        FormatNanosAsSeconds(items.back().t) + ")");
        }
        item.path = (fs::path(root) / tok[1]).string();
        if (require_files) RequireFile(item.path, reader.path(), reader.line());
        items.push_back(std::move(item));
    }
    return items;
}

Trajectory ParseTumTrajectory(LineReader& reader, bool flip_y) {
    const std::string& path = reader.path();
    std::vector<TimedPose> samples;
    std::vector<std::string> tok;
    // S = diag(1, -1, 1): a camera with fy < 0 is a standard camera in the y-mirrored frame;
    // mirroring the world too (S T S) keeps every pose a proper rotation.
    Eigen::Matrix3d S = Eigen::Vector3d(1, -1, 1).asDiagonal();
    while (reader.NextTokens(tok)) {
        if (tok.size() != 8) reader.Fail("expected 'timestamp tx ty tz qx qy qz qw'");
        TimedPose s;
        if (!ParseSecondsToNanos(tok[0], &s.t)) reader.Fail("bad timestamp '" + tok[0] + "'");
        double v[7];
        for (int i = 0; i < 7; ++i) {
            if (!ParseFiniteDouble(tok[i + 1], &v[i])) {
                reader.Fail("bad or non-finite number '" + tok[i + 1] + "'");
            }
        }
        s.world_from_cam = PoseFromTum(v, path, reader.line());
        if (flip_y) {
            s.world_from_cam.linear() = S * s.world_from_cam.linear() * S;
            s.world_from_cam.translation() = S * s.world_from_cam.translation();
        }
        if (!samples.empty() && s.t <= samples.back().t) {
            reader.Fail("timestamps must increase");
        }
        samples.push_back(s);
    }
    return Trajectory(std::move(samples));
}

namespace {

/// "timestamp filename" lists (rgb.txt, depth.txt).
std::vector<StreamItem> ReadTumList(const std::string& root, const std::string& name) {
    const std::string list = (fs::path(root) / name).string();
    LineReader reader(list);
    return ParseTumList(reader, root, /*require_files=*/true);
}

Trajectory ReadTumTrajectory(const std::string& path, bool flip_y) {
    LineReader reader(path);
    return ParseTumTrajectory(reader, flip_y);
}

PinholeIntrinsics Preset(const std::string& name) {
    PinholeIntrinsics K;
    // TUM's published colour calibrations (fr3 images are undistorted), ROS's default and
    // ICL-NUIM's (whose fy is negative: its renderer's y axis points up).
    if (name == "fr1") K = {517.3f, 516.5f, 318.6f, 255.3f, 640, 480};
    else if (name == "fr2") K = {520.9f, 521.0f, 325.1f, 249.7f, 640, 480};
    else if (name == "fr3") K = {535.4f, 539.2f, 320.1f, 247.6f, 640, 480};
    else if (name == "icl") K = {481.20f, -480.0f, 319.5f, 239.5f, 640, 480};
    else K = {525.0f, 525.0f, 319.5f, 239.5f, 640, 480};
    return K;
}

std::string AutoPreset(const std::string& root) {
    const std::string name = fs::path(root).filename().string();
    if (name.find("freiburg1") != std::string::npos) return "fr1";
    if (name.find("freiburg2") != std::string::npos) return "fr2";
    if (name.find("freiburg3") != std::string::npos) return "fr3";
    if (name.find("_frei_png") != std::string::npos || name.find("icl") != std::string::npos) {
        return "icl";
    }
    return "ros";
}

}  // namespace

Sequence ReadTum(const std::string& root, const ReaderOptions& options) {
    Sequence seq;
    seq.depth = ReadTumList(root, "depth.txt");
    seq.color = ReadTumList(root, "rgb.txt");
    if (seq.depth.empty()) throw IoError((fs::path(root) / "depth.txt").string(), "no frames");
    if (seq.color.empty()) throw IoError((fs::path(root) / "rgb.txt").string(), "no frames");
    seq.depth_encoding.kind = DepthEncoding::Kind::kScaled;
    seq.depth_encoding.units_per_m = options.depth_scale > 0 ? options.depth_scale : 5000.0;

    const cv::Size size = ImageSize(seq.depth.front().path);
    PinholeIntrinsics K;
    const std::string camera_json = (fs::path(root) / "camera.json").string();
    if (!options.intrinsics_file.empty()) {
        K = ReadIntrinsicsFile(options.intrinsics_file, size.width, size.height);
        seq.notes.push_back("intrinsics from " + options.intrinsics_file);
    } else if (fs::exists(camera_json)) {
        K = ReadOpen3dCameraJson(camera_json);
        seq.notes.push_back("intrinsics from camera.json");
    } else {
        const std::string preset =
                options.tum_camera == "auto" ? AutoPreset(root) : options.tum_camera;
        K = Preset(preset);
        K.width = size.width;
        K.height = size.height;
        seq.notes.push_back("intrinsics: TUM preset '" + preset + "'" +
                            (options.tum_camera == "auto" ? " (chosen from the folder name)" : ""));
    }
    const bool flip_y = K.fy < 0;
    if (flip_y) {
        K.fy = -K.fy;
        seq.notes.push_back(
                "negative fy (ICL-NUIM): camera and world frames mirrored in y so that fy > 0 "
                "and poses stay rotations");
    }
    seq.depth_K = seq.color_K = K;  // TUM depth is registered to colour

    const std::string gt = (fs::path(root) / "groundtruth.txt").string();
    if (fs::exists(gt)) {
        seq.trajectory = ReadTumTrajectory(gt, flip_y);
    } else {
        seq.notes.push_back("no groundtruth.txt: frames have no poses");
    }
    const std::string gt_list = (fs::path(root) / "depth_gt.txt").string();
    if (fs::exists(gt_list)) {
        seq.gt_depth = ReadTumList(root, "depth_gt.txt");
        if (!seq.gt_depth.empty()) {
            const auto ext = fs::path(seq.gt_depth.front().path).extension().string();
            if (ext == ".tiff" || ext == ".tif") {
                seq.gt_depth_encoding.kind = DepthEncoding::Kind::kFloatMeters;
            } else {
                seq.gt_depth_encoding = seq.depth_encoding;
            }
        }
    }
    return seq;
}

}  // namespace vantage::internal
