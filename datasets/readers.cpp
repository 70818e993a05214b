#include "datasets/readers.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <regex>

#include <opencv2/imgcodecs.hpp>

#include "datasets/internal/image_decode.h"
#include "datasets/internal/parse.h"
#include "datasets/internal/readers_impl.h"

namespace vantage {
namespace fs = std::filesystem;

std::string ToString(DatasetFormat format) {
    switch (format) {
        case DatasetFormat::kAuto: return "auto";
        case DatasetFormat::kTum: return "tum";
        case DatasetFormat::kFrames: return "frames";
        case DatasetFormat::kRedwood: return "redwood";
        case DatasetFormat::kReplica: return "replica";
        case DatasetFormat::kMiddlebury: return "middlebury";
    }
    return "unknown";
}

DatasetFormat ParseDatasetFormat(const std::string& name) {
    if (name == "auto") return DatasetFormat::kAuto;
    if (name == "tum" || name == "icl" || name == "icl-nuim") return DatasetFormat::kTum;
    if (name == "frames" || name == "7scenes" || name == "3dmatch" || name == "sun3d") {
        return DatasetFormat::kFrames;
    }
    if (name == "redwood" || name == "open3d") return DatasetFormat::kRedwood;
    if (name == "replica" || name == "nice-slam") return DatasetFormat::kReplica;
    if (name == "middlebury") return DatasetFormat::kMiddlebury;
    throw InvalidArgument("unknown dataset format '" + name +
                          "' (expected auto, tum, frames, redwood, replica or middlebury)");
}

void ReaderOptions::Validate() const {
    VANTAGE_CHECK_ARG(std::isfinite(period_s) && period_s > 0,
                      "ReaderOptions::period_s = " << period_s);
    VANTAGE_CHECK_ARG(std::isfinite(max_pose_gap_s) && max_pose_gap_s >= 0,
                      "ReaderOptions::max_pose_gap_s = " << max_pose_gap_s);
    VANTAGE_CHECK_ARG(std::isfinite(depth_scale) && depth_scale >= 0,
                      "ReaderOptions::depth_scale = " << depth_scale);
    VANTAGE_CHECK_ARG(std::isfinite(disparity_scale) && disparity_scale > 0,
                      "ReaderOptions::disparity_scale = " << disparity_scale);
    VANTAGE_CHECK_ARG(std::isfinite(focal_px) && focal_px >= 0,
                      "ReaderOptions::focal_px = " << focal_px);
    VANTAGE_CHECK_ARG(std::isfinite(baseline_m) && baseline_m > 0,
                      "ReaderOptions::baseline_m = " << baseline_m);
    static const char* kPresets[] = {"auto", "fr1", "fr2", "fr3", "ros", "icl"};
    VANTAGE_CHECK_ARG(std::find(std::begin(kPresets), std::end(kPresets), tum_camera) !=
                          std::end(kPresets),
                      "ReaderOptions::tum_camera = '" << tum_camera
                                                      << "' (expected auto|fr1|fr2|fr3|ros|icl)");
}

namespace {

bool IsFile(const fs::path& p) {
    std::error_code ec;
    return fs::is_regular_file(p, ec);
}
bool IsDir(const fs::path& p) {
    std::error_code ec;
    return fs::is_directory(p, ec);
}

bool AnyFileMatches(const fs::path& dir, const std::regex& re) {
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(dir, ec)) {
        if (std::regex_match(e.path().filename().string(), re)) return true;
    }
    return false;
}

}  // namespace

DatasetFormat DetectFormat(const std::string& path) {
    const fs::path p(path);
    if (!IsDir(p)) return DatasetFormat::kAuto;
    if (IsFile(p / "rgb.txt") && IsFile(p / "depth.txt")) return DatasetFormat::kTum;
    if (IsFile(p / "traj.txt") && IsDir(p / "results")) return DatasetFormat::kReplica;
    if (IsDir(p / "depth") && (IsDir(p / "color") || IsDir(p / "image") || IsDir(p / "rgb"))) {
        return DatasetFormat::kRedwood;
    }
    if (AnyFileMatches(p, std::regex(R"(frame-\d+\.depth\.png)"))) return DatasetFormat::kFrames;
    if (AnyFileMatches(p, std::regex(R"(disp\d+\.(png|pgm))"))) return DatasetFormat::kMiddlebury;
    return DatasetFormat::kAuto;
}

