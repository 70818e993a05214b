// `vantage bench restore`: depth restoration quality and speed against OpenCV's fills, all in
// one run. Holes are punched into ground-truth depth: the depth-sensor model's dropouts (grazing
// angles, both sides of depth jumps; range limits, noise and IR-absorbing objects off, since no
// inpainting can recover an object that has no depth at all) plus random blobs up to the hole
// fraction. Errors are measured inside the holes where the ground truth is valid.
#include <tbb/global_control.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <memory>
#include <opencv2/imgproc.hpp>
#include <opencv2/photo.hpp>
#include <opencv2/ximgproc.hpp>
#include <random>
#include <sstream>

#include "apps/cli.h"
#include "apps/stats.h"
#include "apps/restore_command.h"
#include "datasets/image_io.h"
#include "datasets/resample.h"
#include "datasets/synthetic.h"

namespace vantage::apps {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

struct Case {
    std::string dataset, name;
    DepthImage gt, input;
    ColorImage color;
    cv::Mat1b hole, eval;  // punched holes; holes where the ground truth is valid
    PinholeIntrinsics K;
};

// Normals of a depth map (camera frame, facing the camera) from the cross product of the
// unprojected neighbours; 0 where a neighbour is invalid.
cv::Mat3f DepthNormals(const DepthImage& d, const PinholeIntrinsics& K) {
    cv::Mat3f n(d.size(), cv::Vec3f(0, 0, 0));
    for (int y = 0; y + 1 < d.rows; ++y) {
        for (int x = 0; x + 1 < d.cols; ++x) {
            if (!IsValidDepth(d(y, x)) || !IsValidDepth(d(y, x + 1)) ||
                !IsValidDepth(d(y + 1, x))) {
                continue;
            }
            const Eigen::Vector3f p = K.Unproject(x, y, d(y, x));
            const Eigen::Vector3f a = K.Unproject(x + 1, y, d(y, x + 1)) - p;
            const Eigen::Vector3f b = K.Unproject(x, y + 1, d(y + 1, x)) - p;
            Eigen::Vector3f c = a.cross(b);
            if (c.norm() <= 0) continue;
            c.normalize();
            if (c.dot(p) > 0) c = -c;
            n(y, x) = cv::Vec3f(c.x(), c.y(), c.z());
        }
    }
    return n;
}

// Sensor-model dropouts of the built-in scene's Kinect-like model applied to any GT depth,
// plus blobs up to `fraction` of the image.
cv::Mat1b PunchHoles(const SyntheticScene& scene,
                     const DepthImage& gt,
                     const PinholeIntrinsics& K,
                     double fraction,
                     std::uint64_t seed) {
    SynthRender r;
    r.depth_m = gt;
    r.color = ColorImage(gt.size(), cv::Vec3b(0, 0, 0));
    r.object_id = cv::Mat1b(gt.size(), std::uint8_t{1});  // the floor: not IR-absorbing
    r.object_id.setTo(0, gt <= 0.f);
    r.normal_in_cam = DepthNormals(gt, K);
    SensorModelOptions so;
    so.noise_sigma0_m = so.noise_sigma2 = 0.f;
    so.disparity_step_px = 0.f;
    so.min_depth_m = 0.01f;
    so.max_depth_m = 1e4f;
    const DepthImage measured = scene.ApplySensorModel(r, K, so, seed);
    cv::Mat1b hole = (measured <= 0.f) & (gt > 0.f);
    std::mt19937_64 rng(seed * 7919 + 17);
    std::uniform_real_distribution<float> u(0.f, 1.f);
    const int W = gt.cols, H = gt.rows;
    while (cv::countNonZero(hole) < fraction * W * H) {
        const cv::Point c(static_cast<int>(u(rng) * W), static_cast<int>(u(rng) * H));
        const cv::Size ax(2 + static_cast<int>(u(rng) * W / 25),
                          2 + static_cast<int>(u(rng) * H / 25));
        cv::ellipse(hole, c, ax, u(rng) * 180.0, 0, 360, 255, -1);
    }
    return hole;
}

Case MakeCase(const std::string& dataset,
              const std::string& name,
              const SyntheticScene& scene,
              const DepthImage& gt,
              const ColorImage& color,
              const PinholeIntrinsics& K,
              double fraction,
              std::uint64_t seed) {
    Case c;
    c.dataset = dataset;
    c.name = name;
    c.gt = gt;
    c.color = color;
    c.K = K;
    c.hole = PunchHoles(scene, gt, K, fraction, seed);
    c.input = gt.clone();
    c.input.setTo(0.f, c.hole);
    c.eval = c.hole & (gt > 0.f);
    return c;
}

struct Score {
    double rmse_m = 0, mae_m = 0;
};
Score Evaluate(const cv::Mat1f& out, const Case& c) {
    double se = 0, ae = 0;
    int n = 0;
    for (int y = 0; y < out.rows; ++y) {
        for (int x = 0; x < out.cols; ++x) {
            if (!c.eval(y, x)) continue;
            const double e = out(y, x) - c.gt(y, x);
            se += e * e;
            ae += std::abs(e);
            ++n;
        }
    }
    return {n ? std::sqrt(se / n) : 0.0, n ? ae / n : 0.0};
}

// One method: median time over runs; the quality of the last run (all runs are identical).
struct MethodRun {
    std::string method, params;
    Score score;
    double median_ms = 0;
    nlohmann::json extra;
    bool peer = false;  // another library's method (OpenCV's fills), not vantage's
};

template <typename F>
MethodRun Time(const std::string& method, int runs, const Case& c, F&& fill) {
    MethodRun m;
    m.method = method;
    std::vector<double> ms;
    cv::Mat1f out;
    for (int r = 0; r < runs; ++r) {
        const auto t0 = Clock::now();
        out = fill();
        ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
    }
    m.median_ms = Median(ms);
    m.score = Evaluate(out, c);
    return m;
}

cv::Mat1f CvInpaint(const Case& c, int flag) {
    // OpenCV's inpaint on 16-bit millimetres (its float path is not reliable on depth here).
    cv::Mat1w in16;
    c.input.convertTo(in16, CV_16U, 1000.0);
    cv::Mat1w out16;
    cv::inpaint(in16, c.hole, out16, 3.0, flag);
    cv::Mat1f out;
    out16.convertTo(out, CV_32F, 1e-3);
    c.input.copyTo(out, ~c.hole);
    return out;
}

// Colour-guided normalized convolution: FGS(depth * known) / FGS(known), filled in the holes.
cv::Mat1f FgsFill(const Case& c, double lambda, double sigma_color) {
    cv::Mat1f known;
    cv::Mat1b k8 = ~c.hole;
    k8.convertTo(known, CV_32F, 1.0 / 255.0);
    cv::Mat1f a, b;
    cv::ximgproc::fastGlobalSmootherFilter(c.color, c.input, a, lambda, sigma_color);
    cv::ximgproc::fastGlobalSmootherFilter(c.color, known, b, lambda, sigma_color);
    cv::Mat1f fill = a / cv::max(b, 1e-6f);
    cv::Mat1f out = c.input.clone();
    fill.copyTo(out, c.hole);
    return out;
}

// Iteration cap of the runs to the gap tolerance (the 640x480 built-in cases need 540-700).
constexpr int kToGapMaxIterations = 5000;

nlohmann::json SolverJson(const TvInpaintResult& r) {
    return {{"iterations", r.iterations},
            {"relative_gap", r.relative_gap},
            {"converged", r.converged},
            {"components", r.components},
            {"exact_components", r.exact_components},
            {"band_pixels", r.band_pixels},
            {"step_growth", r.step_growth},
            {"hot_row_passes", r.hot_row_passes},
            {"solver_ms", r.seconds * 1e3}};
}

std::vector<MethodRun> RunMethods(const Case& c, int runs, bool with_tgv) {
    std::vector<MethodRun> out;
    const EdgeWeightOptions wo = DefaultRestoreWeights();
    const cv::Mat1f g = ComputeEdgeWeights(c.color, wo);  // one per pixel (TGV)
    for (RestoreMethod method : {RestoreMethod::kHuber, RestoreMethod::kTv}) {
        TvInpainter tv(DefaultTvOptions(method));
        TvInpaintResult last;
        MethodRun m = Time(ToString(method), runs, c, [&] {
            last = tv.RestoreDepth(c.input, ComputeTvWeights(c.color, wo));
            return cv::Mat1f(last.image);
        });
        m.params = "alpha " + std::to_string(tv.options().huber_alpha) + ", weights incl.";
        m.extra = SolverJson(last);
        out.push_back(m);
    }
    {
        // The speed target is at the 1e-3 gap: the same solve without the 400-iteration cap.
        TvInpaintOptions o = DefaultTvOptions(RestoreMethod::kHuber);
        o.max_iterations = kToGapMaxIterations;
        TvInpainter tv(o);
        TvInpaintResult last;
        MethodRun m = Time("huber_to_gap", runs, c, [&] {
            last = tv.RestoreDepth(c.input, ComputeTvWeights(c.color, wo));
            return cv::Mat1f(last.image);
        });
        m.params = "alpha " + std::to_string(o.huber_alpha) + ", cap " +
                   std::to_string(o.max_iterations) + ", weights incl.";
        m.extra = SolverJson(last);
        out.push_back(m);
    }
    {
        // The thesis's model as it was the default: one weight per pixel, alpha 0.02.
        TvInpaintOptions o = DefaultTvOptions(RestoreMethod::kHuber);
        o.huber_alpha = 0.02f;
        TvInpainter tv(o);
        TvInpaintResult last;
        MethodRun m = Time("huber_pixel_weights", runs, c, [&] {
            last = tv.RestoreDepth(c.input, ComputeEdgeWeights(c.color, wo));
            return cv::Mat1f(last.image);
        });
        m.params = "alpha 0.02, one weight per pixel, weights incl.";
        m.extra = SolverJson(last);
        out.push_back(m);
    }
    {
        TvInpainter tv(DefaultTvOptions(RestoreMethod::kHuber));
        MethodRun m = Time("huber_unweighted", runs, c,
                           [&] { return cv::Mat1f(tv.RestoreDepth(c.input).image); });
        out.push_back(m);
    }
    if (with_tgv) {
        TgvInpaintOptions to;
        to.warm_start = DefaultTvOptions(RestoreMethod::kHuber);
        to.max_iterations = 1000;
        TgvInpainter tgv(to);
        MethodRun m = Time("tgv", std::min(runs, 3), c,
                           [&] { return cv::Mat1f(tgv.RestoreDepth(c.input, g).image); });
        out.push_back(m);
    }
    const std::size_t first_peer = out.size();
    out.push_back(Time("cv_inpaint_ns", runs, c, [&] { return CvInpaint(c, cv::INPAINT_NS); }));
    out.push_back(
        Time("cv_inpaint_telea", runs, c, [&] { return CvInpaint(c, cv::INPAINT_TELEA); }));
    // The FGS fill's parameters are picked per case on the error (favouring the baseline).
    MethodRun best;
    best.score.rmse_m = INFINITY;
    for (double lambda : {10.0, 100.0}) {
        for (double sc : {4.0, 8.0, 16.0}) {
            MethodRun m =
                Time("fgs_normalized_conv", runs, c, [&] { return FgsFill(c, lambda, sc); });
            std::ostringstream p;
            p << "lambda " << lambda << ", sigma_color " << sc;
            m.params = p.str();
            if (m.score.rmse_m < best.score.rmse_m) best = m;
        }
    }
    out.push_back(best);
    for (std::size_t i = first_peer; i < out.size(); ++i) out[i].peer = true;
    return out;
}

nlohmann::json ToJson(const MethodRun& m) {
    nlohmann::json j = {{"method", m.method},
                        {"params", m.params},
                        {"rmse_mm", m.score.rmse_m * 1e3},
                        {"mae_mm", m.score.mae_m * 1e3},
                        {"median_ms", m.median_ms},
                        {"peer", m.peer}};
    if (!m.extra.is_null()) j["solver"] = m.extra;
    return j;
}

bool Wanted(const BenchRestoreArgs& a, const std::string& name) {
    return a.only.empty() || std::find(a.only.begin(), a.only.end(), name) != a.only.end();
}

// Error against run time of the Huber-TV restoration on one case: the iteration cap (no gap
// test) and the gap tolerance (up to 2000 iterations).
nlohmann::json RestoreSweep(const Case& c, int runs) {
    nlohmann::json sweep = nlohmann::json::array();
    const cv::Mat g = ComputeTvWeights(c.color, DefaultRestoreWeights());
    auto point = [&](const std::string& kind, double value, TvInpaintOptions o) {
        TvInpainter tv(o);
        std::vector<double> ms;
        TvInpaintResult r;
        for (int k = 0; k < runs; ++k) {
            r = tv.RestoreDepth(c.input, g);
            ms.push_back(r.seconds * 1e3);
        }
        const Score s = Evaluate(r.image, c);
        sweep.push_back({{"kind", kind},
                         {"value", value},
                         {"median_ms", Median(ms)},
                         {"rmse_mm", s.rmse_m * 1e3},
                         {"mae_mm", s.mae_m * 1e3},
                         {"iterations", r.iterations},
                         {"relative_gap", r.relative_gap}});
    };
    for (int it : {5, 10, 20, 40, 80, 160, 320}) {
        TvInpaintOptions o = DefaultTvOptions(RestoreMethod::kHuber);
        o.gap_tolerance = 0.f;
        o.max_iterations = it;
        point("max_iterations", it, o);
    }
    for (double tol : {0.3, 0.1, 0.03, 0.01, 0.003, 0.001}) {
        TvInpaintOptions o = DefaultTvOptions(RestoreMethod::kHuber);
        o.gap_tolerance = static_cast<float>(tol);
        o.max_iterations = 2000;
        point("gap_tolerance", tol, o);
    }
    return sweep;
}

}  // namespace

