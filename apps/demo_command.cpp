// `vantage demo --out DIR`: the whole pipeline on the built-in scene in one process, the stages
// the README's main job runs (synth, info, reconstruct, eval mesh, depth under the three
// protocols, dibr at every eye distance, held-out views, the run-time-against-error sweeps with
// their peers, report), plus one score only the built-in scene allows: every virtual view
// against the exact view from the eye, rendered by the scene's own ray caster, next to the
// baseline of showing the camera image unchanged. With --dataset the same pipeline runs on an
// existing dataset, without the synthesis and without the stages that need ground truth the
// dataset lacks (demo.json lists them as skipped); a dataset that ships a ground-truth mesh
// (Replica) has its reconstruction scored against it.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <iomanip>
#include <iostream>
#include <map>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <optional>
#include <sstream>
#include <string>

#include "apps/bench_fusion.h"
#include "apps/cli.h"
#include "apps/commands.h"
#include "apps/depth_command.h"
#include "apps/dibr_command.h"
#include "apps/intrinsics_json.h"
#include "apps/process.h"
#include "apps/reconstruct_command.h"
#include "apps/restore_command.h"
#include "apps/stats.h"
#include "apps/view_options.h"
#include "datasets/atomic_file.h"
#include "datasets/image_io.h"
#include "datasets/resample.h"
#include "datasets/synthetic.h"

