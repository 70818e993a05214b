// `vantage bench decode`: reading the datasets' PNG frames through vantage's decoder (its own
// PNG path, OpenCV for the rest) against cv::imread on the same files, alternated in one run,
// with the decoded pixels compared; and writing them again through vantage's PNG encoder
// against cv::imencode (file sizes compared, vantage's files decoded back).

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <sstream>

#include "apps/cli.h"
#include "apps/scratch_dir.h"
#include "apps/stats.h"
#include "datasets/atomic_file.h"
#include "datasets/internal/image_decode.h"
#include "datasets/internal/png_encode.h"
#include "datasets/synthetic.h"

namespace vantage::apps {
namespace {

namespace fs = std::filesystem;

struct BenchDecodeArgs {
    std::string datasets_root;  // the shared datasets ("" = the built-in scene only)
    std::string json_out = "bench_decode.json";
    int runs = 5;               // timed decodes per file and decoder (median), > 0
    int files_per_folder = 20;  // PNG files sampled per folder, > 0
};

/// Up to n PNG files spread over each folder below root that holds some, by folder.
std::map<std::string, std::vector<fs::path>> SamplePngs(const fs::path& root, int n) {
    std::map<std::string, std::vector<fs::path>> by_folder;
    for (const auto& e : fs::recursive_directory_iterator(root)) {
        if (e.is_regular_file() && e.path().extension() == ".png")
            by_folder[fs::relative(e.path().parent_path(), root).string()].push_back(e.path());
    }
    for (auto& [folder, files] : by_folder) {
        std::sort(files.begin(), files.end());
        const std::size_t step =
            std::max<std::size_t>(1, files.size() / static_cast<std::size_t>(n));
        std::vector<fs::path> kept;
        for (std::size_t i = 0; i < files.size() && kept.size() < static_cast<std::size_t>(n);
             i += step)
            kept.push_back(files[i]);
        files = kept;
    }
    return by_folder;
}

using Clock = std::chrono::steady_clock;

double Ms(Clock::time_point a, Clock::time_point b) {
    return std::chrono::duration<double, std::milli>(b - a).count();
}

nlohmann::json RunBenchDecode(const BenchDecodeArgs& a) {
    VANTAGE_CHECK_ARG(a.runs > 0 && a.files_per_folder > 0,
                      "bench decode: --runs and --files must be > 0");
    ScratchDir scratch("vantage_bench_decode_");
    SynthOptions synth;
    synth.num_color_frames = 3 * a.files_per_folder;
    WriteSyntheticSequence(synth, (scratch.path / "builtin").string());
    std::vector<std::pair<std::string, std::map<std::string, std::vector<fs::path>>>> sets = {
        {"builtin", SamplePngs(scratch.path / "builtin", a.files_per_folder)}};
    if (!a.datasets_root.empty()) {
        VANTAGE_CHECK_ARG(fs::is_directory(a.datasets_root),
                          "bench decode: --datasets " << a.datasets_root << " is not a folder");
        sets.emplace_back("", SamplePngs(a.datasets_root, a.files_per_folder));
    }
    nlohmann::json rows = nlohmann::json::array();
    for (const auto& [prefix, folders] : sets) {
        for (const auto& [folder, files] : folders) {
            if (files.empty()) continue;
            // One row per folder and kind of image (grey depth or colour).
            std::map<std::string, std::vector<double>> opencv_ms, vantage_ms, enc_opencv_ms,
                enc_vantage_ms;
            std::map<std::string, int> count, identical, round_trips;
            std::map<std::string, double> opencv_bytes, vantage_bytes;
            for (const fs::path& f : files) {
                const cv::Mat probe = cv::imread(f.string(), cv::IMREAD_UNCHANGED);
                if (probe.empty()) continue;
                const bool grey = probe.channels() == 1;
                const int flags =
                    grey ? (cv::IMREAD_ANYDEPTH | cv::IMREAD_GRAYSCALE) : cv::IMREAD_COLOR;
                const std::string kind =
                    grey ? (probe.depth() == CV_16U ? "grey16" : "grey8") : "colour";
                std::vector<double> o, v;
                cv::Mat ref, ours;
                for (int r = 0; r < a.runs; ++r) {  // alternated: the machine's drift hits both
                    const auto t0 = Clock::now();
                    ref = cv::imread(f.string(), flags);
                    const auto t1 = Clock::now();
                    ours = internal::DecodeImageFile(f.string(), flags);
                    const auto t2 = Clock::now();
                    o.push_back(Ms(t0, t1));
                    v.push_back(Ms(t1, t2));
                }
                opencv_ms[kind].push_back(Median(o));
                vantage_ms[kind].push_back(Median(v));
                ++count[kind];
                identical[kind] += ref.type() == ours.type() && ref.size() == ours.size() &&
                                   cv::norm(ref, ours, cv::NORM_INF) == 0;
                // Writing the decoded image again: cv::imencode's default PNG against
                // vantage's encoder (what WriteImage uses), alternated.
                std::vector<std::uint8_t> theirs, mine;
                o.clear();
                v.clear();
                for (int r = 0; r < a.runs; ++r) {
                    const auto t0 = Clock::now();
                    cv::imencode(".png", ref, theirs);
                    const auto t1 = Clock::now();
                    internal::EncodePng(ref, &mine);
                    const auto t2 = Clock::now();
                    o.push_back(Ms(t0, t1));
                    v.push_back(Ms(t1, t2));
                }
                enc_opencv_ms[kind].push_back(Median(o));
                enc_vantage_ms[kind].push_back(Median(v));
                opencv_bytes[kind] += static_cast<double>(theirs.size());
                vantage_bytes[kind] += static_cast<double>(mine.size());
                const cv::Mat back = cv::imdecode(mine, cv::IMREAD_UNCHANGED);
                round_trips[kind] += back.type() == ref.type() && back.size() == ref.size() &&
                                     cv::norm(back, ref, cv::NORM_INF) == 0;
            }
            for (const auto& [kind, n] : count) {
                const double om = Median(opencv_ms[kind]), vm = Median(vantage_ms[kind]);
                const double eo = Median(enc_opencv_ms[kind]), ev = Median(enc_vantage_ms[kind]);
                rows.push_back({{"set", prefix.empty() ? folder : prefix},
                                {"kind", kind},
                                {"files", n},
                                {"identical", identical[kind]},
                                {"opencv_ms_median", om},
                                {"vantage_ms_median", vm},
                                {"speedup", vm > 0 ? om / vm : 0.0},
                                {"encode",
                                 {{"opencv_ms_median", eo},
                                  {"vantage_ms_median", ev},
                                  {"speedup", ev > 0 ? eo / ev : 0.0},
                                  {"opencv_bytes_mean", opencv_bytes[kind] / n},
                                  {"vantage_bytes_mean", vantage_bytes[kind] / n},
                                  {"round_trips", round_trips[kind]}}}});
            }
        }
    }
    nlohmann::json out = {
        {"command", "bench decode"},
        {"runs", a.runs},
        {"files_per_folder", a.files_per_folder},
        {"note",
         "median over files of each file's median decode time; vantage = "
         "internal::DecodeImageFile (its PNG path, OpenCV for the rest), opencv = "
         "cv::imread, with the readers' flags, alternated per run; encode: the decoded image "
         "written again by cv::imencode (default PNG settings) and internal::EncodePng (what "
         "WriteImage uses for PNG), alternated, round_trips = vantage's files that decode to "
         "the same pixels"},
        {"rows", rows}};
    WriteTextFileAtomic(a.json_out, out.dump(2) + "\n");
    return out;
}

std::string FormatBenchDecode(const nlohmann::json& j) {
    std::ostringstream os;
    char line[256];
    std::snprintf(line, sizeof line, "%-46s %-7s %5s %9s %10s %11s %8s | %12s %8s %9s %6s\n", "set",
                  "kind", "files", "identical", "opencv ms", "vantage ms", "speedup",
                  "encode ms cv", "vantage", "speedup", "bytes");
    os << line;
    for (const auto& r : j["rows"]) {
        const auto& e = r["encode"];
        const double ob = e["opencv_bytes_mean"].get<double>();
        std::snprintf(line, sizeof line,
                      "%-46s %-7s %5d %9d %10.2f %11.2f %7.2fx | %12.2f %8.2f %8.2fx %5.2fx\n",
                      r["set"].get<std::string>().c_str(), r["kind"].get<std::string>().c_str(),
                      r["files"].get<int>(), r["identical"].get<int>(),
                      r["opencv_ms_median"].get<double>(), r["vantage_ms_median"].get<double>(),
                      r["speedup"].get<double>(), e["opencv_ms_median"].get<double>(),
                      e["vantage_ms_median"].get<double>(), e["speedup"].get<double>(),
                      ob > 0 ? e["vantage_bytes_mean"].get<double>() / ob : 0.0);
        os << line;
    }
    return os.str();
}

}  // namespace

void RegisterBenchDecode(CLI::App& bench, CommandSet& set) {
    auto args = std::make_shared<BenchDecodeArgs>();
    auto* cmd = bench.add_subcommand(
        "decode", "Reading PNG frames: vantage's decoder vs cv::imread, pixels compared");
    cmd->add_option("--datasets", args->datasets_root,
                    "Folder of datasets whose PNG frames are sampled (besides the built-in scene)");
    cmd->add_option("--json", args->json_out, "Result file")->capture_default_str();
    cmd->add_option("--runs", args->runs, "Timed decodes per file and decoder (median)")
        ->capture_default_str();
    cmd->add_option("--files", args->files_per_folder, "PNG files sampled per folder")
        ->capture_default_str();
    set.Add(cmd, [args] {
        std::cout << FormatBenchDecode(RunBenchDecode(*args)) << "-> " << args->json_out << "\n";
        return 0;
    });
}

}  // namespace vantage::apps