nlohmann::json RunRestoreTradeoff(const DepthImage& reference,
                                  const ColorImage& color,
                                  const PinholeIntrinsics& K,
                                  double hole_fraction,
                                  std::uint64_t seed,
                                  int runs) {
    VANTAGE_CHECK_ARG(runs >= 1, "restore trade-off: runs = " << runs);
    VANTAGE_CHECK_ARG(hole_fraction > 0 && hole_fraction <= 0.5,
                      "restore trade-off: hole fraction " << hole_fraction);
    VANTAGE_CHECK_ARG(
        reference.size() == color.size() && reference.cols == K.width && reference.rows == K.height,
        "restore trade-off: depth " << reference.cols << "x" << reference.rows << ", colour "
                                    << color.cols << "x" << color.rows << ", camera " << K.width
                                    << "x" << K.height);
    // The built-in scene only lends its sensor model to the hole pattern.
    const SyntheticScene scene = SyntheticScene::CreateDefault(seed);
    const Case c = MakeCase("", std::to_string(K.width) + "x" + std::to_string(K.height), scene,
                            reference, color, K, hole_fraction, seed);
    nlohmann::json methods = nlohmann::json::array();
    for (const MethodRun& m : RunMethods(c, runs, false)) methods.push_back(ToJson(m));
    return {{"case", c.name},
            {"size", {c.gt.cols, c.gt.rows}},
            {"hole_fraction", cv::countNonZero(c.hole) / double(c.hole.total())},
            {"evaluated_pixels", cv::countNonZero(c.eval)},
            {"runs", runs},
            {"seed", seed},
            {"methods", methods},
            {"sweep", RestoreSweep(c, runs)}};
}

