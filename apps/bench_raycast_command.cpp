// `vantage bench raycast`: the TSDF raycaster against the OSMesa mesh renderer and OpenVDB's
// LevelSetRayIntersector on the same volume and poses, with accuracy against ground truth.
#include <openvdb/tools/RayIntersector.h>
#include <tbb/blocked_range.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <map>
#include <memory>
#include <sstream>
#include <thread>

#include "apps/cli.h"
#include "apps/process.h"
#include "apps/stats.h"
#include "apps/depth_command.h"
#include "apps/reconstruct_command.h"
#include "datasets/image_io.h"
#include "datasets/resample.h"
#include "datasets/synthetic.h"
#include "fusion/mesh.h"
#include "raycast/mesh_renderer.h"
#include "raycast/tsdf_raycaster.h"

namespace vantage::apps {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

struct BenchRaycastArgs {
    std::string dataset;  // "" = the built-in scene, written to out_dir/scene
    ReaderOptions reader;
    std::string out_dir = "out/bench/raycast";
    bool overwrite = false;
    double voxel_size_m = 0.01;
    int max_fused = 0;          // depth frames fused, 0 = all
    int poses = 10;             // colour poses rendered
    int repeats = 3;            // renders per pose and engine (the median is kept)
    int width = 0, height = 0;  // --size
    int peer_poses = 2;         // poses for the slow OpenVDB intersector
    std::string open3d_peer;    // open3d_fusion_peer; "" = bench/ next to this binary
    bool open3d = true;         // run Open3D's VoxelBlockGrid::RayCast when the peer exists
    bool only_vantage = false;  // the coarse-to-fine raycaster alone (for profiling)
    float flat_voxels = RaycastOptions{}.interpolate_flat_voxels;  // for the default variants
    int coarse_spacing = RaycastOptions{}.coarse_spacing;          // for the coarse-to-fine ones
    std::vector<float> flat_sweep;  // more 2-thread rows, one per flat tolerance (voxels)
};

double MsSince(Clock::time_point t0) {
    return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

/// OpenVDB's level-set intersector, one world-space ray per pixel, rows in parallel.
DepthImage OpenVdbRaycast(const TsdfVolume& v, const PinholeIntrinsics& K, const Pose& pose) {
    DepthImage out(K.height, K.width, 0.f);
    const Pose cam_from_world = pose.inverse();
    tbb::parallel_for(tbb::blocked_range<int>(0, K.height), [&](const tbb::blocked_range<int>& r) {
        openvdb::tools::LevelSetRayIntersector<openvdb::FloatGrid> lsri(v.tsdf());
        const Eigen::Vector3d o = pose.translation();
        for (int y = r.begin(); y != r.end(); ++y) {
            for (int x = 0; x < K.width; ++x) {
                const Eigen::Vector3d d =
                    pose.linear() * Eigen::Vector3d((x - K.cx) / K.fx, (y - K.cy) / K.fy, 1.0);
                openvdb::math::Ray<double> ray(openvdb::Vec3d(o.x(), o.y(), o.z()),
                                               openvdb::Vec3d(d.x(), d.y(), d.z()).unit());
                openvdb::Vec3d hit;
                if (lsri.intersectsWS(ray, hit)) {
                    out(y, x) = static_cast<float>(
                        (cam_from_world * Eigen::Vector3d(hit.x(), hit.y(), hit.z())).z());
                }
            }
        }
    });
    return out;
}

/// Open3D 0.16's VoxelBlockGrid::RayCast at the same poses, in the peer process (Open3D is
/// linked into nothing else): it fuses the same depth frames itself (same voxel size,
/// truncation, depth range; with colour, as its depth-only integration rejects Float32 depth),
/// then raycasts each pose `repeats` times. Its engine row, or null
/// with a note when it failed.
template <typename Accuracy>
nlohmann::json RunOpen3dRaycastPeer(const BenchRaycastArgs& a,
                              const std::string& peer,
                              const Sequence& seq,
                              const FusionOptions& fo,
                              const PinholeIntrinsics& K,
                              const std::vector<std::size_t>& frames,
                              const Accuracy& accuracy,
                              std::vector<std::string>* notes) {
    const fs::path dir = fs::path(a.out_dir) / "open3d";
    fs::remove_all(dir);
    fs::create_directories(dir);
    nlohmann::json spec = {{"width", K.width}, {"height", K.height}, {"fx", K.fx},
                           {"fy", K.fy},       {"cx", K.cx},         {"cy", K.cy}};
    spec["world_from_cam"] = nlohmann::json::array();
    for (const std::size_t i : frames) {
        const Eigen::Matrix4d m = seq.ColorPoseAt(seq.color[i].t)->matrix();
        std::vector<double> row_major;
        for (int r = 0; r < 4; ++r) {
            for (int c = 0; c < 4; ++c) row_major.push_back(m(r, c));
        }
        spec["world_from_cam"].push_back(row_major);
    }
    const std::string poses = (dir / "poses.json").string();
    WriteTextFileAtomic(poses, spec.dump() + "\n");
    std::ostringstream vs, ts, dmin, dmax;
    vs << std::setprecision(17) << a.voxel_size_m;
    ts << std::setprecision(17) << fo.trunc_voxels;
    dmin << std::setprecision(17) << fo.depth_min_m;
    dmax << std::setprecision(17) << fo.depth_max_m;
    std::vector<std::string> argv = {peer,
                                     seq.root,
                                     "--engine",
                                     "tensor",
                                     "--voxel-size",
                                     vs.str(),
                                     "--trunc-voxels",
                                     ts.str(),
                                     "--depth-min",
                                     dmin.str(),
                                     "--depth-max",
                                     dmax.str(),
                                     "--max-frames",
                                     std::to_string(a.max_fused),
                                     "--no-mesh",
                                     "--raycast",
                                     poses,
                                     "--raycast-repeats",
                                     std::to_string(a.repeats),
                                     "--out",
                                     (dir / "run").string(),
                                     "--format",
                                     ToString(a.reader.format),
                                     "--camera",
                                     a.reader.tum_camera};
    if (!a.reader.intrinsics_file.empty()) {
        argv.insert(argv.end(), {"--intrinsics", a.reader.intrinsics_file});
    }
    if (a.reader.depth_scale > 0) {
        argv.insert(argv.end(), {"--depth-scale", std::to_string(a.reader.depth_scale)});
    }
    const std::string log = (dir / "log.txt").string();
    const int rc =
        RunProcess(argv, {{"OMP_WAIT_POLICY", "passive"}, {"OMP_NUM_THREADS", "2"}}, log);
    const nlohmann::json summary = ReadJsonFile((dir / "run" / "summary.json").string());
    if (rc != 0 || summary.is_null() || !summary["raycast"].is_object()) {
        notes->push_back("Open3D peer failed (exit " + std::to_string(rc) + "), see " + log);
        return nullptr;
    }
    const std::vector<double> ms = summary["raycast"]["ms_per_pose"].get<std::vector<double>>();
    std::vector<DepthImage> maps;
    DepthEncoding tiff;
    tiff.kind = DepthEncoding::Kind::kFloatMeters;
    for (std::size_t k = 0; k < ms.size(); ++k) {
        maps.push_back(ReadDepthImage(
            (dir / "run" / "raycast" / (std::to_string(k) + ".tiff")).string(), tiff));
    }
    nlohmann::json e = {{"engine", "Open3D VoxelBlockGrid::RayCast (its own fusion)"},
                        {"threads", 2},
                        {"ms_median", Median(ms)},
                        {"ms_p90", Quantile(ms, 0.9)},
                        {"open3d_version", summary["open3d_version"]},
                        {"blocks", summary["volume"]["blocks_active"]}};
    e.update(accuracy(maps));
    return e;
}

nlohmann::json RunBenchRaycast(const BenchRaycastArgs& a) {
    VANTAGE_CHECK_ARG(a.poses > 0 && a.repeats > 0 && a.max_fused >= 0 && a.peer_poses >= 0,
                      "bench raycast: --poses, --repeats > 0, --frames, --peer-poses >= 0");
    PrepareOutputDir(a.out_dir, a.overwrite);
    std::string dataset = a.dataset;
    if (dataset.empty()) {
        dataset = (fs::path(a.out_dir) / "scene").string();
        if (!fs::exists(fs::path(dataset) / "rgb.txt"))
            WriteSyntheticSequence(SynthOptions{}, dataset);
    }
    const Sequence seq = OpenSequence(dataset, a.reader);
    FusionOptions fo;
    fo.voxel_size_m = a.voxel_size_m;
    TsdfVolume volume(fo);
    std::size_t fused = 0;
    for (std::size_t i = 0; i < seq.depth.size(); ++i) {
        if (a.max_fused > 0 && fused == static_cast<std::size_t>(a.max_fused)) break;
        const auto f = seq.LoadDepthFrame(i);
        if (!f) continue;
        volume.Integrate(*f);
        ++fused;
    }
    VANTAGE_CHECK_ARG(fused > 0, "bench raycast: no depth frame with a pose in " << dataset);
    const PinholeIntrinsics K =
        a.width > 0 ? CropResize::To(seq.color_K.width, seq.color_K.height, a.width, a.height)
                          .Apply(seq.color_K)
                    : seq.color_K;
    const CropResize crop =
        CropResize::To(seq.color_K.width, seq.color_K.height, K.width, K.height);
    // Poses: colour frames spread over the sequence.
    std::vector<std::size_t> frames;
    for (int k = 0; k < a.poses; ++k) {
        const std::size_t i = seq.color.size() * (2 * k + 1) / (2 * a.poses);
        if (seq.ColorPoseAt(seq.color[i].t)) frames.push_back(i);
    }
    VANTAGE_CHECK_ARG(!frames.empty(), "bench raycast: no colour frame has a pose");
    std::map<Timestamp, std::size_t> gt_of;
    for (std::size_t g = 0; g < seq.gt_depth.size(); ++g) gt_of[seq.gt_depth[g].t] = g;

    nlohmann::json engines = nlohmann::json::array();
    const auto accuracy = [&](const std::vector<DepthImage>& maps) -> nlohmann::json {
        std::vector<double> med, p90, over, complete;
        for (std::size_t k = 0; k < maps.size(); ++k) {
            complete.push_back(static_cast<double>(cv::countNonZero(maps[k])) / maps[k].total());
            const auto g = gt_of.find(seq.color[frames[k]].t);
            if (g == gt_of.end()) continue;
            DepthImage gt = seq.ReadGtDepth(g->second);
            if (K != seq.color_K) gt = crop.Apply(gt);
            const DepthErrorStats e = CompareDepth(maps[k], gt);
            if (e.compared == 0) continue;
            med.push_back(e.median_abs_m);
            p90.push_back(e.p90_abs_m);
            over.push_back(e.frac_over_2cm);
        }
        // Medians over the poses of each pose's statistic.
        const auto median_or_null = [](const std::vector<double>& x) {
            return x.empty() ? nlohmann::json(nullptr) : nlohmann::json(Median(x));
        };
        nlohmann::json j = {{"completeness", Median(complete)}};
        j["median_abs_error_m"] = median_or_null(med);
        j["p90_abs_error_m"] = median_or_null(p90);
        j["fraction_over_2cm"] = median_or_null(over);
        return j;
    };
    std::vector<DepthImage> reference;  // the raycaster's maps (2 threads, coarse-to-fine)
    struct Variant {
        std::string suffix;
        bool coarse_to_fine, leaf_index;
        int threads;
        float flat_voxels = -1.f;  // the flat tolerance; < 0: --flat-voxels, 0: none
    };
    std::vector<Variant> variants = {{"", true, true, 1}, {"", true, true, 2}};
    for (const float f : a.flat_sweep) {  // run time against error, in the same run
        std::ostringstream name;
        name << " (flat tolerance " << f << " voxels)";
        variants.push_back({name.str(), true, true, 2, f});
    }
    if (!a.only_vantage) {
        variants.push_back({" (every pixel bracketed, no flat interpolation)", true, true, 2, 0.f});
        variants.push_back({" (tree probes, no leaf index)", true, false, 2});
        variants.push_back({" (no coarse pass)", false, true, 1});
        variants.push_back({" (no coarse pass)", false, true, 2});
    }
    for (const Variant& var : variants) {
        tbb::global_control gc(tbb::global_control::max_allowed_parallelism, var.threads);
        TsdfRaycaster caster(volume);
        RaycastOptions ro;
        ro.coarse_to_fine = var.coarse_to_fine;
        if (!var.leaf_index) ro.max_leaf_index_cells = 0;
        ro.interpolate_flat_voxels = var.flat_voxels >= 0.f ? var.flat_voxels : a.flat_voxels;
        ro.coarse_spacing = a.coarse_spacing;
        std::vector<double> ms;
        std::vector<DepthImage> maps;
        double steps = 0, interpolated = 0;
        for (const std::size_t i : frames) {
            const Pose pose = *seq.ColorPoseAt(seq.color[i].t);
            std::vector<double> rep;
            RaycastImage r;
            for (int k = 0; k < a.repeats; ++k) {
                const auto t0 = Clock::now();
                r = caster.Render(K, pose, ro);
                rep.push_back(MsSince(t0));
            }
            ms.push_back(Median(rep));
            steps += static_cast<double>(r.march_steps) / (K.width * K.height);
            interpolated += static_cast<double>(r.interpolated) / (K.width * K.height);
            maps.push_back(r.depth);
        }
        nlohmann::json e = {{"engine", std::string("vantage raycast") + var.suffix},
                            {"threads", var.threads},
                            {"ms_median", Median(ms)},
                            {"ms_p90", Quantile(ms, 0.9)},
                            {"interpolate_flat_voxels", ro.interpolate_flat_voxels},
                            {"steps_per_pixel", steps / frames.size()},
                            {"interpolated_fraction", interpolated / frames.size()}};
        e.update(accuracy(maps));
        engines.push_back(e);
        if (var.suffix.empty() && var.threads == 2) reference = maps;
    }
    if (!a.only_vantage) {  // OSMesa mesh renderer on the marching-cubes mesh.
        const auto t0 = Clock::now();
        const TriangleMesh mesh = ExtractMesh(volume);
        const double mesh_ms = MsSince(t0);
        MeshRenderer renderer;
        renderer.SetMesh(mesh);
        std::vector<double> ms, agree;
        std::vector<DepthImage> maps;
        for (std::size_t k = 0; k < frames.size(); ++k) {
            const Pose pose = *seq.ColorPoseAt(seq.color[frames[k]].t);
            std::vector<double> rep;
            MeshRenderImage img;
            for (int r = 0; r < a.repeats; ++r) {
                MeshRenderOptions mo;
                mo.color = false;
                const auto t1 = Clock::now();
                img = renderer.Render(K, pose, mo);
                rep.push_back(MsSince(t1));
            }
            ms.push_back(Median(rep));
            std::size_t both = 0, close = 0;
            for (int y = 0; y < K.height; ++y) {
                for (int x = 0; x < K.width; ++x) {
                    const float p = img.depth(y, x), q = reference[k](y, x);
                    if (p > 0 && q > 0) {
                        ++both;
                        close += std::abs(p - q) <= 0.5 * a.voxel_size_m;
                    }
                }
            }
            agree.push_back(both ? static_cast<double>(close) / both : 0.0);
            maps.push_back(img.depth);
        }
        nlohmann::json e = {{"engine", "OSMesa mesh renderer (" + renderer.RendererName() + ")"},
                            {"threads", "llvmpipe"},
                            {"ms_median", Median(ms)},
                            {"ms_p90", Quantile(ms, 0.9)},
                            {"mesh_extract_ms", mesh_ms},
                            {"triangles", mesh.triangles.size()},
                            {"agreement_with_raycast_half_voxel", Median(agree)}};
        e.update(accuracy(maps));
        engines.push_back(e);
    }
    // OpenVDB's LevelSetRayIntersector (slow: a few poses).
    if (a.peer_poses > 0 && !a.only_vantage) {
        std::vector<double> ms;
        std::vector<DepthImage> maps;
        const std::size_t n = std::min<std::size_t>(frames.size(), a.peer_poses);
        for (std::size_t k = 0; k < n; ++k) {
            const auto t0 = Clock::now();
            maps.push_back(OpenVdbRaycast(volume, K, *seq.ColorPoseAt(seq.color[frames[k]].t)));
            ms.push_back(MsSince(t0));
        }
        nlohmann::json e = {{"engine", "OpenVDB LevelSetRayIntersector"},
                            {"threads", 2},
                            {"ms_median", Median(ms)},
                            {"ms_p90", Quantile(ms, 0.9)},
                            {"poses", n}};
        std::vector<std::size_t> keep(frames.begin(), frames.begin() + n);
        std::swap(frames, keep);
        e.update(accuracy(maps));
        std::swap(frames, keep);
        engines.push_back(e);
    }
    std::vector<std::string> notes;
    // Open3D 0.16 VoxelBlockGrid::RayCast, fused by Open3D from the same frames.
    if (a.open3d && !a.only_vantage) {
        std::string peer = a.open3d_peer;
        if (peer.empty())
            peer = (fs::path(SelfExe()).parent_path() / "bench" / "open3d_fusion_peer").string();
        if (::access(peer.c_str(), X_OK) != 0) {
            notes.push_back("Open3D peer not found at " + peer +
                            " (configure with -DVANTAGE_WITH_OPEN3D=ON, or pass --open3d-peer)");
        } else {
            engines.push_back(RunOpen3dRaycastPeer(a, peer, seq, fo, K, frames, accuracy, &notes));
            if (engines.back().is_null()) engines.erase(engines.end() - 1);
        }
    }
    const VolumeStats vs = volume.Stats();
    RaycastOptions ro_defaults;
    ro_defaults.coarse_spacing = a.coarse_spacing;
    nlohmann::json j = {{"dataset", seq.root},
                        {"voxel_size_m", a.voxel_size_m},
                        {"frames_fused", fused},
                        {"volume", {{"leaves", vs.leaves}, {"active_voxels", vs.active_voxels}}},
                        {"size", {K.width, K.height}},
                        {"poses", frames.size()},
                        {"repeats", a.repeats},
                        {"interpolate_flat_voxels", a.flat_voxels},
                        {"coarse_spacing", ro_defaults.CoarseSpacing(K)},
                        {"hardware_threads", std::thread::hardware_concurrency()},
                        {"engines", engines},
                        {"notes", notes}};
    WriteTextFileAtomic((fs::path(a.out_dir) / "raycast.json").string(), j.dump(2) + "\n");
    return j;
}

std::string FormatBenchRaycast(const nlohmann::json& j) {
    std::ostringstream os;
    os << "raycast of " << j["dataset"].get<std::string>() << " (" << j["frames_fused"]
       << " frames at " << j["voxel_size_m"].get<double>() * 100 << " cm, " << j["volume"]["leaves"]
       << " leaves), " << j["size"][0] << "x" << j["size"][1] << ", " << j["poses"] << " poses\n";
    os << std::left << std::setw(64) << "engine" << std::right << std::setw(8) << "threads"
       << std::setw(10) << "ms med" << std::setw(9) << "ms p90" << std::setw(10) << "complete"
       << std::setw(10) << "err mm" << std::setw(9) << "p90 mm" << std::setw(8) << ">2cm"
       << "\n";
    const double ref = j["engines"][1]["ms_median"].get<double>();  // vantage, 2 threads
    for (const auto& e : j["engines"]) {
        std::ostringstream th;
        th << e["threads"];
        std::string t = th.str();
        t.erase(std::remove(t.begin(), t.end(), '"'), t.end());
        os << std::left << std::setw(64) << e["engine"].get<std::string>() << std::right
           << std::setw(8) << t << std::fixed << std::setprecision(1) << std::setw(10)
           << e["ms_median"].get<double>() << std::setw(9) << e["ms_p90"].get<double>()
           << std::setprecision(3) << std::setw(10) << e["completeness"].get<double>();
        if (e["median_abs_error_m"].is_null()) {
            os << std::setw(10) << "-" << std::setw(9) << "-" << std::setw(8) << "-";
        } else {
            os << std::setprecision(2) << std::setw(10)
               << 1e3 * e["median_abs_error_m"].get<double>() << std::setw(9)
               << 1e3 * e.value("p90_abs_error_m", 0.0) << std::setprecision(3) << std::setw(8)
               << e.value("fraction_over_2cm", 0.0);
        }
        os << std::setprecision(1) << "   x" << e["ms_median"].get<double>() / ref << "\n";
    }
    for (const auto& n : j["notes"]) os << "note: " << n.get<std::string>() << "\n";
    return os.str();
}

}  // namespace

void RegisterBenchRaycast(CLI::App& bench, CommandSet& set) {
    auto args = std::make_shared<BenchRaycastArgs>();
    auto format = std::make_shared<std::string>("auto");
    auto size = std::make_shared<std::string>();
    auto* cmd = bench.add_subcommand(
        "raycast", "Raycast speed and accuracy against the mesh renderer and OpenVDB");
    cmd->add_option("DATASET", args->dataset, "Dataset folder (default: the built-in scene)");
    AddReaderOptions(cmd, &args->reader, format.get());
    cmd->add_option("--out", args->out_dir, "Output folder (raycast.json)")->capture_default_str();
    cmd->add_flag("--overwrite", args->overwrite,
                  "Replace the results of an earlier run in --out (its built-in scene is reused)");
    cmd->add_option("--voxel-size", args->voxel_size_m, "Voxel size, metres")
        ->capture_default_str();
    cmd->add_option("--frames", args->max_fused, "Depth frames fused (0 = all)")
        ->capture_default_str();
    cmd->add_option("--poses", args->poses, "Colour poses rendered")->capture_default_str();
    cmd->add_option("--repeats", args->repeats, "Renders per pose (median kept)")
        ->capture_default_str();
    cmd->add_option("--peer-poses", args->peer_poses, "Poses for OpenVDB's intersector (0 = skip)")
        ->capture_default_str();
    cmd->add_option("--size", *size, "Render size WxH (centre crop of the colour camera)");
    cmd->add_option("--open3d-peer", args->open3d_peer,
                    "open3d_fusion_peer executable (default: bench/open3d_fusion_peer next to "
                    "this binary, built with -DVANTAGE_WITH_OPEN3D=ON)");
    cmd->add_flag("!--no-open3d", args->open3d, "Skip Open3D's VoxelBlockGrid::RayCast");
    cmd->add_option("--flat-voxels", args->flat_voxels,
                    "RaycastOptions::interpolate_flat_voxels of the rows with flat interpolation "
                    "(run time against error)")
        ->capture_default_str()
        ->check(CLI::NonNegativeNumber);
    cmd->add_option("--flat-sweep", args->flat_sweep,
                    "More rows of the raycaster at 2 threads, one per flat tolerance in voxels "
                    "(comma-separated, e.g. 0.5,1,2): run time against error in one run")
        ->delimiter(',')
        ->check(CLI::NonNegativeNumber);
    cmd->add_option("--coarse-spacing", args->coarse_spacing,
                    "RaycastOptions::coarse_spacing: pixels between the coarse pass's rays (4, "
                    "8, 16; 0 = from the focal length)")
        ->capture_default_str()
        ->check(CLI::IsMember({0, 4, 8, 16}));
    cmd->add_flag("--only-vantage", args->only_vantage,
                  "Only vantage's coarse-to-fine raycaster at 1 and 2 threads (for profiling)");
    set.Add(cmd, [args, format, size] {
        ApplyReaderFormat(*format, &args->reader);
        if (!size->empty()) std::tie(args->width, args->height) = ParseImageSize(*size, "--size");
        std::cout << FormatBenchRaycast(RunBenchRaycast(*args));
        return 0;
    });
}

}  // namespace vantage::apps
