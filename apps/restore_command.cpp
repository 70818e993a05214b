#include "apps/restore_command.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <filesystem>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>

#include "apps/cli.h"
#include "apps/stats.h"
#include "datasets/image_io.h"
#include "datasets/resample.h"
#include "datasets/synthetic.h"

namespace vantage::apps {
namespace {

namespace fs = std::filesystem;

}  // namespace

std::string ToString(RestoreMethod method) {
    switch (method) {
        case RestoreMethod::kTv:
            return "tv";
        case RestoreMethod::kHuber:
            return "huber";
        default:
            return "tgv";
    }
}

RestoreMethod ParseRestoreMethod(const std::string& name) {
    if (name == "tv") return RestoreMethod::kTv;
    if (name == "huber") return RestoreMethod::kHuber;
    if (name == "tgv") return RestoreMethod::kTgv;
    throw InvalidArgument("--method must be tv|huber|tgv, not '" + name + "'");
}

TvInpaintOptions DefaultTvOptions(RestoreMethod method) {
    TvInpaintOptions o;
    // 0.1 with weights per direction (DefaultRestoreWeights): Huber / best baseline RMSE
    // 0.38-0.60 on the eight `vantage bench restore` cases, against 0.39-0.77 with 0.02. The
    // primal / dual step ratio is the library's (auto_step_factor 0.3): with these weights and
    // alpha it reached the 1e-3 gap in 160-380 iterations on the built-in cases, against
    // 240-500 with the 0.1 this command used for one weight per pixel (dibr/README.md).
    o.huber_alpha = method == RestoreMethod::kTv ? 0.f : 0.1f;
    return o;
}

EdgeWeightOptions DefaultRestoreWeights() {
    EdgeWeightOptions o;
    o.per_direction = true;
    return o;
}

nlohmann::json ToJson(const TvInpaintOptions& o) {
    return {{"huber_alpha", o.huber_alpha},
            {"lambda", o.lambda},
            {"data_ring_px", o.data_ring_px},
            {"step_rule", ToString(o.step_rule)},
            {"tau", o.tau},
            {"sigma", o.sigma},
            {"step_scale", o.step_scale},
            {"auto_step_factor", o.auto_step_factor},
            {"relaxation", o.relaxation},
            {"step_adapt_ratio", o.step_adapt_ratio},
            {"step_adapt_max_growth", o.step_adapt_max_growth},
            {"step_adapt_min_gap", o.step_adapt_min_gap},
            {"dual_repair_trigger", o.dual_repair_trigger},
            {"hot_row_iterations", o.hot_row_iterations},
            {"max_iterations", o.max_iterations},
            {"gap_tolerance", o.gap_tolerance},
            {"change_tolerance", o.change_tolerance},
            {"check_every", o.check_every},
            {"warm_start", ToString(o.warm_start)},
            {"coarse_min_variables", o.coarse_min_variables},
            {"coarse_min_size_px", o.coarse_min_size_px},
            {"direct_single_pixels", o.direct_single_pixels},
            {"batch_variables", o.batch_variables},
            {"parallel_min_pixels", o.parallel_min_pixels}};
}

nlohmann::json ToJson(const TgvInpaintOptions& o) {
    return {{"alpha1", o.alpha1},
            {"alpha0", o.alpha0},
            {"ring_px", o.ring_px},
            {"tau", o.tau},
            {"sigma", o.sigma},
            {"step_scale", o.step_scale},
            {"max_iterations", o.max_iterations},
            {"change_tolerance", o.change_tolerance},
            {"check_every", o.check_every},
            {"warm_start", ToJson(o.warm_start)}};
}

nlohmann::json ToJson(const EdgeWeightOptions& o) {
    return {{"kind", ToString(o.kind)},
            {"s", o.s},
            {"beta", o.beta},
            {"gamma", o.gamma},
            {"min_weight", o.min_weight},
            {"blur_sigma_px", o.blur_sigma_px},
            {"per_direction", o.per_direction}};
}

std::vector<int> ParseFrameSpec(const std::string& spec) {
    auto to_int = [&](const std::string& t) {
        std::size_t used = 0;
        int v = -1;
        try {
            v = std::stoi(t, &used);
        } catch (const std::exception&) {
            used = 0;
        }
        VANTAGE_CHECK_ARG(used == t.size() && !t.empty() && v >= 0,
                          "--frames '" << spec << "': '" << t << "' is not a frame index");
        return v;
    };
    std::vector<int> out;
    if (spec.find(':') != std::string::npos) {
        std::vector<std::string> parts;
        std::string item;
        std::istringstream is(spec);
        while (std::getline(is, item, ':')) parts.push_back(item);
        VANTAGE_CHECK_ARG(parts.size() == 2 || parts.size() == 3,
                          "--frames '" << spec << "': need a:b or a:b:step");
        const int a = to_int(parts[0]), b = to_int(parts[1]);
        const int s = parts.size() == 3 ? to_int(parts[2]) : 1;
        VANTAGE_CHECK_ARG(s > 0 && b > a, "--frames '" << spec << "': need a < b and step > 0");
        for (int i = a; i < b; i += s) out.push_back(i);
    } else if (spec.find(',') != std::string::npos) {
        std::string item;
        std::istringstream is(spec);
        while (std::getline(is, item, ',')) out.push_back(to_int(item));
    } else {
        const int n = to_int(spec);
        VANTAGE_CHECK_ARG(n > 0, "--frames '" << spec << "': need N > 0");
        for (int i = 0; i < n; ++i) out.push_back(i);
    }
    return out;
}

nlohmann::json RunRestore(const RestoreArgs& args) {
    VANTAGE_CHECK_ARG(!args.out_dir.empty(), "--out is required");
    VANTAGE_CHECK_ARG(args.color_max_dt_s > 0, "--color-max-dt = " << args.color_max_dt_s);
    args.tv.Validate();
    args.tgv.Validate();
    args.weights.Validate();
    const Sequence seq = OpenSequence(args.dataset, args.reader);
    std::vector<int> frames = args.frames;
    if (frames.empty()) {
        for (std::size_t i = 0; i < seq.depth.size(); ++i) frames.push_back(static_cast<int>(i));
    }
    for (int i : frames) {
        VANTAGE_CHECK_ARG(i < static_cast<int>(seq.depth.size()),
                          "--frames: frame " << i << " >= " << seq.depth.size() << " depth frames");
    }
    const std::string summary_path = (fs::path(args.out_dir) / "summary.json").string();
    PrepareOutputDir(args.out_dir, args.overwrite);
    std::error_code ec;
    fs::create_directories(fs::path(args.out_dir) / "depth", ec);
    if (ec) throw IoError(args.out_dir, "cannot create the output folder: " + ec.message());

    // Colour weights need colour registered to depth (same camera, identity extrinsics).
    const bool registered = seq.color_K == seq.depth_K &&
                            seq.color_from_depth.matrix().isApprox(Pose::Identity().matrix());
    const bool weighted = args.use_color && registered && !seq.color.empty();
    std::vector<std::size_t> color_of(seq.depth.size(), seq.color.size());
    if (weighted) {
        const auto pairs = seq.AssociateDepthToColor(
            static_cast<Timestamp>(std::llround(args.color_max_dt_s * 1e9)));
        for (const auto& a : pairs) color_of[a.first] = a.second;
    }
    const int W = args.width > 0 ? args.width : seq.depth_K.width;
    const int H = args.height > 0 ? args.height : seq.depth_K.height;
    const CropResize crop = CropResize::To(seq.depth_K.width, seq.depth_K.height, W, H);

    TvInpainter tv(args.tv);
    TgvInpainter tgv(args.tgv);
    nlohmann::json per_frame = nlohmann::json::array();
    std::vector<double> ms, weight_ms;
    for (std::size_t n = 0; n < frames.size(); ++n) {
        const std::size_t i = static_cast<std::size_t>(frames[n]);
        DepthImage depth = seq.ReadDepth(i);
        if (!crop.IsIdentity()) depth = crop.Apply(depth);
        cv::Mat g;  // the TV solver's weights (per direction by default); TGV takes one per pixel
        double wms = 0;
        const bool has_color = weighted && color_of[i] < seq.color.size();
        if (has_color) {
            ColorImage color = seq.ReadColor(color_of[i]);
            if (!crop.IsIdentity()) color = crop.Apply(color);
            const auto t0 = std::chrono::steady_clock::now();
            g = args.method == RestoreMethod::kTgv
                    ? cv::Mat(ComputeEdgeWeights(color, args.weights))
                    : ComputeTvWeights(color, args.weights);
            wms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0)
                      .count();
        }
        nlohmann::json f = {{"index", i}, {"t", seq.depth[i].t}, {"weighted", has_color}};
        cv::Mat restored;
        if (args.method == RestoreMethod::kTgv) {
            const TgvInpaintResult r = tgv.RestoreDepth(depth, cv::Mat1f(g));
            restored = r.image;
            f.update({{"holes", r.hole_pixels},
                      {"components", r.components},
                      {"iterations", r.iterations},
                      {"energy", r.energy},
                      {"converged", r.converged},
                      {"unfilled", r.unfilled_pixels},
                      {"ms", r.seconds * 1e3}});
            ms.push_back(r.seconds * 1e3);
        } else {
            const TvInpaintResult r = tv.RestoreDepth(depth, g);
            restored = r.image;
            f.update({{"holes", r.hole_pixels},
                      {"components", r.components},
                      {"exact_components", r.exact_components},
                      {"band_pixels", r.band_pixels},
                      {"iterations", r.iterations},
                      {"energy", r.energy},
                      {"relative_gap", r.relative_gap},
                      {"step_growth", r.step_growth},
                      {"hot_row_passes", r.hot_row_passes},
                      {"converged", r.converged},
                      {"unfilled", r.unfilled_pixels},
                      {"ms", r.seconds * 1e3}});
            ms.push_back(r.seconds * 1e3);
        }
        f["weights_ms"] = wms;
        weight_ms.push_back(wms);
        const std::string name = FormatTimestampSeconds(seq.depth[i].t) + ".png";
        f["file"] = "depth/" + name;
        WriteDepthPng((fs::path(args.out_dir) / "depth" / name).string(), DepthImage(restored),
                      1000.0);
        per_frame.push_back(f);
        if (!args.quiet) {
            std::cerr << "restored " << (n + 1) << "/" << frames.size() << ": " << f["holes"]
                      << " holes, " << f["iterations"] << " iterations, " << f["ms"].get<double>()
                      << " ms\n";
        }
    }
    nlohmann::json j = {{"dataset", args.dataset},
                        {"format", seq.format},
                        {"method", ToString(args.method)},
                        {"size", {W, H}},
                        {"weighted", weighted},
                        {"weights", ToJson(args.weights)},
                        {"depth_png_units_per_m", 1000},
                        {"frames", per_frame},
                        {"median_ms", Median(ms)},
                        {"median_weights_ms", Median(weight_ms)}};
    if (args.method == RestoreMethod::kTgv) {
        j["tgv"] = ToJson(args.tgv);
    } else {
        j["tv"] = ToJson(args.tv);
    }
    if (!weighted && args.use_color) {
        j["notes"] = {"colour is not registered to depth here: unweighted (g = 1)"};
    }
    WriteTextFileAtomic(summary_path, j.dump(2) + "\n");
    return j;
}

