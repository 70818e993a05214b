// `vantage demo --out DIR`: the whole pipeline on the built-in scene in one process, the stages
// the README's main job runs (synth, info, reconstruct, eval mesh, depth under the three
// protocols, dibr at every eye distance, report), plus one score only the built-in scene allows:
// every virtual view against the exact view from the eye, rendered by the scene's own ray
// caster, next to the baseline of showing the camera image unchanged.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>

#include <opencv2/imgcodecs.hpp>

#include "apps/cli.h"
#include "apps/commands.h"
#include "apps/depth_command.h"
#include "apps/dibr_command.h"
#include "apps/reconstruct_command.h"
#include "datasets/atomic_file.h"
#include "datasets/image_io.h"
#include "apps/stats.h"
#include "datasets/synthetic.h"

namespace vantage::apps {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

PinholeIntrinsics IntrinsicsFromJson(const json& j) {
    PinholeIntrinsics K;
    K.fx = j.at("fx").get<double>();
    K.fy = j.at("fy").get<double>();
    K.cx = j.at("cx").get<double>();
    K.cy = j.at("cy").get<double>();
    K.width = j.at("width").get<int>();
    K.height = j.at("height").get<int>();
    return K;
}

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
    args.scene.Validate();
    VANTAGE_CHECK_ARG(args.view_width > 0 && args.view_height > 0,
                      "--size " << args.view_width << "x" << args.view_height);
    VANTAGE_CHECK_ARG(!args.eyes_m.empty(), "--eyes names no eye distance");
    for (const double e : args.eyes_m) {
        VANTAGE_CHECK_ARG(std::isfinite(e) && e > 0 && e < 10, "--eyes: distance " << e << " m");
    }
    // The held-out views render each output frame into the one two earlier: three depth frames
    // at least.
    const std::size_t depth_frames = SynthDepthTimestamps(args.scene).size();
    VANTAGE_CHECK_ARG(depth_frames >= 3, "--frames " << args.scene.num_color_frames << " gives "
                                                     << depth_frames
                                                     << " depth frames; the demo needs 3 or more");
    PrepareOutputDir(args.out_dir, args.overwrite);
    const fs::path out(args.out_dir);
    const auto t0 = std::chrono::steady_clock::now();
    Progress progress(7 + static_cast<int>(args.eyes_m.size()), args.quiet);
    json stages = json::object(), headline;

    progress.Begin("synth");
    SynthArgs synth;
    synth.out_dir = (out / "scene").string();
    synth.options = args.scene;
    synth.overwrite = true;  // inside DIR, which PrepareOutputDir has just checked
    RunSynth(synth);
    progress.End(&stages);

    progress.Begin("info");
    InfoArgs info;
    info.dataset = synth.out_dir;
    info.json_out = (out / "info.json").string();
    RunInfo(info);
    progress.End(&stages);

    progress.Begin("reconstruct");
    ReconstructArgs rec;
    rec.dataset = synth.out_dir;
    rec.out_dir = (out / "reconstruction").string();
    rec.overwrite = true;
    rec.quiet = true;
    const json rj = RunReconstruct(rec);
    progress.End(&stages);

    progress.Begin("eval mesh");
    EvalMeshArgs em;
    em.mesh_path = (out / "reconstruction" / "mesh.ply").string();
    em.gt_path = (out / "scene" / "mesh_gt.ply").string();
    em.options.crop_to_mesh = true;
    em.json_out = (out / "mesh_eval.json").string();
    const json mj = RunEvalMesh(em);
    progress.End(&stages);
    const json& acc = mj["result"]["accuracy_median_m"];
    headline["mesh"] = {{"accuracy_median_mm", acc.is_number() ? json(1e3 * acc.get<double>()) : json(nullptr)},
                        {"completeness", mj["result"]["completeness"]},
                        {"integrate_ms_median", rj["integrate_ms"]["median"]}};

    progress.Begin("depth (single, integrated, carved)");
    DepthArgs depth;
    depth.dataset = synth.out_dir;
    depth.out_dir = (out / "depth").string();
    depth.protocols = {DepthProtocol::kSingle, DepthProtocol::kIntegrated, DepthProtocol::kCarved};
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

