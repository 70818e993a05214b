// Writing the synthetic scene to disk: the ground-truth PLY mesh and the TUM RGB-D sequence.

#include "datasets/synthetic.h"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <system_error>
#include <utility>

#include "datasets/image_io.h"

namespace vantage {
namespace {

namespace fs = std::filesystem;

constexpr double kTumDepthUnitsPerM = 5000.0;  // TUM RGB-D depth PNG scale
constexpr int kMaxFrames = 1'000'000;

// Shortest decimal that parses back to exactly v (locale independent).
std::string FormatDouble(double v) {
    char buf[64];
    const auto res = std::to_chars(buf, buf + sizeof(buf), v);
    return std::string(buf, res.ptr);
}

// Shortest decimal that parses back to exactly v as a float ("0.05", not "0.0500000007").
std::string FormatFloat(float v) {
    char buf[64];
    const auto res = std::to_chars(buf, buf + sizeof(buf), v);
    return std::string(buf, res.ptr);
}

// Fixed notation with `decimals` digits after the point (locale independent).
std::string FormatFixed(double v, int decimals) {
    char buf[128];
    const auto res = std::to_chars(buf, buf + sizeof(buf), v, std::chars_format::fixed, decimals);
    return std::string(buf, res.ptr);
}

void AppendU8(std::string* out, std::uint8_t v) { out->push_back(static_cast<char>(v)); }
void AppendU32Le(std::string* out, std::uint32_t v) {
    for (int i = 0; i < 4; ++i) out->push_back(static_cast<char>((v >> (8 * i)) & 0xffu));
}
void AppendF32Le(std::string* out, float v) {
    std::uint32_t bits = 0;
    static_assert(sizeof(bits) == sizeof(v), "float must be 32 bits");
    std::memcpy(&bits, &v, sizeof(v));
    AppendU32Le(out, bits);
}

void CreateDirectories(const fs::path& dir) {
    std::error_code ec;
    fs::create_directories(dir, ec);
    if (ec || !fs::is_directory(dir)) {
        throw IoError(dir.string(), "cannot create directory" + (ec ? ": " + ec.message() : ""));
    }
}

std::string ListHeader(const std::string& what, const SynthOptions& o) {
    return "# " + what + "\n# file: 'vantage synthetic scene, seed " + std::to_string(o.seed) +
           "'\n";
}

// Translation and unit quaternion (x, y, z, w; w >= 0, the canonical sign) of a pose.
std::array<double, 7> PoseTranslationQuaternion(const Pose& pose) {
    Eigen::Quaterniond q(pose.linear());
    q.normalize();
    if (q.w() < 0.0) q.coeffs() = -q.coeffs();
    const Eigen::Vector3d& p = pose.translation();
    return {p.x(), p.y(), p.z(), q.x(), q.y(), q.z(), q.w()};
}

std::string PoseLine(Timestamp t, const Pose& world_from_cam) {
    std::string line = FormatTimestampSeconds(t);
    for (double v : PoseTranslationQuaternion(world_from_cam)) {
        line += ' ';
        line += FormatFixed(v, 12);
    }
    line += '\n';
    return line;
}

// {"translation_m": [x, y, z], "quaternion_xyzw": [x, y, z, w]}.
std::string PoseJson(const Pose& pose) {
    const std::array<double, 7> v = PoseTranslationQuaternion(pose);
    auto list = [&v](int begin, int end) {
        std::string l = "[";
        for (int i = begin; i < end; ++i) l += (i > begin ? ", " : "") + FormatFixed(v[i], 12);
        return l + "]";
    };
    return "{\"translation_m\": " + list(0, 3) + ", \"quaternion_xyzw\": " + list(3, 7) + "}";
}

// The "moves" array of synth.json: one object per moving primitive, in primitive order.
std::string MovesJson(const SynthSceneDescription& d, const std::string& indent) {
    std::string j;
    for (std::size_t i = 0; i < d.primitives.size(); ++i) {
        const SynthPrimitive& p = d.primitives[i];
        if (!p.moves()) continue;
        const std::string in = indent + "    ";
        j += (j.empty() ? "\n" : ",\n") + indent + "  {\n";
        j += in + "\"object\": \"" + d.objects[p.object_id].name + "\",\n";
        j += in + "\"object_id\": " + std::to_string(p.object_id) + ",\n";
        j += in + "\"primitive_index\": " + std::to_string(i) + ",\n";
        j += in + "\"moved_at_ns\": " + std::to_string(p.moved_at_ns) + ",\n";
        j += in + "\"moved_at\": \"" + FormatTimestampSeconds(p.moved_at_ns) + "\",\n";
        j += in + "\"world_from_local_before\": " + PoseJson(p.world_from_local) + ",\n";
        j += in + "\"world_from_local_after\": " + PoseJson(*p.world_from_local_after) + "\n";
        j += indent + "  }";
    }
    return j.empty() ? "[]" : "[" + j + "\n" + indent + "]";
}

std::string SensorJson(const SensorModelOptions& s, const std::string& indent) {
    std::string j = "{\n";
    auto field = [&](const char* name, const std::string& value, bool last = false) {
        j += indent + "  \"" + name + "\": " + value + (last ? "\n" : ",\n");
    };
    field("enabled", s.enabled ? "true" : "false");
    field("min_depth_m", FormatFloat(s.min_depth_m));
    field("max_depth_m", FormatFloat(s.max_depth_m));
    field("noise_sigma0_m", FormatFloat(s.noise_sigma0_m));
    field("noise_sigma2", FormatFloat(s.noise_sigma2));
    field("noise_z0_m", FormatFloat(s.noise_z0_m));
    field("disparity_step_px", FormatFloat(s.disparity_step_px));
    field("baseline_m", FormatFloat(s.baseline_m));
    field("quantization_focal_px", FormatFloat(s.quantization_focal_px));
    field("grazing_angle_deg", FormatFloat(s.grazing_angle_deg));
    field("grazing_ramp_deg", FormatFloat(s.grazing_ramp_deg));
    field("edge_dropout_prob", FormatFloat(s.edge_dropout_prob));
    field("edge_jump_m", FormatFloat(s.edge_jump_m), /*last=*/true);
    j += indent + "}";
    return j;
}

}  // namespace

void SynthOptions::Validate() const {
    VANTAGE_CHECK_ARG(num_color_frames >= 1 && num_color_frames <= kMaxFrames,
                      "SynthOptions::num_color_frames = " << num_color_frames);
    VANTAGE_CHECK_ARG(width >= 2 && width <= 8192, "SynthOptions::width = " << width);
    VANTAGE_CHECK_ARG(height >= 2 && height <= 8192, "SynthOptions::height = " << height);
    VANTAGE_CHECK_ARG(std::isfinite(color_hz) && color_hz > 0.0 && color_hz <= 1e4,
                      "SynthOptions::color_hz = " << color_hz);
    VANTAGE_CHECK_ARG(std::isfinite(depth_hz) && depth_hz > 0.0 && depth_hz <= 1e4,
                      "SynthOptions::depth_hz = " << depth_hz);
    VANTAGE_CHECK_ARG(std::isfinite(depth_delay_s) && depth_delay_s >= 0.0 && depth_delay_s <= 1e3,
                      "SynthOptions::depth_delay_s = " << depth_delay_s);
    const double duration_s = (num_color_frames - 1) / color_hz;
    VANTAGE_CHECK_ARG(duration_s * depth_hz < kMaxFrames,
                      "SynthOptions: " << duration_s * depth_hz
                                       << " depth frames (duration x depth_hz) is too many");
    VANTAGE_CHECK_ARG(duration_s < 1e6, "SynthOptions: sequence duration " << duration_s << " s");
    sensor.Validate();
}

std::vector<Timestamp> SynthColorTimestamps(const SynthOptions& options) {
    options.Validate();
    std::vector<Timestamp> ts(static_cast<std::size_t>(options.num_color_frames));
    for (int i = 0; i < options.num_color_frames; ++i) {
        ts[i] = kSynthEpochNs + std::llround(i * 1e9 / options.color_hz);
    }
    return ts;
}

std::vector<Timestamp> SynthDepthTimestamps(const SynthOptions& options) {
    const std::vector<Timestamp> color = SynthColorTimestamps(options);
    std::vector<Timestamp> ts;
    for (int k = 0;; ++k) {
        const Timestamp t =
            kSynthEpochNs + std::llround(k * 1e9 / options.depth_hz + options.depth_delay_s * 1e9);
        if (k > 0 && t > color.back()) break;
        ts.push_back(t);
    }
    return ts;
}

SyntheticScene SynthSequenceScene(const SynthOptions& options) {
    const std::vector<Timestamp> color = SynthColorTimestamps(options);  // validates
    SynthSceneDescription d = SyntheticScene::DefaultDescription();
    if (options.moved_object) {
        const Timestamp moved_at_ns = color[color.size() / 2];
        for (SynthPrimitive& p : d.primitives) {
            if (p.object_id != static_cast<std::uint8_t>(kSynthMovedObject)) continue;
            Pose after = p.world_from_local;
            after.translation() += SynthMovedObjectOffsetW();
            p.world_from_local_after = after;
            p.moved_at_ns = moved_at_ns;
        }
    }
    return SyntheticScene(std::move(d), options.seed);
}

std::string FormatTimestampSeconds(Timestamp t) {
    // Integer arithmetic only: seconds = t / 1e9, nanoseconds = t % 1e9, zero padded.
    const bool negative = t < 0;
    const std::uint64_t mag =
        negative ? 0ULL - static_cast<std::uint64_t>(t) : static_cast<std::uint64_t>(t);
    const std::uint64_t secs = mag / 1'000'000'000ULL;
    std::uint64_t nanos = mag % 1'000'000'000ULL;
    char buf[32];
    char* p = buf;
    if (negative) *p++ = '-';
    p = std::to_chars(p, buf + sizeof(buf), secs).ptr;
    *p++ = '.';
    for (int i = 8; i >= 0; --i) {  // exactly nine digits, zero padded
        p[i] = static_cast<char>('0' + nanos % 10);
        nanos /= 10;
    }
    return std::string(buf, p + 9);
}

void SyntheticScene::WriteGroundTruthMesh(const std::string& ply_path,
                                          double max_chord_error_m) const {
    const SynthMesh mesh = GroundTruthMesh(max_chord_error_m);
    std::string bytes =
        "ply\n"
        "format binary_little_endian 1.0\n"
        "comment vantage synthetic scene ground truth: world frame, metres, y up\n"
        "comment max chord error " +
        FormatDouble(mesh.max_chord_error_m) +
        " m\n"
        "element vertex " +
        std::to_string(mesh.vertices_w.size()) +
        "\n"
        "property float x\n"
        "property float y\n"
        "property float z\n"
        "property uchar red\n"
        "property uchar green\n"
        "property uchar blue\n"
        "element face " +
        std::to_string(mesh.faces.size()) +
        "\n"
        "property list uchar int vertex_indices\n"
        "end_header\n";
    bytes.reserve(bytes.size() + mesh.vertices_w.size() * 15 + mesh.faces.size() * 13);
    for (std::size_t i = 0; i < mesh.vertices_w.size(); ++i) {
        for (int k = 0; k < 3; ++k) AppendF32Le(&bytes, static_cast<float>(mesh.vertices_w[i][k]));
        for (int k = 0; k < 3; ++k) AppendU8(&bytes, mesh.colors[i][k]);
    }
    for (const auto& f : mesh.faces) {
        AppendU8(&bytes, 3);
        for (int k = 0; k < 3; ++k) AppendU32Le(&bytes, static_cast<std::uint32_t>(f[k]));
    }
    WriteFileAtomic(ply_path, bytes);
}

SynthSummary WriteSyntheticSequence(const SynthOptions& options, const std::string& out_dir) {
    options.Validate();
    const SyntheticScene scene = SynthSequenceScene(options);
    SynthSummary summary;
    summary.K = SyntheticScene::Intrinsics(options.width, options.height);
    summary.color_timestamps = SynthColorTimestamps(options);
    summary.depth_timestamps = SynthDepthTimestamps(options);
    const PinholeIntrinsics& K = summary.K;

    const fs::path root(out_dir);
    CreateDirectories(root / "rgb");
    CreateDirectories(root / "depth");
    CreateDirectories(root / "depth_gt");

    // Colour and exact depth of the colour camera: one render per colour timestamp.
    std::string rgb_list = ListHeader("color images", options) + "# timestamp filename\n";
    std::string gt_list = ListHeader("ground-truth depth: float32 metres, colour camera", options) +
                          "# timestamp filename\n";
    for (const Timestamp t : summary.color_timestamps) {
        const std::string name = FormatTimestampSeconds(t);
        const SynthRender r = scene.RenderGroundTruth(K, scene.CameraAt(t), t);
        WriteImage((root / "rgb" / (name + ".png")).string(), r.color);
        WriteDepthTiff((root / "depth_gt" / (name + ".tiff")).string(), r.depth_m);
        rgb_list += name + " rgb/" + name + ".png\n";
        gt_list += name + " depth_gt/" + name + ".tiff\n";
    }

    // Depth at its own (later, sparser) timestamps, through the sensor model.
    std::string depth_list = ListHeader("depth maps", options) + "# timestamp filename\n";
    double valid_sum = 0.0;
    for (std::size_t k = 0; k < summary.depth_timestamps.size(); ++k) {
        const Timestamp t = summary.depth_timestamps[k];
        const std::string name = FormatTimestampSeconds(t);
        const SynthRender r = scene.RenderGroundTruth(K, scene.CameraAt(t), t);
        const DepthImage measured = scene.ApplySensorModel(r, K, options.sensor, k);
        WriteDepthPng((root / "depth" / (name + ".png")).string(), measured, kTumDepthUnitsPerM);
        depth_list += name + " depth/" + name + ".png\n";
        valid_sum += static_cast<double>(cv::countNonZero(measured > 0.f)) /
                     static_cast<double>(measured.total());
    }

    // Poses at the sorted union of both streams' timestamps: every frame's pose is a sample.
    std::vector<Timestamp> pose_ts;
    std::merge(summary.color_timestamps.begin(), summary.color_timestamps.end(),
               summary.depth_timestamps.begin(), summary.depth_timestamps.end(),
               std::back_inserter(pose_ts));
    pose_ts.erase(std::unique(pose_ts.begin(), pose_ts.end()), pose_ts.end());
    std::string gt_traj =
        ListHeader("ground truth trajectory (world_from_cam, world y up)", options) +
        "# timestamp tx ty tz qx qy qz qw\n";
    for (const Timestamp t : pose_ts) gt_traj += PoseLine(t, scene.CameraAt(t));

    WriteTextFileAtomic((root / "rgb.txt").string(), rgb_list);
    WriteTextFileAtomic((root / "depth.txt").string(), depth_list);
    WriteTextFileAtomic((root / "depth_gt.txt").string(), gt_list);
    WriteTextFileAtomic((root / "groundtruth.txt").string(), gt_traj);

    // Open3D PinholeCameraIntrinsic: intrinsic_matrix is the 3x3 matrix in column-major order.
    const std::string camera_json = "{\n  \"width\": " + std::to_string(K.width) +
                                    ",\n  \"height\": " + std::to_string(K.height) +
                                    ",\n  \"intrinsic_matrix\": [" + FormatDouble(K.fx) +
                                    ", 0, 0, 0, " + FormatDouble(K.fy) + ", 0, " +
                                    FormatDouble(K.cx) + ", " + FormatDouble(K.cy) + ", 1]\n}\n";
    WriteTextFileAtomic((root / "camera.json").string(), camera_json);

    scene.WriteGroundTruthMesh((root / "mesh_gt.ply").string());

    summary.num_color_frames = static_cast<int>(summary.color_timestamps.size());
    summary.num_depth_frames = static_cast<int>(summary.depth_timestamps.size());
    summary.num_poses = static_cast<int>(pose_ts.size());
    summary.valid_fraction = valid_sum / summary.num_depth_frames;

    // Options echo and conventions, written last: its presence marks a complete folder.
    std::string j = "{\n";
    j += "  \"generator\": \"vantage synthetic scene\",\n";
    j += "  \"seed\": " + std::to_string(options.seed) + ",\n";
    j += "  \"num_color_frames\": " + std::to_string(options.num_color_frames) + ",\n";
    j += "  \"num_depth_frames\": " + std::to_string(summary.num_depth_frames) + ",\n";
    j += "  \"width\": " + std::to_string(options.width) + ",\n";
    j += "  \"height\": " + std::to_string(options.height) + ",\n";
    j += "  \"color_hz\": " + FormatDouble(options.color_hz) + ",\n";
    j += "  \"depth_hz\": " + FormatDouble(options.depth_hz) + ",\n";
    j += "  \"depth_delay_s\": " + FormatDouble(options.depth_delay_s) + ",\n";
    j += "  \"epoch_ns\": " + std::to_string(kSynthEpochNs) + ",\n";
    j += "  \"depth_png_units_per_m\": " + FormatDouble(kTumDepthUnitsPerM) + ",\n";
    j += "  \"mesh_max_chord_error_m\": " + FormatDouble(SyntheticScene::kDefaultMeshChordErrorM) +
         ",\n";
    j += "  \"valid_fraction\": " + FormatDouble(summary.valid_fraction) + ",\n";
    j += "  \"world_frame\": \"metres, y up, floor at y = 0\",\n";
    j += "  \"camera_frame\": \"x right, y down, z forward (OpenCV); poses are world_from_cam\",\n";
    j += "  \"color_from_depth\": \"identity (registered, same intrinsics)\",\n";
    j += "  \"sensor\": " + SensorJson(options.sensor, "  ") + ",\n";
    j += std::string("  \"moved_object\": ") + (options.moved_object ? "true" : "false") + ",\n";
    j += "  \"moves\": " + MovesJson(scene.description(), "  ") + "\n";
    j += "}\n";
    WriteTextFileAtomic((root / "synth.json").string(), j);
    return summary;
}

}  // namespace vantage