namespace vantage::apps {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

Pose PoseFromJson(const json& rows) {
    Eigen::Matrix4d m;
    for (int r = 0; r < 4; ++r) {
        for (int c = 0; c < 4; ++c) m(r, c) = rows.at(r).at(c).get<double>();
    }
    Pose p;
    p.matrix() = m;
    return p;
}

json Finite(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

/// Scores the views of one `vantage dibr` run folder on the built-in scene against the exact
/// view from the eye: PSNR and SSIM of the whole image and PSNR over the disoccluded pixels,
/// for vantage's view and for the exact camera image shown unchanged (what the tablet shows
/// without vantage). summary is RunDibr's result for dir. Writes dir/view_eval.json and
/// returns it.
json EvaluateViews(const json& summary, const fs::path& dir, const Sequence& seq,
                   const SyntheticScene& scene) {
    const json& target = summary.at("target");
    const PinholeIntrinsics K_source = IntrinsicsFromJson(summary.at("source_intrinsics"));
    const PinholeIntrinsics K_view = IntrinsicsFromJson(target.at("intrinsics"));
    const Pose source_from_virtual = PoseFromJson(target.at("source_from_virtual"));
    const bool same_grid = K_source.width == K_view.width && K_source.height == K_view.height;
    std::vector<double> psnr, ssim, psnr_holes, base_psnr, base_ssim, base_psnr_holes;
    json frames = json::array();
    for (const json& f : summary.at("per_frame")) {
        const std::string t = f.at("t").get<std::string>();
        const Timestamp tc = seq.color.at(f.at("color_index").get<std::size_t>()).t;
        const Pose world_from_color = scene.CameraAt(tc);
        const ColorImage truth =
            scene.RenderGroundTruth(K_view, world_from_color * source_from_virtual).color;
        const ColorImage view = ReadColorImage((dir / "color" / (t + ".png")).string());
        psnr.push_back(Psnr(view, truth));
        ssim.push_back(Ssim(view, truth));
        json fj = {{"t", t}, {"psnr_db", Finite(psnr.back())}, {"ssim", ssim.back()}};
        cv::Mat1b holes;
        const fs::path hole_png = dir / "stages" / (t + "_e_holes.png");
        if (fs::exists(hole_png)) holes = cv::imread(hole_png.string(), cv::IMREAD_GRAYSCALE);
        const int hole_pixels = holes.empty() ? 0 : cv::countNonZero(holes);
        if (hole_pixels > 0) {
            const double ph = Psnr(view, truth, holes);
            fj["psnr_holes_db"] = Finite(ph);
            fj["hole_pixels"] = hole_pixels;
            if (std::isfinite(ph)) psnr_holes.push_back(ph);
        }
        if (same_grid) {
            const ColorImage camera = scene.RenderGroundTruth(K_source, world_from_color).color;
            base_psnr.push_back(Psnr(camera, truth));
            base_ssim.push_back(Ssim(camera, truth));
            fj["camera_image_psnr_db"] = Finite(base_psnr.back());
            fj["camera_image_ssim"] = base_ssim.back();
            if (hole_pixels > 0) {
                const double bh = Psnr(camera, truth, holes);
                if (std::isfinite(bh)) base_psnr_holes.push_back(bh);
            }
        }
        frames.push_back(fj);
    }
    const auto median = [](std::vector<double> v) {
        v.erase(std::remove_if(v.begin(), v.end(), [](double x) { return !std::isfinite(x); }), v.end());
        return v.empty() ? json(nullptr) : json(Quantile(v, 0.5));
    };
    json j;
    j["reference"] = "exact view from the eye, rendered by the built-in scene's ray caster";
    j["frames"] = frames.size();
    j["vantage"] = {{"psnr_db_median", median(psnr)},
                    {"ssim_median", median(ssim)},
                    {"psnr_disoccluded_db_median", median(psnr_holes)}};
    if (same_grid) {
        j["camera_image"] = {{"psnr_db_median", median(base_psnr)},
                             {"ssim_median", median(base_ssim)},
                             {"psnr_disoccluded_db_median", median(base_psnr_holes)},
                             {"note", "the exact camera image shown on the screen unchanged"}};
    }
    j["per_frame"] = frames;
    WriteTextFileAtomic((dir / "view_eval.json").string(), j.dump(2) + "\n");
    return j;
}

/// A point of a run-time-against-error curve.
json Point(double x, double y, const std::string& label) {
    return {{"x", Finite(x)}, {"y", Finite(y)}, {"label", label}};
}

/// The fusion curve of the voxel-size sweep: integrate ms per frame against the mesh's median
/// accuracy, one series per engine of a RunBenchFusion result; the table rows go along.
json FusionPlot(const json& bench) {
    std::map<std::string, json> by_engine;
    for (const json& r : bench.at("rows")) {
        const json& ev = r["eval"];
        if (!r["integrate_ms_median"].is_number() || !ev.is_object() ||
            !ev["accuracy_median_m"].is_number()) {
            continue;
        }
        std::ostringstream label;
        label << r["voxel_size_m"].get<double>() * 100 << " cm";
        json& s = by_engine[r["engine"].get<std::string>()];
        if (s.is_null()) {
            const std::string e = r["engine"].get<std::string>();
            s = {{"name", e == "open3d-legacy"   ? "Open3D ScalableTSDFVolume"
                          : e == "open3d-tensor" ? "Open3D VoxelBlockGrid"
                                                 : e},
                 {"peer", e.rfind("open3d", 0) == 0},
                 {"points", json::array()}};
        }
        s["points"].push_back(Point(r["integrate_ms_median"].get<double>(),
                                    1e3 * ev["accuracy_median_m"].get<double>(), label.str()));
    }
    json series = json::array();
    for (auto& [name, s] : by_engine) series.push_back(s);
    // Ratios to the peer at each voxel size: machine speed cancels out of them.
    json ratios = json::array();
    for (const json& r : bench.at("rows")) {
        if (r["engine"] != "vantage" || !r["speedup_vs_open3d_legacy"].is_number()) continue;
        std::ostringstream label;
        label << r["voxel_size_m"].get<double>() * 100 << " cm";
        ratios.push_back({{"what", "Open3D ScalableTSDFVolume ms / vantage ms"},
                          {"point", label.str()},
                          {"value", r["speedup_vs_open3d_legacy"]}});
    }
    return {{"title", "Fusion: time per depth frame against mesh accuracy (voxel size sweep)"},
            {"x_label", "integrate ms per depth frame"},
            {"y_label", "median mesh error, mm"},
            {"log_x", true},
            {"series", series},
            {"ratios", ratios}};
}

/// The restoration curves: the Huber solver's iteration-cap and gap-tolerance sweeps and
/// every method's own point (OpenCV's fills are the peers) of a RunRestoreTradeoff result.
json RestorePlot(const json& t) {
    json series = json::array();
    for (const char* kind : {"max_iterations", "gap_tolerance"}) {
        json pts = json::array();
        for (const json& p : t.at("sweep")) {
            if (p["kind"] != kind) continue;
            std::ostringstream label;
            label << p["value"].get<double>();
            pts.push_back(
                Point(p["median_ms"].get<double>(), p["rmse_mm"].get<double>(), label.str()));
        }
        series.push_back({{"name", std::string("vantage Huber-TV, ") +
                                       (std::string(kind) == "max_iterations" ? "iteration cap"
                                                                              : "gap tolerance")},
                          {"peer", false},
                          {"points", pts}});
    }
    for (const json& m : t.at("methods")) {
        const std::string name = m["method"].get<std::string>();
        const bool peer = m.at("peer").get<bool>();
        const std::string shown =
            name == "cv_inpaint_ns"         ? "OpenCV inpaint Navier-Stokes"
            : name == "cv_inpaint_telea"    ? "OpenCV inpaint Telea"
            : name == "fgs_normalized_conv" ? "OpenCV FGS normalized convolution"
            : name == "huber_to_gap"        ? "vantage huber to the 1e-3 gap (no 400-iteration cap)"
                                            : "vantage " + name + " (default)";
        series.push_back(
            {{"name", shown},
             {"peer", peer},
             {"points", json::array({Point(m["median_ms"].get<double>(), m["rmse_mm"].get<double>(),
                                           m.value("params", std::string()))})}});
    }
    std::ostringstream title;
    title << "Depth restoration: run time against RMSE in the holes ("
          << t["case"].get<std::string>() << ", "
          << std::lround(100 * t["hole_fraction"].get<double>()) << " % holes)";
    // Ratios to the best peer (lowest RMSE): the product's default against it.
    json ratios = json::array();
    const json* best = nullptr;
    const json* ours = nullptr;
    for (const json& m : t.at("methods")) {
        const std::string name = m["method"].get<std::string>();
        if (name == "huber") ours = &m;
        if (m.at("peer").get<bool>() &&
            (best == nullptr || m["rmse_mm"].get<double>() < (*best)["rmse_mm"].get<double>())) {
            best = &m;
        }
    }
    if (best != nullptr && ours != nullptr) {
        const std::string peer = (*best)["method"].get<std::string>();
        ratios.push_back(
            {{"what", "vantage huber RMSE / best peer RMSE"},
             {"point", peer},
             {"value", (*ours)["rmse_mm"].get<double>() / (*best)["rmse_mm"].get<double>()}});
        ratios.push_back(
            {{"what", "vantage huber ms / best peer ms"},
             {"point", peer},
             {"value", (*ours)["median_ms"].get<double>() / (*best)["median_ms"].get<double>()}});
    }
    return {
        {"title", title.str()}, {"x_label", "ms per image"}, {"y_label", "RMSE in the holes, mm"},
        {"log_x", true},        {"series", series},          {"ratios", ratios}};
}

/// A depth map of the single-frame protocol with its colour frame and camera.
struct SingleFrame {
    DepthImage depth;
    ColorImage color;  // resampled to the depth map's size
    PinholeIntrinsics K;
};

/// The middle frame that `vantage depth --protocol single` wrote into dir (index.txt,
/// summary.json, depth/<t>.png), or nothing when there is none.
std::optional<SingleFrame> MiddleSingleFrame(const fs::path& dir) {
    if (!fs::exists(dir / "index.txt")) return std::nullopt;
    const std::vector<DepthIndexRow> rows = ReadDepthIndex(dir.string());
    const json summary = ReadJsonFile((dir / "summary.json").string());
    if (rows.empty() || !summary.is_object() || !summary.contains("intrinsics"))
        return std::nullopt;
    json k = summary["intrinsics"];
    k["width"] = summary.at("size").at(0);
    k["height"] = summary.at("size").at(1);
    SingleFrame f;
    f.K = IntrinsicsFromJson(k);
    DepthEncoding enc;
    enc.kind = DepthEncoding::Kind::kScaled;
    enc.units_per_m = 1000.0;
    const DepthIndexRow& middle = rows[rows.size() / 2];
    f.depth = ReadDepthImage((dir / middle.depth_file).string(), enc);
    const ColorImage color = ReadColorImage(middle.color_file);
    f.color = CropResize::To(color.cols, color.rows, f.depth.cols, f.depth.rows).Apply(color);
    return f;
}

/// Run time against error (issue "report", experiment 5): the voxel-size sweep of fusion with
/// Open3D on the same frames, the restoration sweeps with OpenCV's fills on the same image and,
/// on the built-in scene, the view size against the PSNR of the view from the eye. Writes
/// DIR/tradeoffs/ (fusion/, restore.json, views/) and DIR/tradeoffs/tradeoffs.json (the plots'
/// series and notes), and returns the latter.
json RunTradeoffs(const DemoArgs& args,
                  const std::string& dataset,
                  int frames_limit,
                  const Sequence* seq,
                  const SyntheticScene* scene,
                  const std::function<DibrArgs(const std::string&, DepthProtocol)>& dibr_args) {
    const fs::path dir = fs::path(args.out_dir) / "tradeoffs";
    fs::create_directories(dir);
    json plots = json::array(), notes = json::array(), headline = json::object();
    const std::string gt_mesh = GroundTruthMesh(dataset);
    if (!gt_mesh.empty()) {
        BenchFusionArgs bf;
        bf.datasets = {dataset};
        bf.voxel_sizes_m = {0.04, 0.02, 0.015, 0.01};
        bf.repeats = 2;  // interleaved, so that load on the machine hits both engines alike
        bf.max_frames = frames_limit;
        bf.out_dir = (dir / "fusion").string();
        bf.overwrite = true;
        bf.peer = args.open3d_peer;
        bf.vantage_exe = args.vantage_exe;
        bf.carve = false;
        bf.quiet = true;  // the demo's progress line names the stage
        const json fusion = RunBenchFusion(bf);
        WriteTextFileAtomic((dir / "fusion" / "fusion.md").string(), FormatBenchFusion(fusion));
        for (const json& n : fusion["notes"]) notes.push_back(n);
        plots.push_back(FusionPlot(fusion));
        for (const json& r : fusion["rows"]) {
            if (std::abs(r["voxel_size_m"].get<double>() - 0.01) > 1e-9) continue;
            const json& ev = r["eval"];
            headline["fusion_1cm"][r["engine"].get<std::string>()] = {
                {"integrate_ms_median", r["integrate_ms_median"]},
                {"accuracy_median_mm", ev.is_object() && ev["accuracy_median_m"].is_number()
                                           ? json(1e3 * ev["accuracy_median_m"].get<double>())
                                           : json(nullptr)},
                {"speedup_vs_open3d_legacy", r["speedup_vs_open3d_legacy"]}};
        }
    } else {
        notes.push_back("fusion sweep: the dataset has no ground-truth mesh to score it against");
    }
    // Restoration on the middle output frame at the views' size: the exact depth of the
    // built-in scene, or a dataset's own single-frame depth map (aligned to its colour frame by
    // the depth stage) as the reference.
    const PinholeIntrinsics K_view = SyntheticScene::Intrinsics(args.view_width, args.view_height);
    json restore;
    std::string reference;
    if (scene != nullptr && seq != nullptr) {
        const Timestamp t = seq->color.at(seq->color.size() / 2).t;
        const SynthRender r = scene->RenderGroundTruth(K_view, scene->CameraAt(t));
        restore = RunRestoreTradeoff(r.depth_m, r.color, K_view, 0.10, args.scene.seed, 3);
        reference = "exact depth";
    } else if (const auto frame = MiddleSingleFrame(fs::path(args.out_dir) / "depth" / "single")) {
        const CropResize to_view =
            CropResize::To(frame->K.width, frame->K.height, args.view_width, args.view_height);
        restore = RunRestoreTradeoff(to_view.Apply(frame->depth), to_view.Apply(frame->color),
                                     to_view.Apply(frame->K), 0.10, 1, 3);
        reference = "the sensor's own depth";
    }
    if (!restore.is_null()) {
        restore["reference"] = reference;
        WriteTextFileAtomic((dir / "restore.json").string(), restore.dump(2) + "\n");
        plots.push_back(RestorePlot(restore));
        for (const json& m : restore["methods"]) {
            headline["restore"][m["method"].get<std::string>()] = {{"rmse_mm", m["rmse_mm"]},
                                                                   {"median_ms", m["median_ms"]}};
        }
    } else {
        notes.push_back("restoration sweep: no single-frame depth map to punch holes into");
    }

    // The views' quality: PSNR against the exact view from the eye (15 cm) on the built-in
    // scene; elsewhere PSNR in the overlap of each frame rendered into the real frame two
    // earlier. The first frames only. One run of `vantage dibr` per point, into
    // tradeoffs/<sub>/.
    const bool exact = scene != nullptr && seq != nullptr;
    const int views = frames_limit > 0 ? std::min(10, frames_limit - 2) : 10;
    const auto view_point = [&](DibrArgs d, const fs::path& sub, const std::string& label,
                                json* pts, json* rows) {
        d.out_dir = (fs::path(args.out_dir) / "tradeoffs" / sub).string();
        d.max_frames = views;
        d.eye_in_screen_m = {0, 0, 0.15};
        if (!exact) d.target_offset = -2;
        const json vj = RunDibr(d);
        const double ms = vj["timing_ms"]["pipeline"]["median"].get<double>();
        json psnr, ssim, psnr_holes;
        if (exact) {
            const json ev = EvaluateViews(vj, d.out_dir, *seq, *scene);
            psnr = ev["vantage"]["psnr_db_median"];
            ssim = ev["vantage"]["ssim_median"];
            psnr_holes = ev["vantage"]["psnr_disoccluded_db_median"];
        } else {
            const json q = vj.value("quality", json::object());
            psnr = q.value("psnr_overlap_db_median", json());
            ssim = q.value("ssim_overlap_median", json());
        }
        pts->push_back(Point(ms, psnr.is_number() ? psnr.get<double>() : NAN, label));
        rows->push_back({{"point", label},
                         {"frames", vj["frames"]},
                         {"dibr_ms_median", ms},
                         {"psnr_db_median", psnr},
                         {"ssim_median", ssim},
                         {"psnr_disoccluded_db_median", psnr_holes}});
    };
    const std::string quality_title =
        exact ? "PSNR from the eye (15 cm)" : "held-out PSNR (frame i rendered into frame i-2)";
    const auto view_plot = [&](const std::string& by, const json& series) {
        return json{
            {"title", "View synthesis: time per view against " + quality_title + ", by " + by},
            {"x_label", "restore + warp + disocclusion ms per view"},
            {"y_label", exact ? "PSNR against the exact eye view, dB" : "PSNR in the overlap, dB"},
            {"log_x", true},
            {"series", series}};
    };
    // View size.
    json rows = json::array();
    {
        json pts = json::array();
        for (const double scale : {0.5, 1.0, 2.0}) {
            const int w = 2 * static_cast<int>(std::lround(args.view_width * scale / 2));
            const int h = 2 * static_cast<int>(std::lround(args.view_height * scale / 2));
            const std::string size = std::to_string(w) + "x" + std::to_string(h);
            DibrArgs d = dibr_args("", DepthProtocol::kIntegrated);
            d.depth.width = w;
            d.depth.height = h;
            view_point(d, fs::path("views") / size, size, &pts, &rows);
        }
        plots.push_back(view_plot(
            "view size", json::array({{{"name", "vantage"}, {"peer", false}, {"points", pts}}})));
    }
    // The TV solvers' iteration cap (restoration, disocclusion depth and colour together; the
    // gap test off), and the defaults (400 at most, relative gap 1e-3).
    {
        json capped = json::array(), by_default = json::array();
        for (const int cap : {10, 25, 50, 100, 200}) {
            DibrArgs d = dibr_args("", DepthProtocol::kIntegrated);
            for (TvInpaintOptions* o : {&d.synthesis.restore_tv, &d.synthesis.disocclusion.depth_tv,
                                        &d.synthesis.disocclusion.color_tv}) {
                o->max_iterations = cap;
                o->gap_tolerance = 0.f;
            }
            view_point(d, fs::path("views") / ("iterations_" + std::to_string(cap)),
                       std::to_string(cap) + " it", &capped, &rows);
        }
        view_point(dibr_args("", DepthProtocol::kIntegrated),
                   fs::path("views") / "iterations_default", "default", &by_default, &rows);
        // The disocclusion solvers' cap alone (restoration at its default), the default's
        // neighbourhood.
        json fill_capped = json::array();
        for (const int cap : {25, 100, 400}) {
            DibrArgs d = dibr_args("", DepthProtocol::kIntegrated);
            SetFillIterations(cap, &d.synthesis);
            view_point(d, fs::path("views") / ("fill_iterations_" + std::to_string(cap)),
                       "fill " + std::to_string(cap) + " it", &fill_capped, &rows);
        }
        const DisocclusionOptions fill_defaults;
        plots.push_back(view_plot(
            "TV iterations",
            json::array(
                {{{"name", "vantage, iteration cap"}, {"peer", false}, {"points", capped}},
                 {{"name", "vantage, disocclusion cap only"},
                  {"peer", false},
                  {"points", fill_capped}},
                 {{"name", "vantage, defaults (gap 1e-3; restoration " +
                               std::to_string(ViewSynthesisOptions().restore_tv.max_iterations) +
                               ", disocclusion " +
                               std::to_string(fill_defaults.depth_tv.max_iterations) + " at most)"},
                  {"peer", false},
                  {"points", by_default}}})));
    }
    WriteTextFileAtomic((dir / "views.json").string(), rows.dump(2) + "\n");
    json j = {{"plots", plots}, {"notes", notes}, {"headline", headline}};
    WriteTextFileAtomic((dir / "tradeoffs.json").string(), j.dump(2) + "\n");
    return j;
}

/// One line per stage: "[k/n] name ..." then its time.
class Progress {
   public:
    Progress(int total, bool quiet) : total_(total), quiet_(quiet) {}
    void Begin(const std::string& name) {
        ++k_;
        start_ = std::chrono::steady_clock::now();
        name_ = name;
        if (!quiet_) std::fprintf(stderr, "[%d/%d] %s ...\n", k_, total_, name.c_str());
    }
    double End(json* stages) {
        const double s =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
        (*stages)[name_] = s;
        if (!quiet_) std::fprintf(stderr, "[%d/%d] %s done in %.1f s\n", k_, total_, name_.c_str(), s);
        return s;
    }

   private:
    int total_, k_ = 0;
    bool quiet_;
    std::string name_;
    std::chrono::steady_clock::time_point start_;
};

}  // namespace

json RunDemo(const DemoArgs& args) {
    VANTAGE_CHECK_ARG(!args.out_dir.empty(), "--out is required");
    const bool builtin = args.dataset.empty();
    if (builtin) args.scene.Validate();
    VANTAGE_CHECK_ARG(args.view_width > 0 && args.view_height > 0,
                      "--size " << args.view_width << "x" << args.view_height);
    VANTAGE_CHECK_ARG(args.depth_width >= 0 && args.depth_height >= 0 &&
                          (args.depth_width == 0) == (args.depth_height == 0),
                      "--depth-size " << args.depth_width << "x" << args.depth_height);
    VANTAGE_CHECK_ARG(args.max_frames >= 0, "--frames = " << args.max_frames);
    VANTAGE_CHECK_ARG(!args.eyes_m.empty(), "--eyes names no eye distance");
    for (const double e : args.eyes_m) {
        VANTAGE_CHECK_ARG(std::isfinite(e) && e > 0 && e < 10, "--eyes: distance " << e << " m");
    }
    VANTAGE_CHECK_ARG(!args.tradeoffs || args.vantage_exe.empty() ||
                          ::access(args.vantage_exe.c_str(), X_OK) == 0,
                      "vantage executable " << args.vantage_exe << " is not executable");
    // The held-out views render each output frame into the one two earlier: three depth frames
    // at least. A dataset is opened here, before anything is written, so that a wrong path
    // leaves no output folder behind.
    const int frames_limit = builtin ? 0 : args.max_frames;
    std::size_t depth_frames = 0;
    if (builtin) {
        depth_frames = SynthDepthTimestamps(args.scene).size();
        VANTAGE_CHECK_ARG(depth_frames >= 3,
                          "--frames " << args.scene.num_color_frames << " gives " << depth_frames
                                      << " depth frames; the demo needs 3 or more");
    } else {
        VANTAGE_CHECK_ARG(fs::is_directory(args.dataset),
                          "--dataset " << args.dataset << " is not a folder");
        depth_frames = OpenSequence(args.dataset, args.reader).depth.size();
        if (frames_limit > 0) depth_frames = std::min<std::size_t>(depth_frames, frames_limit);
        VANTAGE_CHECK_ARG(depth_frames >= 3, "--dataset "
                                                 << args.dataset << ": " << depth_frames
                                                 << " depth frames used; the demo needs 3 or more");
    }
    PrepareOutputDir(args.out_dir, args.overwrite);
    const fs::path out(args.out_dir);
    const auto t0 = std::chrono::steady_clock::now();
    // The ground-truth mesh: the built-in scene's, or one that ships with the dataset (Replica).
    const std::string gt_mesh =
        builtin ? (out / "scene" / "mesh_gt.ply").string() : GroundTruthMesh(args.dataset);
    Progress progress((builtin ? 7 : 5) + (!builtin && !gt_mesh.empty() ? 1 : 0) +
                          static_cast<int>(args.eyes_m.size()) + (args.tradeoffs ? 1 : 0),
                      args.quiet);
    json stages = json::object(), headline, skipped = json::object();
    std::string dataset = args.dataset;

    if (builtin) {
        progress.Begin("synth");
        SynthArgs synth;
        synth.out_dir = (out / "scene").string();
        synth.options = args.scene;
        synth.overwrite = true;  // inside DIR, which PrepareOutputDir has just checked
        RunSynth(synth);
        progress.End(&stages);
        dataset = synth.out_dir;
    }

    progress.Begin("info");
    InfoArgs info;
    info.dataset = dataset;
    info.reader = args.reader;
    info.json_out = (out / "info.json").string();
    const json ij = RunInfo(info);
    progress.End(&stages);

    progress.Begin("reconstruct");
    ReconstructArgs rec;
    rec.dataset = dataset;
    rec.reader = args.reader;
    rec.out_dir = (out / "reconstruction").string();
    rec.max_frames = frames_limit;
    rec.overwrite = true;
    rec.quiet = true;
    const json rj = RunReconstruct(rec);
    progress.End(&stages);

    if (!gt_mesh.empty()) {
        progress.Begin("eval mesh");
        EvalMeshArgs em;
        em.mesh_path = (out / "reconstruction" / "mesh.ply").string();
        em.gt_path = gt_mesh;
        em.options.crop_to_mesh = true;
        em.json_out = (out / "mesh_eval.json").string();
        const json mj = RunEvalMesh(em);
        progress.End(&stages);
        const json& acc = mj["result"]["accuracy_median_m"];
        headline["mesh"] = {
            {"accuracy_median_mm", acc.is_number() ? json(1e3 * acc.get<double>()) : json(nullptr)},
            {"completeness", mj["result"]["completeness"]},
            {"integrate_ms_median", rj["integrate_ms"]["median"]}};
    } else {
        skipped["eval mesh"] =
            "needs a ground-truth mesh: the built-in scene's, or a *_mesh.ply at the dataset's top "
            "(Replica)";
        headline["mesh"] = {{"accuracy_median_mm", nullptr},
                            {"completeness", nullptr},
                            {"integrate_ms_median", rj["integrate_ms"]["median"]},
                            {"skipped", skipped["eval mesh"]}};
    }

    progress.Begin("depth (single, integrated, carved)");
    DepthArgs depth;
    depth.dataset = dataset;
    depth.reader = args.reader;
    depth.out_dir = (out / "depth").string();
    depth.protocols = {DepthProtocol::kSingle, DepthProtocol::kIntegrated, DepthProtocol::kCarved};
    depth.options.width = args.depth_width;
    depth.options.height = args.depth_height;
    depth.max_frames = frames_limit;
    depth.overwrite = true;
    depth.quiet = true;
    const json dj = RunDepth(depth);
    progress.End(&stages);
    headline["depth"] = json::object();
    for (const json& p : dj["protocols"]) {
        json h = {{"completeness", p["completeness"]["mean"]},
                  {"frames_per_second", p["timing_ms"]["frames_per_second"]}};
        if (p["accuracy"].is_object()) h["median_abs_mm"] = 1e3 * p["accuracy"]["median_abs_m"].get<double>();
        headline["depth"][p["protocol"].get<std::string>()] = h;
    }

    // Every DIBR run of the demo reads the same frames at the views' size.
    const auto dibr_args = [&](const std::string& name, DepthProtocol protocol) {
        DibrArgs d;
        d.dataset = dataset;
        d.reader = args.reader;
        d.out_dir = (out / name).string();
        d.depth.protocol = protocol;
        d.depth.width = args.view_width;
        d.depth.height = args.view_height;
        d.max_frames = frames_limit;
        d.save_stages = true;
        d.overwrite = true;
        d.quiet = true;
        return d;
    };
    std::optional<Sequence> seq;
    std::optional<SyntheticScene> scene;
    if (builtin) {
        seq = OpenSequence(dataset);
        scene = SyntheticScene::CreateDefault(args.scene.seed);
    } else {
        skipped["view scores"] =
            "needs the exact view from the eye, which only the built-in scene's ray caster renders";
    }
    headline["views"] = json::object();
    for (const double eye : args.eyes_m) {
        const int cm = static_cast<int>(std::lround(eye * 100));
        const std::string name = "dibr_" + std::to_string(cm);
        progress.Begin(name + " (eye " + std::to_string(cm) + " cm, view" +
                       (builtin ? " + score)" : ")"));
        DibrArgs d = dibr_args(name, DepthProtocol::kIntegrated);
        d.eye_in_screen_m = {0, 0, eye};
        const json vj = RunDibr(d);
        json h = {{"frames_per_second", vj["frames_per_second"]["pipeline"]},
                  {"psnr_db", nullptr},
                  {"psnr_disoccluded_db", nullptr}};
        if (builtin) {
            const json ev = EvaluateViews(vj, out / name, *seq, *scene);
            h["psnr_db"] = ev["vantage"]["psnr_db_median"];
            h["psnr_disoccluded_db"] = ev["vantage"]["psnr_disoccluded_db_median"];
            if (ev.contains("camera_image")) {
                h["camera_image_psnr_db"] = ev["camera_image"]["psnr_db_median"];
                h["camera_image_psnr_disoccluded_db"] =
                    ev["camera_image"]["psnr_disoccluded_db_median"];
            }
        }
        progress.End(&stages);
        headline["views"][name] = h;
        if (!headline.contains("stage_ms")) {
            // Thesis Figure 5.4: the median per-frame cost of each stage of the first view.
            const json& t = vj["timing_ms"];
            const json& it = dj["protocols"][1]["timing_ms"];  // the integrated protocol
            headline["stage_ms"] = {{"restore", t["restore"]["median"]},
                                    {"warp", t["warp"]["median"]},
                                    {"disocclusion", t["disocclusion"]["median"]},
                                    {"fusion", it["fuse"]["median"]},
                                    {"raycast", it["depth"]["median"]},
                                    {"views_from", name}};
        }
    }

    // Thesis 5.2 (Figures 5.5, 5.6): each frame's colour rendered from its depth into the camera
    // of the output frame two earlier, against that real frame, for each depth protocol.
    progress.Begin("held-out views (frame i into frame i-2, three protocols)");
    headline["held_out_views"] = json::object();
    for (const DepthProtocol p :
         {DepthProtocol::kSingle, DepthProtocol::kIntegrated, DepthProtocol::kCarved}) {
        DibrArgs d = dibr_args(std::string("heldout_") + ToString(p), p);
        d.target_offset = -2;
        // The first two frames are only targets: N frames give N - 2 views.
        if (frames_limit > 0) d.max_frames = frames_limit - 2;
        const json vj = RunDibr(d);
        const json q = vj.value("quality", json::object());
        // The whole loop per frame under this protocol (its depth map, restoration, warp,
        // disocclusion, reading and writing): the thesis's frames per second (5.1).
        const json fps = vj.value("frames_per_second", json::object());
        headline["held_out_views"][ToString(p)] = {
            {"psnr_overlap_db", q.value("psnr_overlap_db_median", json())},
            {"ssim_overlap", q.value("ssim_overlap_median", json())},
            {"mae_overlap", q.value("mae_overlap_median", json())},
            {"frames_per_second", fps.value("wall", json())}};
    }
    progress.End(&stages);

    if (args.tradeoffs) {
        progress.Begin(
            "run time against error (fusion, restoration and view-size sweeps, with peers)");
        const json tj = RunTradeoffs(args, dataset, frames_limit, seq ? &*seq : nullptr,
                                     scene ? &*scene : nullptr, dibr_args);
        headline["tradeoffs"] = tj["headline"];
        progress.End(&stages);
    }

    progress.Begin("report");
    // demo.json first, so that the report can show the stage times and headline numbers.
    json j;
    j["out"] = args.out_dir;
    if (builtin) {
        j["scene"] = {{"frames", args.scene.num_color_frames},
                      {"size", {args.scene.width, args.scene.height}},
                      {"seed", args.scene.seed}};
    } else {
        j["dataset"] = {{"path", args.dataset},
                        {"format", ij["format"]},
                        {"depth_frames_used", depth_frames},
                        {"frames_limit", frames_limit}};
    }
    j["view_size"] = {args.view_width, args.view_height};
    j["depth_size"] = dj["protocols"][0]["size"];
    j["headline"] = headline;
    j["skipped_stages"] = skipped;
    j["stage_seconds"] = stages;
    WriteTextFileAtomic((out / "demo.json").string(), j.dump(2) + "\n");
    ReportArgs ra;
    ra.run_dir = args.out_dir;
    const json rep = RunReport(ra);
    progress.End(&stages);
    j["stage_seconds"] = stages;
    j["total_seconds"] =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    j["report"] = rep["report"];
    WriteTextFileAtomic((out / "demo.json").string(), j.dump(2) + "\n");
    return j;
}

std::string FormatDemo(const json& j) {
    std::ostringstream os;
    os.setf(std::ios::fixed);
    os.precision(1);
    const json& h = j["headline"];
    os << "report: " << j["report"].get<std::string>() << "\n";
    if (h["mesh"].contains("skipped")) {
        os << "mesh: accuracy not available for this dataset ("
           << h["mesh"]["skipped"].get<std::string>() << ")\n";
    } else {
        const json& acc = h["mesh"]["accuracy_median_mm"];
        os << "mesh: accuracy (median) " << (acc.is_number() ? acc.get<double>() : NAN)
           << " mm, completeness " << 100 * h["mesh"]["completeness"].get<double>() << " %\n";
    }
    for (const char* p : {"single", "integrated", "carved"}) {
        if (!h["depth"].contains(p)) continue;
        const json& d = h["depth"][p];
        os << "depth " << p << ": completeness " << 100 * d["completeness"].get<double>() << " %";
        if (d.contains("median_abs_mm")) {
            os << ", median |error| " << d["median_abs_mm"].get<double>() << " mm";
        }
        os << ", " << d["frames_per_second"].get<double>() << " frames/s (read, fuse, depth map, write)\n";
    }
    const auto db = [](const json& v) {
        std::ostringstream s;
        s.setf(std::ios::fixed);
        s.precision(2);
        if (v.is_number()) s << v.get<double>() << " dB"; else s << "-";
        return s.str();
    };
    const json skipped = j.value("skipped_stages", json::object());
    for (auto it = h["views"].begin(); it != h["views"].end(); ++it) {
        const json& v = *it;
        if (skipped.contains("view scores")) {
            os << it.key() << ": " << v["frames_per_second"].get<double>()
               << " frames/s; scores against the exact eye view not available for this dataset\n";
            continue;
        }
        os << it.key() << ": PSNR vs the exact eye view " << db(v["psnr_db"]);
        if (v.contains("camera_image_psnr_db")) {
            os << " (camera image unchanged: " << db(v["camera_image_psnr_db"]) << ")";
        }
        os << ", disoccluded pixels " << db(v["psnr_disoccluded_db"]);
        if (v.contains("camera_image_psnr_disoccluded_db")) {
            os << " (" << db(v["camera_image_psnr_disoccluded_db"]) << ")";
        }
        os << ", " << v["frames_per_second"].get<double>() << " frames/s\n";
    }
    if (h.contains("held_out_views")) {
        for (const char* p : {"single", "integrated", "carved"}) {
            if (!h["held_out_views"].contains(p)) continue;
            const json& v = h["held_out_views"][p];
            os << "frame i rendered into frame i-2 (" << p << " depth): PSNR "
               << db(v["psnr_overlap_db"]) << ", MAE "
               << (v["mae_overlap"].is_number() ? v["mae_overlap"].get<double>() : NAN)
               << " in the overlap";
            if (v.value("frames_per_second", json()).is_number())
                os << ", " << v["frames_per_second"].get<double>()
                   << " frames/s (depth protocol and view, the whole loop)";
            os << "\n";
        }
    }
    if (h.contains("stage_ms")) {
        const json& m = h["stage_ms"];
        const auto ms = [](const json& v) { return v.is_number() ? v.get<double>() : NAN; };
        os << "stages, median ms per frame: restore " << ms(m["restore"]) << ", warp "
           << ms(m["warp"]) << ", disocclusion " << ms(m["disocclusion"]) << " ("
           << m["views_from"].get<std::string>() << "), fusion " << ms(m["fusion"]) << ", raycast "
           << ms(m["raycast"]) << " (integrated depth)\n";
    }
    if (h.contains("tradeoffs")) {
        const json& t = h["tradeoffs"];
        const auto num = [](const json& v) { return v.is_number() ? v.get<double>() : NAN; };
        if (t.contains("fusion_1cm")) {
            os << "fusion at 1 cm (tradeoffs/):";
            for (auto it = t["fusion_1cm"].begin(); it != t["fusion_1cm"].end(); ++it) {
                os << " " << it.key() << " " << num((*it)["integrate_ms_median"])
                   << " ms/frame, median error " << std::setprecision(2)
                   << num((*it)["accuracy_median_mm"]) << std::setprecision(1) << " mm;";
            }
            if (t["fusion_1cm"].contains("vantage") &&
                t["fusion_1cm"]["vantage"]["speedup_vs_open3d_legacy"].is_number()) {
                os << " " << std::setprecision(2)
                   << t["fusion_1cm"]["vantage"]["speedup_vs_open3d_legacy"].get<double>()
                   << std::setprecision(1) << "x Open3D's speed";
            }
            os << "\n";
        }
        if (t.contains("restore")) {
            os << "restoration RMSE in the holes (tradeoffs/restore.json):";
            for (const char* m :
                 {"huber", "cv_inpaint_ns", "cv_inpaint_telea", "fgs_normalized_conv"}) {
                if (!t["restore"].contains(m)) continue;
                os << " " << m << " " << num(t["restore"][m]["rmse_mm"]) << " mm in "
                   << num(t["restore"][m]["median_ms"]) << " ms;";
            }
            os << "\n";
        }
    }
    os << "total " << j["total_seconds"].get<double>() << " s\n";
    return os.str();
}

void RegisterDemoCommand(CLI::App& app, CommandSet& set) {
    auto args = std::make_shared<DemoArgs>();
    auto size = std::make_shared<std::string>("320x180");
    auto scene_size = std::make_shared<std::string>();
    auto depth_size = std::make_shared<std::string>();
    auto format = std::make_shared<std::string>("auto");
    auto* cmd = app.add_subcommand(
        "demo",
        "The whole pipeline on the built-in scene (or on --dataset): synthesize, "
        "reconstruct, depth under three protocols, views at 15 and 20 cm, scores against "
        "the exact eye view, held-out views, report");
    cmd->add_option("--out", args->out_dir, "Output folder")->required();
    auto* dataset = cmd->add_option("--dataset", args->dataset,
                                    "An existing dataset instead of the built-in scene (the stages "
                                    "that need its ground truth are skipped)");
    auto* frames = cmd->add_option("--frames", args->scene.num_color_frames,
                                   "Colour frames of the scene; with --dataset, the first N "
                                   "frames of every stage (default all)")
                       ->capture_default_str();
    auto* seed = cmd->add_option("--seed", args->scene.seed, "Scene seed")->capture_default_str();
    auto* scene_size_opt =
        cmd->add_option("--scene-size", *scene_size, "Scene image size WxH (default 640x480)");
    dataset->excludes(seed)->excludes(scene_size_opt);
    cmd->add_option("--size", *size, "Virtual view size WxH")->capture_default_str();
    cmd->add_option("--depth-size", *depth_size,
                    "Size WxH of the depth protocols' maps (default the colour camera's)");
    AddReaderOptions(cmd, &args->reader, format.get());
    cmd->add_option("--eyes", args->eyes_m, "Eye distances in front of the screen centre, m")
            ->delimiter(',')
            ->capture_default_str();
    cmd->add_flag("--overwrite", args->overwrite, "Write into a folder that holds results");
    cmd->add_flag("--quiet", args->quiet, "No progress lines");
    auto no_tradeoffs = std::make_shared<bool>(false);
    cmd->add_flag("--no-tradeoffs", *no_tradeoffs,
                  "Skip the run-time-against-error sweeps (fusion voxel size with Open3D, "
                  "restoration with OpenCV's fills, view size)");
    cmd->add_option("--open3d-peer", args->open3d_peer,
                    "open3d_fusion_peer for the fusion sweep (default: bench/open3d_fusion_peer "
                    "next to this binary; without it the sweep runs vantage only)");
    set.Add(cmd, [args, size, scene_size, depth_size, format, frames, no_tradeoffs] {
        args->tradeoffs = !*no_tradeoffs;
        ApplyReaderFormat(*format, &args->reader);
        std::tie(args->view_width, args->view_height) = ParseImageSize(*size, "--size");
        if (!scene_size->empty()) {
            std::tie(args->scene.width, args->scene.height) = ParseImageSize(*scene_size, "--scene-size");
        }
        if (!depth_size->empty()) {
            std::tie(args->depth_width, args->depth_height) =
                ParseImageSize(*depth_size, "--depth-size");
        }
        if (!args->dataset.empty() && frames->count() > 0) {
            VANTAGE_CHECK_ARG(args->scene.num_color_frames > 0,
                              "--frames = " << args->scene.num_color_frames);
            args->max_frames = args->scene.num_color_frames;
        }
        std::cout << FormatDemo(RunDemo(*args));
        return 0;
    });
}

}  // namespace vantage::apps