nlohmann::json RunBenchRestore(const BenchRestoreArgs& args) {
    VANTAGE_CHECK_ARG(args.runs >= 1, "--runs = " << args.runs);
    VANTAGE_CHECK_ARG(args.hole_fraction > 0 && args.hole_fraction <= 0.5,
                      "--holes = " << args.hole_fraction);
    const SyntheticScene scene = SyntheticScene::CreateDefault(args.seed);
    std::vector<Case> cases;
    nlohmann::json notes = nlohmann::json::array();
    if (Wanted(args, "builtin")) {
        for (const auto& [w, h] : {std::pair<int, int>{320, 180}, {640, 480}}) {
            for (int k = 0; k < 2; ++k) {
                const PinholeIntrinsics K = SyntheticScene::Intrinsics(w, h);
                const Pose pose = scene.CameraAt(kSynthEpochNs + (1 + 2 * k) * kNanosPerSecond);
                const SynthRender r = scene.RenderGroundTruth(K, pose);
                cases.push_back(MakeCase(
                    "builtin",
                    std::to_string(w) + "x" + std::to_string(h) + " view " + std::to_string(k),
                    scene, r.depth_m, r.color, K, args.hole_fraction, args.seed + k));
            }
        }
    }
    const fs::path root(args.datasets_root);
    if (Wanted(args, "replica_office0")) {
        const fs::path p = root / "replica_office0";
        if (fs::exists(p)) {
            const Sequence seq = OpenSequence(p.string());
            const CropResize crop = CropResize::To(seq.color_K.width, seq.color_K.height, 640, 360);
            for (std::size_t i : {std::size_t{0}, std::size_t{2}}) {
                if (i >= seq.gt_depth.size()) continue;
                cases.push_back(
                    MakeCase("replica_office0", "frame " + std::to_string(i) + " 640x360", scene,
                             crop.Apply(seq.ReadGtDepth(i)), crop.Apply(seq.ReadColor(i)),
                             crop.Apply(seq.color_K), args.hole_fraction, args.seed + 10 + i));
            }
        } else {
            notes.push_back("missing " + p.string());
        }
    }
    for (const std::string set : {"teddy", "cones"}) {
        if (!Wanted(args, set)) continue;
        const fs::path p = root / "middlebury2003_teddy_cones" / set;
        if (!fs::exists(p)) {
            notes.push_back("missing " + p.string());
            continue;
        }
        ReaderOptions ro;
        ro.disparity_scale = 4;
        ro.focal_px = 450;
        ro.baseline_m = 0.1;
        const Sequence seq = OpenSequence(p.string(), ro);
        cases.push_back(MakeCase(set, "view 2 450x375", scene, seq.ReadDepth(0), seq.ReadColor(0),
                                 seq.depth_K, args.hole_fraction, args.seed + 20));
    }

    nlohmann::json jcases = nlohmann::json::array();
    for (const Case& c : cases) {
        const std::vector<MethodRun> runs =
            RunMethods(c, args.runs, c.dataset == "builtin" && c.K.width == 320);
        nlohmann::json jm = nlohmann::json::array();
        double best_baseline = INFINITY, ours = INFINITY;
        for (const MethodRun& m : runs) {
            jm.push_back(ToJson(m));
            if (m.peer) {
                best_baseline = std::min(best_baseline, m.score.rmse_m);
            }
            if (m.method == "huber") ours = m.score.rmse_m;
        }
        jcases.push_back({{"dataset", c.dataset},
                          {"case", c.name},
                          {"size", {c.gt.cols, c.gt.rows}},
                          {"hole_fraction", cv::countNonZero(c.hole) / double(c.hole.total())},
                          {"evaluated_pixels", cv::countNonZero(c.eval)},
                          {"methods", jm},
                          {"huber_over_best_baseline", ours / best_baseline}});
    }

    // Speed at the target sizes, 1 and 2 threads, solver only and with the weights.
    nlohmann::json speed = nlohmann::json::array();
    for (const Case& c : cases) {
        if (c.dataset != "builtin") continue;
        for (const auto& [threads, cap] :
             {std::pair{1, 0}, {2, 0}, {1, kToGapMaxIterations}, {2, kToGapMaxIterations}}) {
            tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
            TvInpaintOptions o = DefaultTvOptions(RestoreMethod::kHuber);
            if (cap > 0) o.max_iterations = cap;
            TvInpainter tv(o);
            std::vector<double> solve_ms, weights_ms;
            TvInpaintResult r;
            for (int k = 0; k < args.runs; ++k) {
                const auto t0 = Clock::now();
                const cv::Mat gk = ComputeTvWeights(c.color, DefaultRestoreWeights());
                const auto t1 = Clock::now();
                r = tv.RestoreDepth(c.input, gk);
                const auto t2 = Clock::now();
                weights_ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
                solve_ms.push_back(std::chrono::duration<double, std::milli>(t2 - t1).count());
            }
            speed.push_back({{"case", c.name},
                             {"threads", threads},
                             {"max_iterations", o.max_iterations},
                             {"hole_fraction", r.hole_pixels / double(c.hole.total())},
                             {"restore_ms_median", Median(solve_ms)},
                             {"weights_ms_median", Median(weights_ms)},
                             {"iterations", r.iterations},
                             {"pixel_iterations", r.pixel_iterations},
                             {"relative_gap", r.relative_gap},
                             {"converged", r.converged}});
        }
    }

    // Error against run time on the first built-in 320x180 case.
    nlohmann::json sweep = nlohmann::json::array();
    if (args.sweep && !cases.empty() && cases[0].dataset == "builtin") {
        sweep = RestoreSweep(cases[0], args.runs);
    }

    nlohmann::json context = BenchContext();
    context["runs"] = args.runs;
    context["seed"] = args.seed;
    context["hole_fraction"] = args.hole_fraction;
    context["huber"] = ToJson(DefaultTvOptions(RestoreMethod::kHuber));
    context["weights"] = ToJson(DefaultRestoreWeights());
    nlohmann::json j = {{"context", context},
                        {"cases", jcases},
                        {"speed", speed},
                        {"sweep", sweep},
                        {"notes", notes}};
    if (!args.json_out.empty()) WriteTextFileAtomic(args.json_out, j.dump(2) + "\n");
    return j;
}