    const Sequence seq = OpenSequence(synth.out_dir);
    const SyntheticScene scene = SyntheticScene::CreateDefault(args.scene.seed);
    headline["views"] = json::object();
    for (const double eye : args.eyes_m) {
        const int cm = static_cast<int>(std::lround(eye * 100));
        const std::string name = "dibr_" + std::to_string(cm);
        progress.Begin(name + " (eye " + std::to_string(cm) + " cm, view + score)");
        DibrArgs d;
        d.dataset = synth.out_dir;
        d.out_dir = (out / name).string();
        d.depth.width = args.view_width;
        d.depth.height = args.view_height;
        d.eye_in_screen_m = {0, 0, eye};
        d.save_stages = true;
        d.overwrite = true;
        d.quiet = true;
        const json vj = RunDibr(d);
        const json ev = EvaluateViews(vj, out / name, seq, scene);
        progress.End(&stages);
        json h = {{"frames_per_second", vj["frames_per_second"]["pipeline"]},
                  {"psnr_db", ev["vantage"]["psnr_db_median"]},
                  {"psnr_disoccluded_db", ev["vantage"]["psnr_disoccluded_db_median"]}};
        if (ev.contains("camera_image")) {
            h["camera_image_psnr_db"] = ev["camera_image"]["psnr_db_median"];
            h["camera_image_psnr_disoccluded_db"] = ev["camera_image"]["psnr_disoccluded_db_median"];
        }
        headline["views"][name] = h;
    }

    // Thesis 5.2 (Figures 5.5, 5.6): each frame's colour rendered from its depth into the camera
    // of the output frame two earlier, against that real frame, for each depth protocol.
    progress.Begin("held-out views (frame i into frame i-2, three protocols)");
    headline["held_out_views"] = json::object();
    for (const DepthProtocol p : {DepthProtocol::kSingle, DepthProtocol::kIntegrated, DepthProtocol::kCarved}) {
        const std::string name = std::string("heldout_") + ToString(p);
        DibrArgs d;
        d.dataset = synth.out_dir;
        d.out_dir = (out / name).string();
        d.depth.protocol = p;
        d.depth.width = args.view_width;
        d.depth.height = args.view_height;
        d.target_offset = -2;
        d.save_stages = true;
        d.overwrite = true;
        d.quiet = true;
        const json vj = RunDibr(d);
        const json q = vj.value("quality", json::object());
        headline["held_out_views"][ToString(p)] = {
            {"psnr_overlap_db", q.value("psnr_overlap_db_median", json())},
            {"ssim_overlap", q.value("ssim_overlap_median", json())},
            {"mae_overlap", q.value("mae_overlap_median", json())}};
    }
    progress.End(&stages);

    progress.Begin("report");
    // demo.json first, so that the report can show the stage times and headline numbers.
    json j;
    j["out"] = args.out_dir;
    j["scene"] = {{"frames", args.scene.num_color_frames},
                  {"size", {args.scene.width, args.scene.height}},
                  {"seed", args.scene.seed}};
    j["view_size"] = {args.view_width, args.view_height};
    j["headline"] = headline;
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
    const json& acc = h["mesh"]["accuracy_median_mm"];
    os << "mesh: accuracy (median) " << (acc.is_number() ? acc.get<double>() : NAN)
       << " mm, completeness " << 100 * h["mesh"]["completeness"].get<double>() << " %\n";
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
    for (auto it = h["views"].begin(); it != h["views"].end(); ++it) {
        const json& v = *it;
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
            os << "frame i rendered into frame i-2 (" << p << " depth): PSNR " << db(v["psnr_overlap_db"])
               << ", MAE " << (v["mae_overlap"].is_number() ? v["mae_overlap"].get<double>() : NAN)
               << " in the overlap\n";
        }
    }
    os << "total " << j["total_seconds"].get<double>() << " s\n";
    return os.str();
}

void RegisterDemoCommand(CLI::App& app, CommandSet& set) {
    auto args = std::make_shared<DemoArgs>();
    auto size = std::make_shared<std::string>("320x180");
    auto scene_size = std::make_shared<std::string>();
    auto* cmd = app.add_subcommand(
        "demo", "The whole pipeline on the built-in scene: synthesize, reconstruct, depth under "
                "three protocols, views at 15 and 20 cm, scores against the exact eye view, report");
    cmd->add_option("--out", args->out_dir, "Output folder")->required();
    cmd->add_option("--frames", args->scene.num_color_frames, "Colour frames of the scene")
            ->capture_default_str();
    cmd->add_option("--seed", args->scene.seed, "Scene seed")->capture_default_str();
    cmd->add_option("--scene-size", *scene_size, "Scene image size WxH (default 640x480)");
    cmd->add_option("--size", *size, "Virtual view size WxH")->capture_default_str();
    cmd->add_option("--eyes", args->eyes_m, "Eye distances in front of the screen centre, m")
            ->delimiter(',')
            ->capture_default_str();
    cmd->add_flag("--overwrite", args->overwrite, "Write into a folder that holds results");
    cmd->add_flag("--quiet", args->quiet, "No progress lines");
    set.Add(cmd, [args, size, scene_size] {
        std::tie(args->view_width, args->view_height) = ParseImageSize(*size, "--size");
        if (!scene_size->empty()) {
            std::tie(args->scene.width, args->scene.height) = ParseImageSize(*scene_size, "--scene-size");
        }
        std::cout << FormatDemo(RunDemo(*args));
        return 0;
    });
}

}  // namespace vantage::apps
