#include "apps/reconstruct_command.h"
#include "apps/cli.h"
#include "apps/stats.h"

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <iostream>
#include <memory>
#include <chrono>
#include <map>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <numeric>

#include "datasets/image_io.h"
#include "fusion/mesh.h"

namespace vantage::apps {
namespace {

nlohmann::json FusionJson(const FusionOptions& o) {
    return {{"voxel_size_m", o.voxel_size_m},   {"trunc_voxels", o.trunc_voxels},
            {"weighting", ToString(o.weighting)}, {"max_weight", o.max_weight},
            {"depth_min_m", o.depth_min_m},     {"depth_max_m", o.depth_max_m},
            {"min_weight", o.min_weight},       {"carve", o.carve},
            {"integrate_color", o.integrate_color}, {"max_voxels", o.max_voxels},
            {"max_bytes", o.max_bytes},         {"on_limit", ToString(o.on_limit)}};
}

class Progress {
  public:
    Progress(std::size_t total, int every, bool quiet)
        : total_(total), every_(std::max(1, every)), quiet_(quiet), tty_(isatty(2) != 0) {}
    void Update(std::size_t done, double ms) {
        if (quiet_) return;
        if (tty_) {
            const int width = 30;
            const int filled = total_ ? static_cast<int>(width * done / total_) : width;
            std::fprintf(stderr, "\rfusing [%.*s%*s] %zu/%zu  %.1f ms/frame", filled,
                         "##############################", width - filled, "", done, total_, ms);
            if (done == total_) std::fprintf(stderr, "\n");
        } else if (done % every_ == 0 || done == total_) {
            std::fprintf(stderr, "fused %zu/%zu frames (%.1f ms/frame)\n", done, total_, ms);
        }
    }

  private:
    std::size_t total_;
    int every_;
    bool quiet_, tty_;
};

}  // namespace

std::size_t PeakRssBytes() {
    rusage u{};
    getrusage(RUSAGE_SELF, &u);
    return static_cast<std::size_t>(u.ru_maxrss) * 1024;  // Linux reports KiB
}

nlohmann::json RunReconstruct(const ReconstructArgs& args) {
    namespace fs = std::filesystem;
    VANTAGE_CHECK_ARG(!args.out_dir.empty(), "--out is required");
    VANTAGE_CHECK_ARG(args.stride >= 1, "--stride = " << args.stride);
    VANTAGE_CHECK_ARG(args.max_frames >= 0, "--max-frames = " << args.max_frames);
    VANTAGE_CHECK_ARG(std::isfinite(args.color_max_dt_s) && args.color_max_dt_s > 0,
                      "--color-max-dt = " << args.color_max_dt_s);
    args.fusion.Validate();
    const std::string mesh_path = (fs::path(args.out_dir) / "mesh.ply").string();
    const std::string vdb_path = (fs::path(args.out_dir) / "tsdf.vdb").string();
    const std::string summary_path = (fs::path(args.out_dir) / "summary.json").string();
    PrepareOutputDir(args.out_dir, args.overwrite);
    const Sequence seq = OpenSequence(args.dataset, args.reader);

    // Depth frames to fuse, and the colour frame paired with each (nearest within the window).
    std::vector<std::size_t> picked;
    for (std::size_t i = 0; i < seq.depth.size(); i += static_cast<std::size_t>(args.stride)) {
        picked.push_back(i);
        if (args.max_frames > 0 && picked.size() == static_cast<std::size_t>(args.max_frames)) {
            break;
        }
    }
    std::vector<long> color_of(seq.depth.size(), -1);
    if (args.fusion.integrate_color) {
        const auto max_dt = static_cast<Timestamp>(std::llround(args.color_max_dt_s * 1e9));
        for (const auto& a : seq.AssociateDepthToColor(max_dt)) {
            color_of[a.first] = static_cast<long>(a.second);
        }
    }

    TsdfVolume volume(args.fusion);
    std::vector<double> integrate_ms;
    std::size_t fused = 0, dropped = 0, with_color = 0;
    double sum_leaves = 0, sum_voxels = 0, sum_carved = 0, sum_new = 0, sum_visited = 0;
    std::size_t leaves_refused = 0;
    std::string stopped;  // why fusion stopped early (the memory cap), "" = it did not
    Progress progress(picked.size(), args.progress_every, args.quiet);
    const auto t0 = std::chrono::steady_clock::now();
    for (std::size_t k = 0; k < picked.size(); ++k) {
        const std::size_t i = picked[k];
        const auto frame = seq.LoadDepthFrame(i);
        if (!frame) {
            ++dropped;  // no pose: never fused with a made-up one
            progress.Update(k + 1, 0);
            continue;
        }
        std::optional<ColorFrame> color;
        if (color_of[i] >= 0) color = seq.LoadColorFrame(static_cast<std::size_t>(color_of[i]));
        IntegrationStats st;
        try {
            st = volume.Integrate(*frame, color ? &*color : nullptr);
        } catch (const ResourceLimit& e) {
            // The volume is as it was after the previous frame: mesh and save it below.
            stopped = "depth frame " + std::to_string(i) + ": " + e.what();
            break;
        }
        leaves_refused += st.leaves_refused;
        integrate_ms.push_back(st.seconds * 1e3);
        sum_leaves += st.leaves_updated;
        sum_voxels += st.voxels_updated;
        sum_carved += st.voxels_carved;
        sum_visited += st.voxels_visited;
        sum_new += st.leaves_allocated;
        ++fused;
        with_color += color.has_value();
        progress.Update(k + 1, st.seconds * 1e3);
    }
    const double total_s =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (fused == 0 && !stopped.empty()) throw ResourceLimit("reconstruct stopped at " + stopped);
    if (fused == 0) throw IoError(seq.root, "no depth frame has a pose: nothing to fuse");

    const auto tm = std::chrono::steady_clock::now();
    const TriangleMesh mesh = ExtractMesh(volume);
    const double mesh_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - tm).count();
    // The three outputs are staged and renamed together: a run killed while writing them
    // leaves the earlier run's set whole, never a new mesh beside an old summary.
    StagedFiles outputs;
    outputs.Stage(mesh_path, [&mesh](const std::string& tmp) {
        WritePly(tmp, mesh);
        return true;
    });
    outputs.Stage(vdb_path, [&volume](const std::string& tmp) {
        volume.Save(tmp);
        return true;
    });

