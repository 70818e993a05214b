#include "apps/dibr_command.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <deque>
#include <filesystem>
#include <iostream>
#include <limits>
#include <memory>
#include <numeric>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "apps/cli.h"
#include "apps/stats.h"
#include "apps/view_options.h"
#include "apps/restore_command.h"
#include "datasets/image_io.h"
#include "datasets/calibration_files.h"
#include "datasets/resample.h"
#include "datasets/synthetic.h"
#include "raycast/tsdf_raycaster.h"

namespace vantage::apps {
namespace {

namespace fs = std::filesystem;

nlohmann::json ToJson(const PinholeIntrinsics& K) {
    return {{"fx", K.fx}, {"fy", K.fy}, {"cx", K.cx}, {"cy", K.cy}, {"width", K.width},
            {"height", K.height}};
}

nlohmann::json ToJson(const Pose& p) {
    nlohmann::json rows = nlohmann::json::array();
    for (int r = 0; r < 4; ++r) {
        rows.push_back({p.matrix()(r, 0), p.matrix()(r, 1), p.matrix()(r, 2), p.matrix()(r, 3)});
    }
    return rows;
}

cv::Mat1f Luma(const ColorImage& c) {
    cv::Mat1b g;
    cv::cvtColor(c, g, cv::COLOR_BGR2GRAY);
    cv::Mat1f f;
    g.convertTo(f, CV_32F);
    return f;
}

void WriteWeights(const std::string& path, const cv::Mat1f& g) {
    cv::Mat1b b;
    g.convertTo(b, CV_8U, 255.0);
    WriteImage(path, b);
}

}  // namespace

cv::Mat1b DisoccludedPixels(const cv::Mat1b& holes,
                            const DepthImage& target_depth,
                            const PinholeIntrinsics& K_source,
                            const VirtualCamera& cam) {
    cv::Mat1b out(holes.size(), 0);
    const Eigen::Isometry3f sfv = cam.source_from_virtual.cast<float>();
    for (int v = 0; v < holes.rows; ++v) {
        for (int u = 0; u < holes.cols; ++u) {
            const float z = target_depth(v, u);
            if (!holes(v, u) || !IsValidDepth(z)) continue;
            const Eigen::Vector3f q = sfv * cam.K.Unproject(float(u), float(v), z);
            if (q.z() <= 0.f) continue;
            const Eigen::Vector2f px = K_source.Project(q);
            if (K_source.Contains(px.x(), px.y())) out(v, u) = 255;
        }
    }
    return out;
}

double Psnr(const ColorImage& a, const ColorImage& b, const cv::Mat1b& mask) {
    VANTAGE_CHECK_ARG(a.size() == b.size(), "PSNR of images of different sizes");
    double sq = 0;
    std::int64_t n = 0;
    for (int v = 0; v < a.rows; ++v) {
        for (int u = 0; u < a.cols; ++u) {
            if (!mask.empty() && !mask(v, u)) continue;
            for (int k = 0; k < 3; ++k) {
                const double d = double(a(v, u)[k]) - b(v, u)[k];
                sq += d * d;
            }
            n += 3;
        }
    }
    if (n == 0) return std::numeric_limits<double>::quiet_NaN();
    const double mse = sq / n;
    return mse == 0 ? std::numeric_limits<double>::infinity() : 10 * std::log10(255.0 * 255.0 / mse);
}

double MeanAbsError(const ColorImage& a, const ColorImage& b, const cv::Mat1b& mask) {
    VANTAGE_CHECK_ARG(a.size() == b.size(), "MAE of images of different sizes");
    double sum = 0;
    std::int64_t n = 0;
    for (int v = 0; v < a.rows; ++v) {
        for (int u = 0; u < a.cols; ++u) {
            if (!mask.empty() && !mask(v, u)) continue;
            for (int k = 0; k < 3; ++k) sum += std::abs(double(a(v, u)[k]) - b(v, u)[k]);
            n += 3;
        }
    }
    return n ? sum / n : std::numeric_limits<double>::quiet_NaN();
}

double Ssim(const ColorImage& a, const ColorImage& b, const cv::Mat1b& mask) {
    VANTAGE_CHECK_ARG(a.size() == b.size(), "SSIM of images of different sizes");
    const cv::Mat1f x = Luma(a), y = Luma(b);
    const cv::Size win(11, 11);
    const double s = 1.5;
    cv::Mat1f mx, my, xx, yy, xy;
    cv::GaussianBlur(x, mx, win, s);
    cv::GaussianBlur(y, my, win, s);
    cv::GaussianBlur(x.mul(x), xx, win, s);
    cv::GaussianBlur(y.mul(y), yy, win, s);
    cv::GaussianBlur(x.mul(y), xy, win, s);
    const double c1 = std::pow(0.01 * 255, 2), c2 = std::pow(0.03 * 255, 2);
    double sum = 0;
    std::int64_t n = 0;
    for (int v = 0; v < x.rows; ++v) {
        for (int u = 0; u < x.cols; ++u) {
            if (!mask.empty() && !mask(v, u)) continue;
            const double ux = mx(v, u), uy = my(v, u);
            const double vx = xx(v, u) - ux * ux, vy = yy(v, u) - uy * uy;
            const double cxy = xy(v, u) - ux * uy;
            sum += ((2 * ux * uy + c1) * (2 * cxy + c2)) /
                   ((ux * ux + uy * uy + c1) * (vx + vy + c2));
            ++n;
        }
    }
    return n ? sum / n : std::numeric_limits<double>::quiet_NaN();
}

nlohmann::json RunDibr(const DibrArgs& args) {
    VANTAGE_CHECK_ARG(!args.out_dir.empty(), "--out is required");
    VANTAGE_CHECK_ARG(args.stride >= 1, "--stride = " << args.stride);
    VANTAGE_CHECK_ARG(args.max_frames >= 0, "--max-frames = " << args.max_frames);
    VANTAGE_CHECK_ARG(!args.target_offset || *args.target_offset <= 0,
                      "--target-offset = " << *args.target_offset
                                           << ": only earlier frames (K <= 0) can be targets");
    VANTAGE_CHECK_ARG(args.target_pose_file.empty() == args.target_intrinsics_file.empty(),
                      "--target-pose and --target-intrinsics go together");
    VANTAGE_CHECK_ARG(!(args.target_offset && !args.target_pose_file.empty()),
                      "--target-offset and --target-pose exclude each other");
    VANTAGE_CHECK_ARG(!args.history || args.depth.protocol != DepthProtocol::kSingle,
                      "--history needs a fused volume: --protocol integrated or carved");
    args.synthesis.Validate();
    const Sequence seq = OpenSequence(args.dataset, args.reader);
    VANTAGE_CHECK_ARG(!seq.color.empty(), args.dataset << " has no colour frames");
    DepthProtocolOptions dopt = args.depth;
    if (args.history) dopt.fusion.integrate_color = true;
    DepthProtocolRunner runner(seq, dopt);
    const PinholeIntrinsics K = runner.output_K();
    const CropResize crop = CropResize::To(seq.color_K.width, seq.color_K.height, K.width, K.height);

    // The target camera.
    enum class Mode { kScreen, kPose, kOffset } mode = Mode::kScreen;
    ScreenModel screen = args.screen;
    if (!args.screen_px_given) {
        screen.width_px = K.width;
        screen.height_px = K.height;
    }
    VirtualCamera screen_cam;
    Pose world_from_target = Pose::Identity();
    PinholeIntrinsics K_target = K;
    if (args.target_offset) {
        mode = Mode::kOffset;
    } else if (!args.target_pose_file.empty()) {
        mode = Mode::kPose;
        world_from_target = ReadPoseFile(args.target_pose_file);
        K_target = ReadCameraFile(args.target_intrinsics_file, K.width, K.height);
        K_target.Validate();
    } else {
        screen_cam = ScreenViewCamera(screen, args.eye_in_screen_m);
    }

    const fs::path out(args.out_dir);
    const std::string summary_path = (out / "summary.json").string();
    PrepareOutputDir(args.out_dir, args.overwrite);
    std::error_code ec;
    for (const char* sub : {"color", "depth"}) fs::create_directories(out / sub, ec);
    if (args.save_stages) fs::create_directories(out / "stages", ec);
    if (ec) throw IoError(args.out_dir, "cannot create the output folder: " + ec.message());

    ViewSynthesizer synth(args.synthesis);
    std::unique_ptr<TsdfRaycaster> caster;
    struct Past {
        Pose world_from_color;
        ColorImage color;
    };
    std::deque<Past> past;
    const std::size_t keep = args.target_offset ? static_cast<std::size_t>(-*args.target_offset) : 0;

    std::vector<double> restore_ms, warp_ms, disocc_ms, history_ms, total_ms, psnr_overlap,
        psnr_all, ssim_overlap, mae_overlap;
    nlohmann::json per_frame = nlohmann::json::array();
    std::size_t frames = 0, skipped_no_target = 0;
    long last_color = -1;
    const auto t_start = std::chrono::steady_clock::now();
    for (std::size_t i = 0; i < seq.depth.size(); ++i) {
        if (args.max_frames > 0 && frames >= static_cast<std::size_t>(args.max_frames)) break;
        const bool wanted = i % static_cast<std::size_t>(args.stride) == 0;
        auto f = runner.Step(i, wanted);
        if (!f || !wanted || static_cast<long>(f->color_index) == last_color) continue;
        last_color = static_cast<long>(f->color_index);
        ColorImage color = seq.ReadColor(f->color_index);
        if (!crop.IsIdentity()) color = crop.Apply(color);

        VirtualCamera cam = screen_cam;
        const ColorImage* target_color = nullptr;
        if (mode == Mode::kPose) {
            cam = ExplicitCamera(K_target, f->world_from_color, world_from_target);
        } else if (mode == Mode::kOffset) {
            if (past.size() < keep) {
                past.push_back({f->world_from_color, color});
                ++skipped_no_target;
                continue;
            }
            if (keep > 0) {
                cam = ExplicitCamera(K, f->world_from_color, past.front().world_from_color);
                target_color = &past.front().color;
            } else {
                cam = ExplicitCamera(K, f->world_from_color, f->world_from_color);
            }
        }
        RaycastImage hist;
        double hist_ms = 0;
        if (args.history && runner.volume()) {
            if (!caster) caster = std::make_unique<TsdfRaycaster>(*runner.volume());
            RaycastOptions ro = args.depth.raycast;
            ro.color = true;
            hist = caster->Render(cam.K, f->world_from_color * cam.source_from_virtual, ro);
            hist_ms = hist.seconds * 1e3;
        }
        const ViewSynthesisResult r = synth.Render(f->depth, color, K, cam, hist.depth, hist.color);
        ++frames;
        restore_ms.push_back(r.restore_ms);
        warp_ms.push_back(r.warp_ms);
        disocc_ms.push_back(r.disocclusion_ms);
        history_ms.push_back(hist_ms);
        total_ms.push_back(r.total_ms + hist_ms);

        const std::string name = FormatTimestampSeconds(f->color_t);
        WriteImage((out / "color" / (name + ".png")).string(), r.color);
        WriteDepthPng((out / "depth" / (name + ".png")).string(), r.depth, 1000.0);
        if (args.save_stages && !r.skipped) {
            const fs::path s = out / "stages";
            WriteDepthPng((s / (name + "_a_input_depth.png")).string(), f->depth, 1000.0);
            WriteImage((s / (name + "_b_input_color.png")).string(), color);
            WriteDepthPng((s / (name + "_c_restored_depth.png")).string(), r.restored, 1000.0);
            WriteDepthPng((s / (name + "_d_warped_depth.png")).string(), r.warped.depth, 1000.0);
            WriteImage((s / (name + "_e_warped_color.png")).string(), r.warped.color);
            WriteImage((s / (name + "_e_holes.png")).string(), r.warped.hole);
            WriteImage((s / (name + "_e_contour.png")).string(), r.warped.contour);
            WriteWeights((s / (name + "_e_weights.png")).string(), r.weights);
            WriteDepthPng((s / (name + "_f_filled_depth.png")).string(), r.depth, 1000.0);
            WriteImage((s / (name + "_g_filled_color.png")).string(), r.color);
        }
        nlohmann::json fj = {{"t", name},
                             {"depth_index", f->depth_index},
                             {"color_index", f->color_index},
                             {"skipped", r.skipped},
                             {"holes", r.hole_pixels},
                             {"history_pixels", r.history_pixels},
                             {"restore_ms", r.restore_ms},
                             {"warp_ms", r.warp_ms},
                             {"disocclusion_ms", r.disocclusion_ms},
                             {"history_ms", hist_ms}};
        if (target_color) {
            cv::Mat1b overlap;
            if (r.skipped) {
                overlap = cv::Mat1b(K.height, K.width, std::uint8_t{255});
            } else {
                cv::bitwise_not(r.warped.hole, overlap);
            }
            const double po = Psnr(r.color, *target_color, overlap);
            const double pa = Psnr(r.color, *target_color);
            const double so = Ssim(r.color, *target_color, overlap);
            const double mo = MeanAbsError(r.color, *target_color, overlap);
            fj["psnr_overlap_db"] = po;
            fj["psnr_all_db"] = pa;
            fj["ssim_overlap"] = so;
            fj["mae_overlap"] = mo;
            if (std::isfinite(po)) psnr_overlap.push_back(po);
            if (std::isfinite(pa)) psnr_all.push_back(pa);
            if (std::isfinite(so)) ssim_overlap.push_back(so);
            if (std::isfinite(mo)) mae_overlap.push_back(mo);
            if (args.save_stages) {
                // The thesis's difference image (Figure 5.6): |rendered - real| per pixel, the
                // pixels outside the overlap black.
                cv::Mat diff;
                cv::absdiff(r.color, *target_color, diff);
                cv::Mat3b masked = cv::Mat3b::zeros(diff.size());
                diff.copyTo(masked, overlap);
                WriteImage((out / "stages" / (name + "_h_difference.png")).string(), masked);
            }
        }
        per_frame.push_back(fj);
        if (mode == Mode::kOffset && keep > 0) {
            past.pop_front();
            past.push_back({f->world_from_color, color});
        }
        if (!args.quiet) {
            std::cerr << "dibr frame " << frames << ": " << r.hole_pixels << " holes, "
                      << r.total_ms << " ms\n";
        }
    }
    const double wall_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
    if (frames == 0) throw IoError(seq.root, "no frame gave a view (no poses, colour or target)");
    const double pipeline_s = std::accumulate(total_ms.begin(), total_ms.end(), 0.0) / 1e3;

    nlohmann::json j;
    j["dataset"] = seq.root;
    j["protocol"] = ToString(args.depth.protocol);
    j["size"] = {K.width, K.height};
    j["source_intrinsics"] = ToJson(K);
    j["frames"] = frames;
    j["frames_without_target"] = skipped_no_target;
    if (mode == Mode::kScreen) {
        j["target"] = {{"mode", "screen"},
                       {"eye_in_screen_m",
                        {args.eye_in_screen_m.x(), args.eye_in_screen_m.y(), args.eye_in_screen_m.z()}},
                       {"screen",
                        {{"width_m", screen.width_m},
                         {"height_m", screen.height_m},
                         {"width_px", screen.width_px},
                         {"height_px", screen.height_px},
                         {"camera_in_screen_m",
                          {screen.camera_in_screen_m.x(), screen.camera_in_screen_m.y(),
                           screen.camera_in_screen_m.z()}}}},
                       {"intrinsics", ToJson(screen_cam.K)},
                       {"source_from_virtual", ToJson(screen_cam.source_from_virtual)}};
    } else if (mode == Mode::kPose) {
        j["target"] = {{"mode", "pose"},
                       {"world_from_target", ToJson(world_from_target)},
                       {"intrinsics", ToJson(K_target)}};
    } else {
        j["target"] = {{"mode", "offset"}, {"offset", *args.target_offset}};
    }
    const auto& so = args.synthesis;
    j["options"] = {{"restore", so.restore},
                    {"restore_tv", ToJson(so.restore_tv)},
                    {"restore_weights", ToJson(so.restore_weights)},
                    {"warp",
                     {{"split_rule", ToString(so.warp.split_rule)},
                      {"split_threshold_m", so.warp.split_threshold_m},
                      {"split_relative_per_m", so.warp.split_relative_per_m},
                      {"near_m", so.warp.near_m},
                      {"backend", ToString(so.warp.backend)}}},
                    {"disocclusion",
                     {{"method", ToString(so.disocclusion.method)},
                      {"contour_weight", so.disocclusion.contour_weight},
                      {"contour_dilate_px", so.disocclusion.contour_dilate_px},
                      {"depth_jump_m", so.disocclusion.depth_jump_m},
                      {"depth_tv", ToJson(so.disocclusion.depth_tv)},
                      {"color_tv", ToJson(so.disocclusion.color_tv)}}},
                    {"history", args.history}};
    j["timing_ms"] = {{"restore", TimingJson(restore_ms)},
                      {"warp", TimingJson(warp_ms)},
                      {"disocclusion", TimingJson(disocc_ms)},
                      {"history_raycast", TimingJson(history_ms)},
                      {"pipeline", TimingJson(total_ms)}};
    j["frames_per_second"] = {
        {"pipeline", pipeline_s > 0 ? frames / pipeline_s : 0.0},
        {"wall", wall_s > 0 ? frames / wall_s : 0.0},
        {"note",
         "pipeline: restore + warp + disocclusion (+ history raycast) per frame; wall: the whole "
         "loop with depth protocol, reading and writing"}};
    if (!psnr_all.empty()) {
        j["quality"] = {{"psnr_overlap_db_median", Quantile(psnr_overlap, 0.5)},
                        {"psnr_all_db_median", Quantile(psnr_all, 0.5)},
                        {"ssim_overlap_median", ssim_overlap.empty() ? nlohmann::json(nullptr)
                                                                     : nlohmann::json(Quantile(ssim_overlap, 0.5))},
                        {"mae_overlap_median", mae_overlap.empty() ? nlohmann::json(nullptr)
                                                                   : nlohmann::json(Quantile(mae_overlap, 0.5))},
                        {"note", "against the real colour of the target frame; overlap = pixels "
                                 "the warp covered"}};
    }
    j["per_frame"] = per_frame;
    j["outputs"] = {{"color_dir", (out / "color").string()}, {"depth_dir", (out / "depth").string()},
                    {"depth_png_units_per_m", 1000}};
    WriteTextFileAtomic(summary_path, j.dump(2) + "\n");
    return j;
}

void RegisterDibrCommand(CLI::App& app, CommandSet& set) {
    auto args = std::make_shared<DibrArgs>();
    auto text = std::make_shared<ViewFlagText>();
    auto offset = std::make_shared<int>(1);
    auto* cmd = app.add_subcommand(
        "dibr", "The view through the tablet: restore, warp to the eye's off-axis camera, fill "
                "the disocclusions");
    AddViewOptions(cmd, args.get(), text.get());
    auto* off = cmd->add_option("--target-offset", *offset,
                                "Render each frame into the pose and camera of the frame K "
                                "earlier (K <= 0, e.g. -2)");
    auto* pose = cmd->add_option("--target-pose", args->target_pose_file,
                                 "world_from_target (row-major 4x4 text) of an explicit camera");
    cmd->add_option("--target-intrinsics", args->target_intrinsics_file,
                    "Its intrinsics (3x3 text at the output size, or Open3D JSON)");
    off->excludes(pose);
    cmd->add_flag("--history", args->history,
                  "Fill disocclusions from a raycast of the fused volume first");
    cmd->add_flag("--save-stages", args->save_stages, "Also write the intermediate images");
    set.Add(cmd, [args, text, offset, off] {
        ApplyViewOptions(*text, args.get());
        if (off->count() > 0) args->target_offset = *offset;
        const auto j = RunDibr(*args);
        std::cout << "dibr: " << j["frames"] << " views (" << j["protocol"].get<std::string>()
                  << ", pipeline " << j["frames_per_second"]["pipeline"].get<double>()
                  << " frames/s) -> " << args->out_dir << "\n";
        return 0;
    });
}

}  // namespace vantage::apps