std::string FormatBenchRestore(const nlohmann::json& j) {
    std::ostringstream os;
    os << std::fixed << std::setprecision(1);
    for (const auto& c : j["cases"]) {
        os << c["dataset"].get<std::string>() << " " << c["case"].get<std::string>() << "  holes "
           << 100 * c["hole_fraction"].get<double>() << "%\n";
        for (const auto& m : c["methods"]) {
            os << "  " << std::left << std::setw(20) << m["method"].get<std::string>() << std::right
               << " RMSE " << std::setw(7) << m["rmse_mm"].get<double>() << " mm  MAE "
               << std::setw(7) << m["mae_mm"].get<double>() << " mm  " << std::setw(7)
               << m["median_ms"].get<double>() << " ms";
            if (m.contains("solver")) {
                os << "  it " << m["solver"]["iterations"] << " gap " << std::setprecision(4)
                   << m["solver"]["relative_gap"].get<double>() << std::setprecision(1);
            }
            os << "\n";
        }
        os << "  huber / best baseline RMSE: " << std::setprecision(3)
           << c["huber_over_best_baseline"].get<double>() << std::setprecision(1) << "\n";
    }
    os << "speed (huber, weights computed separately):\n";
    for (const auto& s : j["speed"]) {
        os << "  " << s["case"].get<std::string>() << "  threads " << s["threads"] << "  cap "
           << std::setw(4) << s["max_iterations"] << "  holes "
           << 100 * s["hole_fraction"].get<double>() << "%  restore " << std::setprecision(2)
           << s["restore_ms_median"].get<double>() << " ms  weights "
           << s["weights_ms_median"].get<double>() << " ms  it " << s["iterations"] << "  gap "
           << std::setprecision(4) << s["relative_gap"].get<double>() << std::setprecision(1)
           << "\n";
    }
    if (!j["sweep"].empty()) os << "error vs time (builtin 320x180 view 0, huber):\n";
    for (const auto& s : j["sweep"]) {
        os << "  " << std::left << std::setw(15) << s["kind"].get<std::string>() << std::right
           << std::setw(8) << std::setprecision(3) << s["value"].get<double>() << "  "
           << std::setprecision(2) << std::setw(7) << s["median_ms"].get<double>() << " ms  RMSE "
           << std::setprecision(1) << std::setw(6) << s["rmse_mm"].get<double>() << " mm  it "
           << s["iterations"] << "  gap " << std::setprecision(4) << s["relative_gap"].get<double>()
           << "\n";
    }
    for (const auto& n : j["notes"]) os << "note: " << n.get<std::string>() << "\n";
    return os.str();
}

