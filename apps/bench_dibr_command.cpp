// `vantage bench dibr`: view synthesis speed (built-in scene) and quality (Middlebury 2003
// teddy and cones, view 2 -> 6; sun3d_studyroom into the frame two earlier), baselines in the
// same run.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <limits>
#include <memory>
#include <opencv2/imgproc.hpp>
#include <opencv2/photo.hpp>
#include <random>
#include <sstream>

#include "apps/cli.h"
#include "apps/dibr_command.h"
#include "apps/scratch_dir.h"
#include "apps/stats.h"
#include "apps/view_options.h"
#include "datasets/image_io.h"
#include "datasets/resample.h"
#include "datasets/synthetic.h"

namespace vantage::apps {
namespace {

namespace fs = std::filesystem;

// Forward warping by point splatting (VSRS style): every valid pixel to its nearest target
// pixel, the nearest depth wins. Holes are the pixels no point hit.
struct ForwardWarp {
    ColorImage color;
    DepthImage depth;
    cv::Mat1b hole;
};

ForwardWarp ForwardSplat(const DepthImage& depth,
                         const ColorImage& color,
                         const PinholeIntrinsics& K,
                         const VirtualCamera& cam) {
    ForwardWarp f;
    f.depth = DepthImage(cam.K.height, cam.K.width, 0.f);
    f.color = ColorImage(cam.K.height, cam.K.width, cv::Vec3b(0, 0, 0));
    const Eigen::Isometry3f vfs = cam.source_from_virtual.inverse().cast<float>();
    for (int v = 0; v < depth.rows; ++v) {
        for (int u = 0; u < depth.cols; ++u) {
            const float z = depth(v, u);
            if (!IsValidDepth(z)) continue;
            const Eigen::Vector3f q = vfs * K.Unproject(float(u), float(v), z);
            if (q.z() <= 0.f) continue;
            const Eigen::Vector2f px = cam.K.Project(q);
            const int x = static_cast<int>(std::lround(px.x())), y = static_cast<int>(std::lround(px.y()));
            if (x < 0 || y < 0 || x >= cam.K.width || y >= cam.K.height) continue;
            float& d = f.depth(y, x);
            if (d == 0.f || q.z() < d) {
                d = q.z();
                f.color(y, x) = color(v, u);
            }
        }
    }
    f.hole = f.depth == 0.f;
    return f;
}

// iVSRS-style background-side row fill: a hole pixel takes the colour of the nearer-in-row
// non-hole pixel on the side whose depth is larger (the background).
ColorImage RowFill(const ForwardWarp& f) {
    ColorImage out = f.color.clone();
    for (int v = 0; v < out.rows; ++v) {
        for (int u = 0; u < out.cols; ++u) {
            if (!f.hole(v, u)) continue;
            int l = u, r = u;
            while (l >= 0 && f.hole(v, l)) --l;
            while (r < out.cols && f.hole(v, r)) ++r;
            const bool hl = l >= 0, hr = r < out.cols;
            if (!hl && !hr) continue;
            const int src = !hl ? r : !hr ? l : (f.depth(v, l) >= f.depth(v, r) ? l : r);
            out(v, u) = f.color(v, src);
        }
    }
    return out;
}

// Scores over all pixels, the holes, and the holes' disoccluded part (the target's true surface
// lies inside the source image there, hidden behind the foreground; the rest of the holes is
// the border the source camera never saw).
nlohmann::json Scores(const ColorImage& img,
                      const ColorImage& ref,
                      const cv::Mat1b& holes,
                      const cv::Mat1b& disoccluded) {
    return {{"psnr_all_db", Psnr(img, ref)},
            {"psnr_holes_db", Psnr(img, ref, holes)},
            {"psnr_disoccluded_db", Psnr(img, ref, disoccluded)},
            {"ssim_all", Ssim(img, ref)},
            {"ssim_holes", Ssim(img, ref, holes)},
            {"ssim_disoccluded", Ssim(img, ref, disoccluded)}};
}

nlohmann::json Middlebury(const std::string& root,
                          const std::string& name,
                          int runs,
                          const ViewSynthesisOptions& base) {
    const Sequence seq = OpenSequence(root);
    VANTAGE_CHECK_ARG(seq.depth.size() >= 2 && seq.color.size() >= 2, root << ": need views 2, 6");
    const DepthImage depth = seq.ReadDepth(0);
    const ColorImage color = seq.ReadColor(0);
    const ColorImage ref = seq.ReadColor(1);
    const PinholeIntrinsics K = seq.color_K;
    const VirtualCamera cam =
        ExplicitCamera(K, *seq.DepthPoseAt(seq.depth[0].t), *seq.DepthPoseAt(seq.depth[1].t));
    nlohmann::json j = {{"dataset", name}, {"size", {K.width, K.height}}};
    const DepthImage target_depth = seq.ReadDepth(1);  // ground truth of view 6
    cv::Mat1b holes, disoccluded;
    DepthImage restored;
    for (const DisocclusionMethod m :
         {DisocclusionMethod::kContourWeighted, DisocclusionMethod::kDepthAware}) {
        ViewSynthesisOptions o = base;
        o.disocclusion.method = m;
        ViewSynthesizer synth(o);
        std::vector<double> ms;
        ViewSynthesisResult r;
        for (int k = 0; k < runs; ++k) {
            r = synth.Render(depth, color, K, cam);
            ms.push_back(r.total_ms);
        }
        holes = r.warped.hole;
        disoccluded = DisoccludedPixels(holes, target_depth, K, cam);
        restored = r.restored;
        nlohmann::json s = Scores(r.color, ref, holes, disoccluded);
        s["ms"] = Median(ms);
        j["methods"]["ours_" + ToString(m)] = s;
    }
    // Baselines on the same restored depth, scored inside the same (mesh) holes.
    const ForwardWarp fw = ForwardSplat(restored, color, K, cam);
    std::vector<double> ns_ms, row_ms;
    ColorImage ns, row;
    for (int k = 0; k < runs; ++k) {
        const auto t0 = std::chrono::steady_clock::now();
        const ForwardWarp f = ForwardSplat(restored, color, K, cam);
        cv::Mat out;
        cv::inpaint(f.color, f.hole, out, 5, cv::INPAINT_NS);
        ns = ColorImage(out);
        ns_ms.push_back(
            std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
        const auto t1 = std::chrono::steady_clock::now();
        row = RowFill(ForwardSplat(restored, color, K, cam));
        row_ms.push_back(
            std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t1).count());
    }
    j["methods"]["forward_ns_r5"] = Scores(ns, ref, holes, disoccluded);
    j["methods"]["forward_ns_r5"]["ms"] = Median(ns_ms);
    j["methods"]["forward_row_fill"] = Scores(row, ref, holes, disoccluded);
    j["methods"]["forward_row_fill"]["ms"] = Median(row_ms);
    j["hole_pixels"] = cv::countNonZero(holes);
    j["disoccluded_pixels"] = cv::countNonZero(disoccluded);
    j["forward_hole_pixels"] = cv::countNonZero(fw.hole);
    return j;
}

nlohmann::json Speed(
    const Sequence& seq, int width, int height, int runs, const ViewSynthesisOptions& base) {
    nlohmann::json j = {{"size", {width, height}}};
    DepthProtocolOptions dopt;
    dopt.protocol = DepthProtocol::kSingle;
    dopt.width = width;
    dopt.height = height;
    DepthProtocolRunner runner(seq, dopt);
    const PinholeIntrinsics K = runner.output_K();
    const CropResize crop = CropResize::To(seq.color_K.width, seq.color_K.height, width, height);
    ScreenModel screen;
    screen.width_px = width;
    screen.height_px = height;
    const VirtualCamera cam = ScreenViewCamera(screen, {0, 0, 0.15});
    std::vector<std::pair<DepthImage, ColorImage>> frames;
    for (std::size_t i = 0; i < seq.depth.size(); ++i) {
        auto f = runner.Step(i);
        if (!f) continue;
        ColorImage c = seq.ReadColor(f->color_index);
        if (!crop.IsIdentity()) c = crop.Apply(c);
        frames.emplace_back(f->depth, c);
    }
    VANTAGE_CHECK_ARG(!frames.empty(), "no frames for the speed benchmark");
    for (const WarpBackend backend : {WarpBackend::kCpu, WarpBackend::kOsMesa}) {
        ViewSynthesisOptions o = base;
        o.warp.backend = backend;
        ViewSynthesizer synth(o);
        std::vector<double> restore, warp, disocc, total, holes;
        for (int k = 0; k <= runs; ++k) {
            for (const auto& [d, c] : frames) {
                const ViewSynthesisResult r = synth.Render(d, c, K, cam);
                if (k == 0) continue;  // warm-up pass dropped
                restore.push_back(r.restore_ms);
                warp.push_back(r.warp_ms);
                disocc.push_back(r.disocclusion_ms);
                total.push_back(r.total_ms);
                holes.push_back(static_cast<double>(r.hole_pixels));
            }
        }
        const double med = Median(total);
        j["backends"][ToString(backend)] = {{"restore_ms", Median(restore)},
                                            {"warp_ms", Median(warp)},
                                            {"disocclusion_ms", Median(disocc)},
                                            {"total_ms", med},
                                            {"frames_per_second", med > 0 ? 1e3 / med : 0.0},
                                            {"hole_pixels_median", Median(holes)},
                                            {"samples", total.size()}};
    }
    j["frames"] = frames.size();
    return j;
}

}  // namespace

nlohmann::json RunBenchDibr(const BenchDibrArgs& args) {
    VANTAGE_CHECK_ARG(args.runs >= 1, "--runs = " << args.runs);
    args.synthesis.Validate();
    nlohmann::json j;
    j["context"] = BenchContext();
    j["context"]["runs"] = args.runs;
    j["context"]["restore_iterations"] = args.synthesis.restore_tv.max_iterations;
    j["context"]["fill_iterations"] = args.synthesis.disocclusion.depth_tv.max_iterations;
    j["context"]["eye_in_screen_m"] = {0, 0, 0.15};
    // Speed: the built-in scene (sensor model on), single-frame depth, the eye at 15 cm.
    {
        ScratchDir tmp("vantage_bench_dibr_");
        SynthOptions so;
        so.num_color_frames = 12;
        WriteSyntheticSequence(so, tmp.path.string());
        const Sequence seq = OpenSequence(tmp.path.string());
        j["speed"] = nlohmann::json::array();
        for (const auto& [w, h] : {std::pair<int, int>{320, 180}, {640, 480}}) {
            std::cerr << "bench dibr: speed " << w << "x" << h << "\n";
            j["speed"].push_back(Speed(seq, w, h, args.runs, args.synthesis));
        }
    }
    // Quality: Middlebury view 2 -> 6.
    const fs::path mb = fs::path(args.datasets_root) / "middlebury2003_teddy_cones";
    j["middlebury"] = nlohmann::json::array();
    for (const char* name : {"teddy", "cones"}) {
        if (!fs::exists(mb / name)) {
            j["notes"].push_back("missing " + (mb / name).string());
            continue;
        }
        std::cerr << "bench dibr: " << name << "\n";
        j["middlebury"].push_back(
            Middlebury((mb / name).string(), name, std::max(1, args.runs / 2), args.synthesis));
    }
    // sun3d_studyroom: each frame into the pose two frames earlier, three protocols.
    const fs::path sun = fs::path(args.datasets_root) / "sun3d_studyroom";
    if (args.sun3d_frames > 0 && fs::exists(sun)) {
        j["sun3d"] = nlohmann::json::array();
        for (const DepthProtocol p :
             {DepthProtocol::kSingle, DepthProtocol::kIntegrated, DepthProtocol::kCarved}) {
            std::cerr << "bench dibr: sun3d " << ToString(p) << "\n";
            ScratchDir tmp("vantage_bench_dibr_");
            DibrArgs a;
            a.dataset = sun.string();
            a.out_dir = tmp.path.string();
            a.depth.protocol = p;
            a.synthesis = args.synthesis;
            a.target_offset = -2;
            a.max_frames = args.sun3d_frames;
            a.quiet = true;
            const nlohmann::json r = RunDibr(a);
            j["sun3d"].push_back({{"protocol", ToString(p)},
                                  {"frames", r["frames"]},
                                  {"psnr_overlap_db_median", r["quality"]["psnr_overlap_db_median"]},
                                  {"psnr_all_db_median", r["quality"]["psnr_all_db_median"]},
                                  {"pipeline_ms_median", r["timing_ms"]["pipeline"]["median"]}});
        }
    }
    WriteTextFileAtomic(args.json_out, j.dump(2) + "\n");
    return j;
}

std::string FormatBenchDibr(const nlohmann::json& r) {
    std::ostringstream os;
    os << std::fixed << std::setprecision(2);
    for (const auto& s : r["speed"]) {
        os << "speed " << s["size"][0] << "x" << s["size"][1] << ":\n";
        for (const auto& [name, b] : s["backends"].items()) {
            os << "  " << std::setw(7) << name << "  restore " << b["restore_ms"].get<double>()
               << " ms, warp " << b["warp_ms"].get<double>() << " ms, disocclusion "
               << b["disocclusion_ms"].get<double>() << " ms, total "
               << b["total_ms"].get<double>() << " ms = " << b["frames_per_second"].get<double>()
               << " frames/s\n";
        }
    }
    for (const auto& m : r["middlebury"]) {
        os << m["dataset"].get<std::string>() << " view 2 -> 6 (" << m["hole_pixels"]
           << " hole pixels, " << m["disoccluded_pixels"]
           << " of them disoccluded): PSNR all / holes / disoccluded dB, SSIM the same\n";
        for (const auto& [name, s] : m["methods"].items()) {
            os << "  " << std::setw(26) << std::left << name << std::right << " "
               << s["psnr_all_db"].get<double>() << " / " << s["psnr_holes_db"].get<double>()
               << " / " << s["psnr_disoccluded_db"].get<double>() << "   " << std::setprecision(4)
               << s["ssim_all"].get<double>() << " / " << s["ssim_holes"].get<double>() << " / "
               << s["ssim_disoccluded"].get<double>() << std::setprecision(2) << "   "
               << s["ms"].get<double>() << " ms\n";
        }
    }
    if (r.contains("sun3d")) {
        os << "sun3d_studyroom, each frame into the frame two earlier (median PSNR dB):\n";
        for (const auto& s : r["sun3d"]) {
            os << "  " << std::setw(10) << s["protocol"].get<std::string>() << " overlap "
               << s["psnr_overlap_db_median"].get<double>() << ", all "
               << s["psnr_all_db_median"].get<double>() << " (" << s["frames"] << " frames)\n";
        }
    }
    return os.str();
}

void RegisterBenchDibr(CLI::App& bench, CommandSet& set) {
    auto args = std::make_shared<BenchDibrArgs>();
    auto* cmd = bench.add_subcommand(
        "dibr", "View synthesis: speed, and quality vs forward warping + cv::inpaint NS / row fill");
    cmd->add_option("--datasets", args->datasets_root,
                    "Folder holding middlebury2003_teddy_cones and sun3d_studyroom")
        ->required();
    cmd->add_option("--json", args->json_out, "Result file")->capture_default_str();
    cmd->add_option("--runs", args->runs, "Timed runs per case (median)")->capture_default_str();
    cmd->add_option("--sun3d-frames", args->sun3d_frames, "sun3d frames per protocol (0 = skip)")
        ->capture_default_str();
    AddSolverCapOptions(cmd, &args->synthesis);
    set.Add(cmd, [args] {
        std::cout << FormatBenchDibr(RunBenchDibr(*args)) << "-> " << args->json_out << "\n";
        return 0;
    });
}

}  // namespace vantage::apps
