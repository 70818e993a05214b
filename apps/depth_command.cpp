#include "apps/depth_command.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <memory>
#include <numeric>
#include <sstream>

#include "apps/cli.h"
#include "apps/stats.h"
#include "apps/reconstruct_command.h"
#include "datasets/image_io.h"
#include "datasets/synthetic.h"

namespace vantage::apps {
namespace {

namespace fs = std::filesystem;

nlohmann::json RunOne(const Sequence& seq,
                      const DepthArgs& args,
                      DepthProtocol protocol,
                      const std::string& dir) {
    const std::string index_path = (fs::path(dir) / "index.txt").string();
    const std::string summary_path = (fs::path(dir) / "summary.json").string();
    std::error_code ec;
    fs::create_directories(fs::path(dir) / "depth", ec);
    if (ec) throw IoError(dir, "cannot create the output folder: " + ec.message());

    DepthProtocolOptions o = args.options;
    o.protocol = protocol;
    DepthProtocolRunner runner(seq, o);
    const PinholeIntrinsics& K = runner.output_K();
    const bool resized = K != seq.color_K;
    const CropResize crop =
        CropResize::To(seq.color_K.width, seq.color_K.height, K.width, K.height);
    std::map<Timestamp, std::size_t> gt_of;
    for (std::size_t g = 0; g < seq.gt_depth.size(); ++g) gt_of[seq.gt_depth[g].t] = g;

    std::vector<double> fuse_ms, depth_ms, completeness, gt_completeness, medians, p90s, over2;
    double sq_sum = 0;
    std::size_t compared = 0, frames = 0, skipped_same_color = 0;
    long last_color = -1;
    std::ostringstream index;
    index << "# vantage depth --protocol " << ToString(protocol)
          << ": timestamp colour_file depth_file\n";
    const bool tty = isatty(2) != 0;
    const auto t_start = std::chrono::steady_clock::now();
    for (std::size_t i = 0; i < seq.depth.size(); ++i) {
        if (args.max_frames > 0 && frames >= static_cast<std::size_t>(args.max_frames)) {
            break;  // every output written: later frames cannot change them
        }
        const bool wanted = i % static_cast<std::size_t>(args.stride) == 0;
        auto f = runner.Step(i, wanted);
        if (f && f->fuse_ms > 0) fuse_ms.push_back(f->fuse_ms);
        if (!f || !wanted) continue;
        if (static_cast<long>(f->color_index) == last_color) {
            ++skipped_same_color;  // colour slower than depth: one map per colour frame
            continue;
        }
        last_color = static_cast<long>(f->color_index);
        ++frames;
        depth_ms.push_back(f->depth_ms);
        const std::string name = FormatTimestampSeconds(f->color_t);
        const std::string rel = "depth/" + name + ".png";
        WriteDepthPng((fs::path(dir) / rel).string(), f->depth, 1000.0);
        index << name << " " << seq.color[f->color_index].path << " " << rel << "\n";
        completeness.push_back(static_cast<double>(cv::countNonZero(f->depth)) / f->depth.total());
        const auto g = gt_of.find(f->color_t);
        if (g != gt_of.end()) {
            DepthImage gt = seq.ReadGtDepth(g->second);
            if (resized) gt = crop.Apply(gt);
            const DepthErrorStats e = CompareDepth(f->depth, gt);
            if (e.gt_valid > 0)
                gt_completeness.push_back(static_cast<double>(e.compared) / e.gt_valid);
            if (e.compared > 0) {
                medians.push_back(e.median_abs_m);
                p90s.push_back(e.p90_abs_m);
                over2.push_back(e.frac_over_2cm);
                sq_sum += e.rmse_m * e.rmse_m * e.compared;
                compared += e.compared;
            }
        }
        if (!args.quiet && tty) {
            std::fprintf(stderr, "\r%s: frame %zu (depth %zu/%zu)", ToString(protocol), frames,
                         i + 1, seq.depth.size());
        } else if (!args.quiet && frames % 50 == 0) {
            std::fprintf(stderr, "%s: %zu frames\n", ToString(protocol), frames);
        }
    }
    if (!args.quiet && tty) std::fprintf(stderr, "\n");
    const double total_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
    if (frames == 0)
        throw IoError(seq.root,
                      "no depth frame gave an output (no poses or no colour frame before it)");
    WriteTextFileAtomic(index_path, index.str());

    const auto mean = [](const std::vector<double>& v) {
        return v.empty() ? 0.0 : std::accumulate(v.begin(), v.end(), 0.0) / v.size();
    };
    nlohmann::json j;
    j["protocol"] = ToString(protocol);
    j["dataset"] = seq.root;
    j["frames"] = frames;
    j["frames_fused"] = runner.frames_fused();
    j["skipped_same_colour_frame"] = skipped_same_color;
    j["size"] = {K.width, K.height};
    j["intrinsics"] = {{"fx", K.fx}, {"fy", K.fy}, {"cx", K.cx}, {"cy", K.cy}};
    j["completeness"] = {
        {"mean", mean(completeness)},
        {"min",
         completeness.empty() ? 0.0 : *std::min_element(completeness.begin(), completeness.end())}};
    if (!medians.empty()) {
        j["accuracy"] = {{"frames_with_gt", medians.size()},
                         {"median_abs_m", Quantile(medians, 0.5)},
                         {"p90_abs_m", Quantile(p90s, 0.5)},
                         {"rmse_m", std::sqrt(sq_sum / compared)},
                         {"frac_over_2cm", mean(over2)},
                         {"completeness_of_gt", mean(gt_completeness)},
                         {"note",
                          "per-frame median and p90 of |depth - gt| over pixels valid in "
                          "both, then the median over frames"}};
    } else {
        j["accuracy"] = nullptr;
    }
    j["timing_ms"] = {{"fuse", TimingJson(fuse_ms)},
                      {"depth", TimingJson(depth_ms)},
                      {"total_seconds", total_s},
                      {"frames_per_second", total_s > 0 ? frames / total_s : 0.0}};
    if (runner.volume()) {
        const VolumeStats vs = runner.volume()->Stats();
        j["volume"] = {
            {"leaves", vs.leaves}, {"active_voxels", vs.active_voxels}, {"bytes", vs.bytes}};
    }
    j["peak_rss_bytes"] = PeakRssBytes();
    j["outputs"] = {{"index", index_path}, {"depth_dir", (fs::path(dir) / "depth").string()}};
    WriteTextFileAtomic(summary_path, j.dump(2) + "\n");
    return j;
}

/// s without leading and trailing blanks (spaces, tabs, carriage returns).
std::string TrimBlanks(const std::string& s) {
    const std::size_t b = s.find_first_not_of(" \t\r");
    return b == std::string::npos ? std::string()
                                  : s.substr(b, s.find_last_not_of(" \t\r") + 1 - b);
}

}  // namespace

std::vector<DepthIndexRow> ReadDepthIndex(const std::string& dir) {
    const std::string path = (fs::path(dir) / "index.txt").string();
    std::ifstream in(path);
    if (!in) throw IoError(path, "cannot open the depth index");
    std::vector<DepthIndexRow> rows;
    std::string line;
    for (int n = 1; std::getline(in, line); ++n) {
        const std::string body = TrimBlanks(line);
        if (body.empty() || body[0] == '#') continue;
        // The first and the last word; the colour file is what lies between, blanks and all.
        const std::size_t t_end = body.find_first_of(" \t");
        const std::size_t depth_begin = body.find_last_of(" \t");
        DepthIndexRow row;
        if (t_end != std::string::npos) {
            row.t = body.substr(0, t_end);
            row.color_file = TrimBlanks(body.substr(t_end, depth_begin - t_end));
            row.depth_file = body.substr(depth_begin + 1);
        }
        if (row.color_file.empty()) {
            throw IoError(path, n,
                          "expected 'timestamp colour_file depth_file', got '" + body + "'");
        }
        char* end = nullptr;
        std::strtod(row.t.c_str(), &end);
        if (end != row.t.c_str() + row.t.size()) {
            throw IoError(path, n, "timestamp '" + row.t + "' is not a number");
        }
        rows.push_back(std::move(row));
    }
    if (in.bad()) throw IoError(path, "read error");
    return rows;
}

DepthErrorStats CompareDepth(const DepthImage& depth, const DepthImage& gt) {
    VANTAGE_CHECK_ARG(depth.size() == gt.size(), "depth " << depth.cols << "x" << depth.rows
                                                          << " vs ground truth " << gt.cols << "x"
                                                          << gt.rows);
    DepthErrorStats s;
    std::vector<double> e;
    e.reserve(depth.total());
    double sq = 0;
    for (int v = 0; v < gt.rows; ++v) {
        for (int u = 0; u < gt.cols; ++u) {
            const float g = gt(v, u);
            if (!IsValidDepth(g)) continue;
            ++s.gt_valid;
            const float d = depth(v, u);
            if (!IsValidDepth(d)) continue;
            const double a = std::abs(double(d) - g);
            e.push_back(a);
            sq += a * a;
            s.frac_over_2cm += a > 0.02;
        }
    }
    s.compared = e.size();
    if (e.empty()) return s;
    s.frac_over_2cm /= e.size();
    s.rmse_m = std::sqrt(sq / e.size());
    s.median_abs_m = Quantile(e, 0.5);
    s.p90_abs_m = Quantile(e, 0.9);
    return s;
}

nlohmann::json RunDepth(const DepthArgs& args) {
    VANTAGE_CHECK_ARG(!args.out_dir.empty(), "--out is required");
    VANTAGE_CHECK_ARG(args.stride >= 1, "--stride = " << args.stride);
    VANTAGE_CHECK_ARG(args.max_frames >= 0, "--max-frames = " << args.max_frames);
    VANTAGE_CHECK_ARG(!args.protocols.empty(), "--protocol names no protocol");
    args.options.fusion.Validate();
    PrepareOutputDir(args.out_dir, args.overwrite);
    const Sequence seq = OpenSequence(args.dataset, args.reader);
    nlohmann::json out;
    out["protocols"] = nlohmann::json::array();
    for (const DepthProtocol p : args.protocols) {
        const std::string dir = args.protocols.size() == 1
                                    ? args.out_dir
                                    : (fs::path(args.out_dir) / ToString(p)).string();
        out["protocols"].push_back(RunOne(seq, args, p, dir));
    }
    return out;
}

std::string FormatDepth(const nlohmann::json& result) {
    std::ostringstream os;
    os << std::fixed;
    os << "protocol    frames  complete  median_mm  p90_mm  >2cm    fuse_ms  depth_ms  fps\n";
    for (const auto& p : result["protocols"]) {
        os << std::left << std::setw(11) << p["protocol"].get<std::string>() << std::right
           << std::setw(7) << p["frames"].get<std::size_t>() << std::setprecision(3)
           << std::setw(10) << p["completeness"]["mean"].get<double>();
        if (p["accuracy"].is_null()) {
            os << "          -       -      -";
        } else {
            const auto& a = p["accuracy"];
            os << std::setprecision(2) << std::setw(11) << 1e3 * a["median_abs_m"].get<double>()
               << std::setw(8) << 1e3 * a["p90_abs_m"].get<double>() << std::setprecision(3)
               << std::setw(7) << a["frac_over_2cm"].get<double>();
        }
        const auto& t = p["timing_ms"];
        os << std::setprecision(2) << std::setw(11) << t["fuse"]["median"].get<double>()
           << std::setw(10) << t["depth"]["median"].get<double>() << std::setprecision(1)
           << std::setw(5) << t["frames_per_second"].get<double>() << "\n";
    }
    return os.str();
}

void RegisterDepthCommand(CLI::App& app, CommandSet& set) {
    auto args = std::make_shared<DepthArgs>();
    auto format = std::make_shared<std::string>("auto");
    auto weighting = std::make_shared<std::string>("constant");
    auto protocols = std::make_shared<std::string>("integrated");
    auto size = std::make_shared<std::string>();
    auto no_color = std::make_shared<bool>(false);
    auto* cmd = app.add_subcommand("depth",
                                   "Depth maps aligned to the colour frames: single-frame, "
                                   "integrated (TSDF raycast) or carved");
    cmd->add_option("DATASET", args->dataset, "Dataset folder")->required();
    cmd->add_option("--out", args->out_dir, "Output folder")->required();
    cmd->add_option("--protocol", *protocols,
                    "single|integrated|carved, a comma list, or all (several: one subfolder each)")
        ->capture_default_str();
    AddReaderOptions(cmd, &args->reader, format.get());
    AddFusionOptions(cmd, &args->options.fusion, weighting.get());
    cmd->add_flag("--no-color", *no_color, "Do not fuse colour");
    cmd->add_option("--stride", args->stride, "An output every K-th depth frame (all are fused)")
        ->capture_default_str();
    cmd->add_option("--max-frames", args->max_frames, "Output frames per protocol (0 = all)")
        ->capture_default_str();
    cmd->add_option("--size", *size, "Output size WxH (centre crop to its aspect, then resample)");
    cmd->add_flag("--overwrite", args->overwrite, "Replace existing outputs");
    cmd->add_flag("--quiet", args->quiet, "No progress output");
    set.Add(cmd, [args, format, weighting, protocols, size, no_color] {
        ApplyReaderFormat(*format, &args->reader);
        args->options.fusion.weighting = ParseWeighting(*weighting);
        args->options.fusion.integrate_color = !*no_color;
        if (!size->empty()) {
            std::tie(args->options.width, args->options.height) = ParseImageSize(*size, "--size");
        }
        args->protocols.clear();
        std::string item;
        std::istringstream is(*protocols == "all" ? "single,integrated,carved" : *protocols);
        while (std::getline(is, item, ',')) args->protocols.push_back(ParseDepthProtocol(item));
        const auto j = RunDepth(*args);
        std::cout << FormatDepth(j) << "-> " << args->out_dir << "\n";
        return 0;
    });
}

}  // namespace vantage::apps