void RegisterBenchRestore(CLI::App& bench, CommandSet& set) {
    auto args = std::make_shared<BenchRestoreArgs>();
    auto only = std::make_shared<std::string>();
    auto no_sweep = std::make_shared<bool>(false);
    auto* cmd = bench.add_subcommand(
        "restore", "Depth restoration vs cv::inpaint (NS, Telea) and a colour-guided FGS fill");
    cmd->add_option("--datasets", args->datasets_root,
                    "Folder holding replica_office0 and middlebury2003_teddy_cones")
        ->required();
    cmd->add_option("--json", args->json_out, "Result file")->capture_default_str();
    cmd->add_option("--only", *only, "Comma list of builtin,replica_office0,teddy,cones");
    cmd->add_option("--runs", args->runs, "Timed runs per case (median)")->capture_default_str();
    cmd->add_option("--holes", args->hole_fraction, "Hole fraction per image")
        ->capture_default_str();
    cmd->add_option("--seed", args->seed, "Hole pattern seed")->capture_default_str();
    cmd->add_flag("--no-sweep", *no_sweep, "Skip the error-versus-time sweep");
    set.Add(cmd, [args, only, no_sweep] {
        args->only.clear();
        std::string item;
        std::istringstream is(*only);
        while (std::getline(is, item, ',')) args->only.push_back(item);
        args->sweep = !*no_sweep;
        std::cout << FormatBenchRestore(RunBenchRestore(*args)) << "-> " << args->json_out << "\n";
        return 0;
    });
}

}  // namespace vantage::apps