Sequence OpenSequence(const std::string& path, const ReaderOptions& options) {
    options.Validate();
    fs::path root(path);
    if (!IsDir(root)) throw IoError(path, "dataset folder does not exist");
    DatasetFormat format = options.format;
    if (format == DatasetFormat::kAuto) {
        format = DetectFormat(root.string());
        if (format == DatasetFormat::kAuto) {
            // A wrapper folder with exactly one dataset inside (as in ../shared/datasets).
            std::vector<fs::path> inner;
            std::error_code ec;
            for (const auto& e : fs::directory_iterator(root, ec)) {
                if (e.is_directory() && DetectFormat(e.path().string()) != DatasetFormat::kAuto) {
                    inner.push_back(e.path());
                }
            }
            std::sort(inner.begin(), inner.end());
            if (inner.size() == 1) {
                root = inner[0];
                format = DetectFormat(root.string());
            } else if (inner.size() > 1) {
                std::string names;
                for (const auto& i : inner) names += " " + i.filename().string();
                throw IoError(path, "holds several datasets (" + names.substr(1) +
                                        "): name one of them");
            } else {
                throw IoError(path,
                              "no known dataset format here (expected TUM rgb.txt+depth.txt, "
                              "frame-XXXXXX.depth.png, color/+depth/, results/+traj.txt or "
                              "dispN.png); use --format to force one");
            }
        }
    }
    const std::string r = fs::absolute(root).lexically_normal().string();
    Sequence seq;
    switch (format) {
        case DatasetFormat::kTum: seq = internal::ReadTum(r, options); break;
        case DatasetFormat::kFrames: seq = internal::ReadFrames(r, options); break;
        case DatasetFormat::kRedwood: seq = internal::ReadRedwood(r, options); break;
        case DatasetFormat::kReplica: seq = internal::ReadReplica(r, options); break;
        case DatasetFormat::kMiddlebury: seq = internal::ReadMiddlebury(r, options); break;
        case DatasetFormat::kAuto: break;
    }
    seq.root = r;
    seq.format = ToString(format);
    seq.max_pose_gap_ns = static_cast<Timestamp>(std::llround(options.max_pose_gap_s * 1e9));
    internal::FinishSequence(seq);
    return seq;
}

namespace internal {

long long ParseFrameNumber(const std::string& digits, const std::string& file) {
    if (digits.empty() || digits.size() > 12) {
        throw IoError(file, "frame number '" + digits + "' in the file name is out of range");
    }
    return std::stoll(digits);
}

Timestamp NominalTimestamp(long long index, double period_s) {
    const double t_s = static_cast<double>(index) * period_s;
    // The same bound as timestamps read from files: any two differ by an exact int64.
    VANTAGE_CHECK_ARG(std::isfinite(t_s) && std::abs(t_s) <= kMaxFileTimestampSeconds,
                      "frame " << index << " at a period of " << period_s << " s lies at " << t_s
                               << " s, beyond the timestamp range");
    return static_cast<Timestamp>(std::llround(t_s * 1e9));
}

void RequireFile(const std::string& path, const std::string& listed_in, int line) {
    if (IsFile(path)) return;
    if (listed_in.empty()) throw IoError(path, "file does not exist");
    throw IoError(listed_in, line, "listed file '" + path + "' does not exist");
}

cv::Size ImageSize(const std::string& path) {
    return DecodeImageFile(path, cv::IMREAD_UNCHANGED).size();
}

std::string FindInFolderOrParent(const std::string& folder, const std::string& name) {
    const fs::path a = fs::path(folder) / name;
    if (IsFile(a)) return a.string();
    const fs::path b = fs::path(folder).parent_path() / name;
    if (IsFile(b)) return b.string();
    return "";
}

PinholeIntrinsics OverrideIntrinsics(const ReaderOptions& options, PinholeIntrinsics K) {
    if (options.intrinsics_file.empty()) return K;
    return ReadIntrinsicsFile(options.intrinsics_file, K.width, K.height);
}

void FinishSequence(Sequence& seq) {
    if (seq.depth.empty()) throw IoError(seq.root, "the sequence has no depth frames");
    if (seq.color.empty()) throw IoError(seq.root, "the sequence has no colour frames");
    const auto by_t = [](const StreamItem& a, const StreamItem& b) { return a.t < b.t; };
    std::stable_sort(seq.depth.begin(), seq.depth.end(), by_t);
    std::stable_sort(seq.color.begin(), seq.color.end(), by_t);
    std::stable_sort(seq.gt_depth.begin(), seq.gt_depth.end(), by_t);
    try {
        seq.depth_K.Validate();
        seq.color_K.Validate();
        seq.depth_encoding.Validate();
    } catch (const InvalidArgument& e) {
        throw IoError(seq.root, std::string("bad calibration: ") + e.what());
    }
}

}  // namespace internal
}  // namespace vantage