void RegisterRestoreCommand(CLI::App& app, CommandSet& set) {
    auto args = std::make_shared<RestoreArgs>();
    auto format = std::make_shared<std::string>("auto");
    auto method = std::make_shared<std::string>("huber");
    auto frames = std::make_shared<std::string>();
    auto size = std::make_shared<std::string>();
    auto weight_kind = std::make_shared<std::string>("rational");
    auto alpha = std::make_shared<float>(-1.f);
    auto no_color = std::make_shared<bool>(false);
    auto pixel_weights = std::make_shared<bool>(false);
    auto* cmd = app.add_subcommand("restore",
                                   "Fill the holes of depth maps by colour-weighted "
                                   "TV, Huber-TV or TGV inpainting");
    cmd->add_option("DATASET", args->dataset, "Dataset folder")->required();
    cmd->add_option("--out", args->out_dir, "Output folder (depth/*.png, summary.json)")
        ->required();
    AddReaderOptions(cmd, &args->reader, format.get());
    cmd->add_option("--method", *method, "tv|huber|tgv")->capture_default_str();
    cmd->add_option("--frames", *frames, "Depth frames: N (first N), a:b[:step] or a,b,c");
    cmd->add_option("--size", *size, "Restore at WxH (centre crop to its aspect, then resample)");
    cmd->add_option("--huber-alpha", *alpha, "Huber transition, m / px (huber default 0.1)");
    cmd->add_option("--lambda", args->tv.lambda, "Data weight on the ring E (0 = hard constraint)")
        ->capture_default_str();
    cmd->add_option("--max-iterations", args->tv.max_iterations, "Per component")
        ->capture_default_str();
    cmd->add_option("--gap", args->tv.gap_tolerance, "Relative primal-dual gap tolerance")
        ->capture_default_str();
    cmd->add_option("--relaxation", args->tv.relaxation,
                    "Over-relaxation of the primal-dual steps, in (0, 2) (1 = plain)")
        ->capture_default_str()
        ->check(CLI::Validator(
            [](std::string& v) {
                try {
                    std::size_t end = 0;
                    const float r = std::stof(v, &end);
                    if (end == v.size() && r > 0.f && r < 2.f) return std::string();
                } catch (const std::exception&) {
                }
                return std::string("must be a number strictly inside (0, 2), not " + v);
            },
            "in (0, 2)"));
    cmd->add_option("--step-adapt-ratio", args->tv.step_adapt_ratio,
                    "Adaptive steps: raise a component's primal / dual step ratio while its "
                    "gap's node terms are below this fraction of its box terms (0 = fixed steps)")
        ->capture_default_str()
        ->check(CLI::NonNegativeNumber);
    cmd->add_option("--dual-repair-trigger", args->tv.dual_repair_trigger,
                    "A stopping test whose gap is within this factor of the tolerance also takes "
                    "the gap at the dual with its divergence routed to the known pixels, and "
                    "keeps the smaller (0 = the iterate's own dual only)")
        ->capture_default_str()
        ->check(CLI::NonNegativeNumber);
    cmd->add_option("--hot-row-iterations", args->tv.hot_row_iterations,
                    "Local refinement: near the tolerance, the rows that hold most of the gap "
                    "iterate this many times on their own before the band goes on (0 = off)")
        ->capture_default_str()
        ->check(CLI::NonNegativeNumber);
    cmd->add_option("--weights", *weight_kind, "Colour weights: rational|exponential")
        ->capture_default_str();
    cmd->add_option("--weight-s", args->weights.s, "Rational weights: gradient scale, levels/px")
        ->capture_default_str();
    cmd->add_option("--weight-beta", args->weights.beta, "Exponential weights: beta")
        ->capture_default_str();
    cmd->add_option("--weight-gamma", args->weights.gamma, "Exponential weights: gamma")
        ->capture_default_str();
    cmd->add_flag("--no-color", *no_color, "Unweighted (g = 1)");
    cmd->add_flag("--pixel-weights", *pixel_weights,
                  "One colour weight per pixel (the thesis's) instead of one per direction");
    cmd->add_flag("--overwrite", args->overwrite, "Replace existing outputs");
    cmd->add_flag("--quiet", args->quiet, "No progress output");
    set.Add(cmd, [args, format, method, frames, size, weight_kind, alpha, no_color, pixel_weights] {
        ApplyReaderFormat(*format, &args->reader);
        args->method = ParseRestoreMethod(*method);
        const TvInpaintOptions defaults = DefaultTvOptions(args->method);
        args->tv.huber_alpha = *alpha >= 0.f ? *alpha : defaults.huber_alpha;
        args->tgv.warm_start = args->tv;
        args->weights.kind = ParseEdgeWeightKind(*weight_kind);
        args->use_color = !*no_color;
        args->weights.per_direction = !*pixel_weights;
        if (!frames->empty()) args->frames = ParseFrameSpec(*frames);
        if (!size->empty()) std::tie(args->width, args->height) = ParseImageSize(*size, "--size");
        const auto j = RunRestore(*args);
        std::cout << "restored " << j["frames"].size() << " depth frames ("
                  << j["method"].get<std::string>() << ", median " << j["median_ms"].get<double>()
                  << " ms) -> " << args->out_dir << "\n";
        return 0;
    });
}

}  // namespace vantage::apps