    // Warm-up frames (allocation of the first leaves, page faults) are dropped from the stats.
    const std::size_t warmup = integrate_ms.size() > 10 ? 3 : 0;
    const std::vector<double> steady(integrate_ms.begin() + static_cast<long>(warmup),
                                     integrate_ms.end());
    const VolumeStats vs = volume.Stats();
    nlohmann::json j;
    j["dataset"] = seq.root;
    j["format"] = seq.format;
    j["options"] = FusionJson(args.fusion);
    j["options"]["stride"] = args.stride;
    j["options"]["max_frames"] = args.max_frames;
    j["frames_fused"] = fused;
    j["frames_with_color"] = with_color;
    j["frames_dropped_no_pose"] = dropped;
    j["leaves"] = vs.leaves;
    j["active_voxels"] = vs.active_voxels;
    j["grid_bytes"] = vs.bytes;
    j["integrate_ms"] = {{"median", Quantile(steady, 0.5)},
                         {"p90", Quantile(steady, 0.9)},
                         {"mean", steady.empty() ? 0.0
                                                 : std::accumulate(steady.begin(), steady.end(), 0.0) /
                                                           steady.size()},
                         {"warmup_frames_dropped", warmup}};
    j["per_frame_mean"] = {{"leaves_updated", sum_leaves / fused},
                           {"leaves_allocated", sum_new / fused},
                           {"voxels_updated", sum_voxels / fused},
                           {"voxels_carved", sum_carved / fused},
                           {"voxels_visited", sum_visited / fused}};
    j["fusion_seconds_total"] = total_s;
    j["mesh_seconds"] = mesh_s;
    j["mesh"] = {{"vertices", mesh.vertices.size()}, {"triangles", mesh.triangles.size()}};
    j["peak_rss_bytes"] = PeakRssBytes();
    j["outputs"] = {{"mesh", mesh_path}, {"tsdf", vdb_path}};
    j["leaves_refused_by_memory_cap"] = leaves_refused;
    j["stopped_early"] = stopped.empty() ? nlohmann::json() : nlohmann::json(stopped);
    const std::string summary = j.dump(2) + "\n";
    outputs.Stage(summary_path, [&summary](const std::string& tmp) {
        WriteFileAtomic(tmp, summary);
        return true;
    });
    outputs.Commit();
    if (!stopped.empty()) {
        throw ResourceLimit("reconstruct stopped at " + stopped + "; the " + std::to_string(fused) +
                            " frames fused before it are in " + mesh_path + ", " + vdb_path +
                            " and " + summary_path);
    }
    return j;
}

