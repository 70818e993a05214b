#include <iostream>
#include <memory>
#include <cmath>
#include <iomanip>
#include <sstream>

#include "apps/commands.h"
#include "datasets/image_io.h"
#include "apps/cli.h"
#include "datasets/sequence_stats.h"

namespace vantage::apps {
namespace {

nlohmann::json IntrinsicsJson(const PinholeIntrinsics& K) {
    return {{"width", K.width}, {"height", K.height}, {"fx", K.fx},
            {"fy", K.fy},       {"cx", K.cx},         {"cy", K.cy}};
}

double Seconds(Timestamp t) { return static_cast<double>(t) * 1e-9; }

std::string EncodingText(const DepthEncoding& e) {
    std::ostringstream os;
    switch (e.kind) {
        case DepthEncoding::Kind::kScaled:
            os << "uint16 / " << e.units_per_m << " m";
            if (e.invalid_value) os << ", 0 and " << e.invalid_value << " invalid";
            else os << ", 0 invalid";
            break;
        case DepthEncoding::Kind::kDisparity:
            os << "disparity = value / " << e.disparity_scale << " px, depth = "
               << e.focal_baseline_px_m << " px m / disparity";
            break;
        case DepthEncoding::Kind::kFloatMeters: os << "float32 metres"; break;
    }
    return os.str();
}

}  // namespace

nlohmann::json RunInfo(const InfoArgs& args) {
    VANTAGE_CHECK_ARG(std::isfinite(args.max_dt_s) && args.max_dt_s > 0,
                      "--max-dt = " << args.max_dt_s);
    VANTAGE_CHECK_ARG(args.sample_frames > 0, "--sample-frames = " << args.sample_frames);
    VANTAGE_CHECK_ARG(args.reprojection_gap > 0, "--reprojection-gap = " << args.reprojection_gap);
    const Sequence seq = OpenSequence(args.dataset, args.reader);

    nlohmann::json j;
    j["dataset"] = seq.root;
    j["format"] = seq.format;
    j["frames"] = {{"depth", seq.depth.size()},
                   {"color", seq.color.size()},
                   {"gt_depth", seq.gt_depth.size()},
                   {"poses", seq.trajectory.size()}};
    j["depth_intrinsics"] = IntrinsicsJson(seq.depth_K);
    j["color_intrinsics"] = IntrinsicsJson(seq.color_K);
    j["registered"] = seq.color_from_depth.isApprox(Pose::Identity());
    j["depth_encoding"] = EncodingText(seq.depth_encoding);
    j["nominal_timestamps"] = seq.nominal_timestamps;
    const double span_d = Seconds(seq.depth.back().t - seq.depth.front().t);
    const double span_c = Seconds(seq.color.back().t - seq.color.front().t);
    j["streams"] = {
            {"depth_span_s", span_d},
            {"color_span_s", span_c},
            {"depth_rate_hz", seq.depth.size() > 1 ? (seq.depth.size() - 1) / span_d : 0.0},
            {"color_rate_hz", seq.color.size() > 1 ? (seq.color.size() - 1) / span_c : 0.0}};

    const DepthStats ds = ComputeDepthStats(seq, args.sample_frames);
    j["depth"] = {{"frames_sampled", ds.frames_sampled},
                  {"valid_fraction", ds.valid_fraction},
                  {"min_m", ds.min_m},
                  {"median_m", ds.median_m},
                  {"max_m", ds.max_m}};

    const auto max_dt = static_cast<Timestamp>(std::llround(args.max_dt_s * 1e9));
    const AssociationStats as = ComputeAssociationStats(seq, max_dt);
    j["association"] = {{"max_dt_s", args.max_dt_s},
                        {"pairs", as.pairs},
                        {"unmatched_depth", as.unmatched_depth},
                        {"unmatched_color", as.unmatched_color},
                        {"median_abs_dt_s", Seconds(as.median_abs_dt_ns)},
                        {"max_abs_dt_s", Seconds(as.max_abs_dt_ns)},
                        {"mean_color_minus_depth_s", Seconds(as.mean_dt_ns)}};
    // The thesis's rule for single-frame depth: each depth frame pairs with the latest colour
    // frame at or before it.
    const auto color_t = seq.ColorTimestamps();
    std::size_t latest_pairs = 0;
    for (const auto& d : seq.depth) latest_pairs += ColorForSingleDepth(color_t, d.t).has_value();
    j["association"]["latest_color_at_or_before_depth"] = latest_pairs;

    const PoseCoverage pc = ComputePoseCoverage(seq);
    j["poses"] = {{"depth_with_pose", pc.depth_with_pose},
                  {"color_with_pose", pc.color_with_pose},
                  {"depth_dropped", seq.depth.size() - pc.depth_with_pose},
                  {"trajectory_span_s", Seconds(pc.trajectory_end_ns - pc.trajectory_begin_ns)},
                  {"path_length_m", pc.path_length_m}};

    // Pose convention check: frame 0 against frame `gap` (or the last one) by reprojection.
    std::optional<std::size_t> first;
    for (std::size_t i = 0; i < seq.depth.size() && !first; ++i) {
        if (seq.DepthPoseAt(seq.depth[i].t)) first = i;
    }
    if (first && seq.depth.size() > *first + 1) {
        const std::size_t second = std::min(seq.depth.size() - 1,
                                            *first + static_cast<std::size_t>(args.reprojection_gap));
        const auto a = seq.LoadDepthFrame(*first), b = seq.LoadDepthFrame(second);
        if (a && b) {
            const ReprojectionCheck rc = CheckReprojection(*a, *b);
            j["pose_check"] = {{"frame_a", *first},
                               {"frame_b", second},
                               {"points", rc.points},
                               {"median_abs_dz_m", rc.median_abs_dz_m},
                               {"inlier_fraction_5cm", rc.inlier_fraction}};
        }
    }
    j["notes"] = seq.notes;
    if (!args.json_out.empty()) WriteTextFileAtomic(args.json_out, j.dump(2) + "\n");
    return j;
}

std::string FormatInfo(const nlohmann::json& j) {
    std::ostringstream os;
    os << std::fixed;
    const auto K = [&](const nlohmann::json& k) {
        std::ostringstream s;
        s << std::setprecision(3) << std::fixed << k["width"].get<int>() << "x"
          << k["height"].get<int>() << "  fx " << k["fx"].get<double>() << "  fy "
          << k["fy"].get<double>() << "  cx " << k["cx"].get<double>() << "  cy "
          << k["cy"].get<double>();
        return s.str();
    };
    os << "dataset     " << j["dataset"].get<std::string>() << "\n";
    os << "format      " << j["format"].get<std::string>() << "\n";
    const auto& f = j["frames"];
    os << "frames      depth " << f["depth"] << ", colour " << f["color"] << ", gt depth "
       << f["gt_depth"] << ", poses " << f["poses"] << "\n";
    os << "depth cam   " << K(j["depth_intrinsics"]) << "\n";
    os << "colour cam  " << K(j["color_intrinsics"])
       << (j["registered"].get<bool>() ? "  (registered)" : "") << "\n";
    os << "depth file  " << j["depth_encoding"].get<std::string>() << "\n";
    const auto& s = j["streams"];
    os << std::setprecision(2) << "streams     depth " << s["depth_rate_hz"].get<double>()
       << " Hz over " << s["depth_span_s"].get<double>() << " s, colour "
       << s["color_rate_hz"].get<double>() << " Hz over " << s["color_span_s"].get<double>()
       << " s" << (j["nominal_timestamps"].get<bool>() ? "  (nominal timestamps)" : "") << "\n";
    const auto& d = j["depth"];
    os << std::setprecision(3) << "depth       valid " << 100.0 * d["valid_fraction"].get<double>()
       << " %, range " << d["min_m"].get<double>() << " .. " << d["max_m"].get<double>()
       << " m, median " << d["median_m"].get<double>() << " m (" << d["frames_sampled"]
       << " frames sampled)\n";
    const auto& a = j["association"];
    os << "association " << a["pairs"] << " pairs within " << std::setprecision(3)
       << a["max_dt_s"].get<double>() << " s (unmatched: depth " << a["unmatched_depth"]
       << ", colour " << a["unmatched_color"] << "), median |dt| " << std::setprecision(4)
       << a["median_abs_dt_s"].get<double>() << " s, max " << a["max_abs_dt_s"].get<double>()
       << " s, mean colour-depth " << a["mean_color_minus_depth_s"].get<double>() << " s\n";
    os << "            " << a["latest_color_at_or_before_depth"]
       << " depth frames have a colour frame at or before them\n";
    const auto& p = j["poses"];
    os << std::setprecision(3) << "poses       depth " << p["depth_with_pose"] << ", colour "
       << p["color_with_pose"] << " covered (" << p["depth_dropped"]
       << " depth frames dropped), trajectory " << p["trajectory_span_s"].get<double>()
       << " s, path " << p["path_length_m"].get<double>() << " m\n";
    if (j.contains("pose_check")) {
        const auto& c = j["pose_check"];
        os << "pose check  frame " << c["frame_a"] << " -> " << c["frame_b"] << ": median |dz| "
           << std::setprecision(1) << 1000.0 * c["median_abs_dz_m"].get<double>() << " mm, "
           << 100.0 * c["inlier_fraction_5cm"].get<double>() << " % within 5 cm ("
           << c["points"] << " points)\n";
    }
    for (const auto& n : j["notes"]) os << "note        " << n.get<std::string>() << "\n";
    return os.str();
}

void RegisterInfoCommand(CLI::App& app, CommandSet& set) {
    auto args = std::make_shared<InfoArgs>();
    auto format = std::make_shared<std::string>("auto");
    auto* cmd = app.add_subcommand("info", "Describe a dataset: format, counts, calibration, "
                                           "depth, synchronization, poses");
    cmd->add_option("DATASET", args->dataset, "Dataset folder")->required();
    AddReaderOptions(cmd, &args->reader, format.get());
    cmd->add_option("--max-dt", args->max_dt_s, "Association window, seconds")
            ->capture_default_str();
    cmd->add_option("--sample-frames", args->sample_frames, "Depth frames read for the statistics")
            ->capture_default_str();
    cmd->add_option("--json", args->json_out, "Also write the facts as JSON to this file");
    set.Add(cmd, [args, format] {
        ApplyReaderFormat(*format, &args->reader);
        const auto j = RunInfo(*args);
        std::cout << FormatInfo(j);
        return 0;
    });
}

}  // namespace vantage::apps