void RegisterReconstructCommand(CLI::App& app, CommandSet& set) {
    auto args = std::make_shared<ReconstructArgs>();
    auto format = std::make_shared<std::string>("auto");
    auto weighting = std::make_shared<std::string>("constant");
    auto no_color = std::make_shared<bool>(false);
    ReconstructArgs& rec = *args;
    auto* cmd = app.add_subcommand("reconstruct", "Fuse depth frames into a TSDF and mesh it");
    cmd->add_option("DATASET", rec.dataset, "Dataset folder")->required();
    cmd->add_option("--out", rec.out_dir, "Output folder (mesh.ply, tsdf.vdb, summary.json)")
            ->required();
    AddReaderOptions(cmd, &rec.reader, format.get());
    AddFusionOptions(cmd, &rec.fusion, weighting.get());
    cmd->add_flag("--no-color", *no_color, "Do not fuse colour");
    cmd->add_option("--max-frames", rec.max_frames, "Depth frames to fuse (0 = all)")
            ->capture_default_str();
    cmd->add_option("--stride", rec.stride, "Fuse every K-th depth frame")->capture_default_str();
    cmd->add_option("--progress-every", rec.progress_every,
                    "Without a terminal: one progress line per N frames")
            ->capture_default_str();
    cmd->add_flag("--overwrite", rec.overwrite, "Replace existing outputs");
    cmd->add_flag("--quiet", rec.quiet, "No progress output");
    set.Add(cmd, [args, format, weighting, no_color] {
        ApplyReaderFormat(*format, &args->reader);
        args->fusion.weighting = ParseWeighting(*weighting);
        args->fusion.integrate_color = !*no_color;
        const auto j = RunReconstruct(*args);
        std::cout << "fused " << j["frames_fused"] << " frames into " << j["leaves"] << " leaves ("
                  << j["active_voxels"] << " voxels, " << j["grid_bytes"].get<double>() / 1e6
                  << " MB); integrate median " << j["integrate_ms"]["median"].get<double>()
                  << " ms, p90 " << j["integrate_ms"]["p90"].get<double>() << " ms; mesh "
                  << j["mesh"]["triangles"] << " triangles in "
                  << j["mesh_seconds"].get<double>() << " s -> " << args->out_dir << "\n";
        return 0;
    });
}

void AddFusionOptions(CLI::App* cmd, FusionOptions* f, std::string* weighting) {
    cmd->add_option("--voxel-size", f->voxel_size_m, "Voxel size, metres")->capture_default_str();
    cmd->add_option("--trunc-voxels", f->trunc_voxels, "Truncation, voxels")->capture_default_str();
    cmd->add_flag("--carve", f->carve, "Space carving: clear existing free space");
    cmd->add_option("--depth-min", f->depth_min_m, "Nearest depth used, metres")
            ->capture_default_str();
    cmd->add_option("--depth-max", f->depth_max_m, "Farthest depth used, metres")
            ->capture_default_str();
    cmd->add_option("--weighting", *weighting, "constant|linear (fall-off behind surface)")
            ->capture_default_str();
    cmd->add_option("--max-weight", f->max_weight, "Weight cap (0 = none)")->capture_default_str();
    cmd->add_option("--min-weight", f->min_weight, "Voxels with weight <= this are not meshed")
            ->capture_default_str();
    cmd->add_option("--max-voxels", f->max_voxels,
                    "Memory cap: most allocated voxels of the volume (0 = none)")
            ->capture_default_str();
    cmd->add_option_function<double>(
            "--max-memory-mb",
            [f](double mb) { f->max_bytes = static_cast<std::size_t>(mb * 1024.0 * 1024.0); },
            "Memory cap: most MiB of voxel data in the volume (0 = none)")
            ->check(CLI::NonNegativeNumber);
    const std::map<std::string, LimitPolicy> policies{{"error", LimitPolicy::kError},
                                                      {"freeze", LimitPolicy::kFreeze}};
    cmd->add_option("--on-limit", f->on_limit,
                    "At the memory cap: error (stop; what was fused is still written) or freeze "
                    "(keep refining the existing voxels, allocate no more)")
            ->transform(CLI::CheckedTransformer(policies))
            ->capture_default_str();
}

}  // namespace vantage::apps
