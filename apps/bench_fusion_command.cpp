// `vantage bench fusion`: vantage's TSDF fusion against Open3D 0.16 on the same frames.
//
// Every engine run is a child process on the same dataset folder, read through vantage's own
// readers: `vantage reconstruct` (this binary) for vantage, plain and with --carve, and
// apps/bench/open3d_fusion_peer (built with -DVANTAGE_WITH_OPEN3D=ON; Open3D is linked into
// that executable only) for ScalableTSDFVolume and, on request, VoxelBlockGrid. Separate
// processes keep each run's peak RSS its own. Runs of one case are interleaved (vantage, peer,
// vantage, ...) so that load from other work on the machine hits all engines alike. Meshes are
// scored in this process against the dataset's ground-truth mesh where there is one (the
// built-in scene's mesh_gt.ply, Replica's *_mesh.ply). Writes OUT/fusion.json (context, every
// run's summary, the table's numbers) and OUT/fusion.md (the table it prints).
#include <fcntl.h>
#include <sys/wait.h>
#include <tbb/info.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "apps/bench_fusion.h"
#include "apps/cli.h"
#include "apps/process.h"
#include "apps/stats.h"
#include "datasets/image_io.h"
#include "datasets/synthetic.h"
#include "fusion/mesh.h"
#include "fusion/mesh_eval.h"

namespace vantage::apps {

namespace fs = std::filesystem;
using nlohmann::json;

std::string GroundTruthMesh(const std::string& folder) {
    if (fs::exists(fs::path(folder) / "mesh_gt.ply"))
        return (fs::path(folder) / "mesh_gt.ply").string();
    std::vector<std::string> found;
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(folder, ec)) {
        const std::string name = e.path().filename().string();
        if (e.is_regular_file() && name.size() > 9 &&
            name.compare(name.size() - 9, 9, "_mesh.ply") == 0) {
            found.push_back(e.path().string());
        }
    }
    return found.size() == 1 ? found[0] : std::string();
}

namespace {

std::string DefaultDatasetsRoot() {
    const char* env = std::getenv("VANTAGE_DATASETS");
    return env != nullptr ? env : "../shared/datasets";
}

/// The median, NaN (reported as null) when there is no run.
double MedianOf(std::vector<double> v) { return v.empty() ? std::nan("") : Median(std::move(v)); }

json NumberOrNull(double x) { return std::isfinite(x) ? json(x) : json(nullptr); }

std::string Fmt(const json& v, int precision, double scale = 1.0) {
    if (!v.is_number()) return "-";
    std::ostringstream s;
    s << std::fixed << std::setprecision(precision) << v.get<double>() * scale;
    return s.str();
}

struct Engine {
    std::string name;  // vantage, vantage-carve, open3d-legacy, open3d-tensor
    bool peer = false;
};

}  // namespace

json RunBenchFusion(const BenchFusionArgs& args) {
    VANTAGE_CHECK_ARG(!args.voxel_sizes_m.empty(), "--voxel-size: at least one");
    for (const double v : args.voxel_sizes_m) {
        VANTAGE_CHECK_ARG(std::isfinite(v) && v > 0, "--voxel-size = " << v);
    }
    VANTAGE_CHECK_ARG(args.max_frames >= 0, "--frames = " << args.max_frames);
    VANTAGE_CHECK_ARG(args.repeats >= 1, "--repeats = " << args.repeats);
    VANTAGE_CHECK_ARG(args.peer_threads >= 1, "--peer-threads = " << args.peer_threads);
    for (const auto& e : args.peer_engines) {
        VANTAGE_CHECK_ARG(e == "legacy" || e == "tensor", "--peer-engine '" << e << "'");
    }
    const std::string self = args.vantage_exe.empty() ? SelfExe() : args.vantage_exe;
    if (self.empty()) throw IoError("/proc/self/exe", "cannot find this binary to run it");
    VANTAGE_CHECK_ARG(::access(self.c_str(), X_OK) == 0,
                      "vantage executable " << self << " is not executable");
    std::string peer = args.peer;
    if (peer.empty())
        peer = (fs::path(self).parent_path() / "bench" / "open3d_fusion_peer").string();
    const bool have_peer = !args.peer_engines.empty() && ::access(peer.c_str(), X_OK) == 0;
    std::vector<std::string> notes;
    if (!have_peer && !args.peer_engines.empty()) {
        notes.push_back("Open3D peer not found at " + peer +
                        " (configure with -DVANTAGE_WITH_OPEN3D=ON, or pass --peer): vantage only");
    }
    PrepareOutputDir(args.out_dir, args.overwrite);

    // Datasets: the built-in scene (written once under OUT/scene) and folders.
    std::vector<std::string> datasets = args.datasets;
    if (datasets.empty()) {
        datasets = {"builtin"};
        for (const char* name : {"7scenes_redkitchen", "replica_office0"}) {
            const fs::path p = fs::path(DefaultDatasetsRoot()) / name;
            if (fs::exists(p)) {
                datasets.push_back(p.string());
            } else {
                notes.push_back("dataset " + p.string() + " not found: skipped");
            }
        }
    }
    struct Case {
        std::string label, path, gt;
    };
    std::vector<Case> cases;
    for (const std::string& d : datasets) {
        if (d == "builtin") {
            const std::string scene = (fs::path(args.out_dir) / "scene").string();
            if (!fs::exists(fs::path(scene) / "mesh_gt.ply") ||
                !fs::exists(fs::path(scene) / "depth.txt")) {
                // In a child, so that this process stays small (see RunProcess).
                if (!args.quiet)
                    std::cerr << "bench fusion: writing the built-in scene to " << scene << "\n";
                fs::create_directories(args.out_dir);
                const std::string log = (fs::path(args.out_dir) / "synth_log.txt").string();
                // 300 colour frames = 100 depth frames at the default 10 Hz.
                if (RunProcess({self, "synth", "--out", scene, "--frames", "300", "--overwrite"},
                               {}, log) != 0) {
                    throw IoError(scene, "could not write the built-in scene, see " + log);
                }
            }
            cases.push_back({"builtin", scene, (fs::path(scene) / "mesh_gt.ply").string()});
        } else {
            VANTAGE_CHECK_ARG(fs::is_directory(d), "--dataset " << d << ": not a folder");
            cases.push_back({fs::path(d).filename().string(), d, GroundTruthMesh(d)});
        }
    }

    std::vector<Engine> engines = {{"vantage", false}};
    if (args.carve) engines.push_back({"vantage-carve", false});
    if (have_peer) {
        for (const auto& e : args.peer_engines) engines.push_back({"open3d-" + e, true});
    }
    const std::map<std::string, std::string> env = {
        {"OMP_WAIT_POLICY", "passive"},  // OpenMP must never spin on a shared machine
        {"OMP_NUM_THREADS", std::to_string(args.peer_threads)}};

    std::ostringstream trunc_s;
    trunc_s << args.trunc_voxels;
    json rows = json::array();
    struct CaseRuns {
        const Case* c;
        double voxel;
        std::map<std::string, std::vector<json>> per_engine;
    };
    std::vector<CaseRuns> per_case;
    for (const Case& c : cases) {
        for (const double voxel : args.voxel_sizes_m) {
            std::ostringstream tag;
            tag << voxel * 100 << "cm";
            std::map<std::string, std::vector<json>> per_engine;
            for (int rep = 0; rep < args.repeats; ++rep) {
                for (const Engine& e : engines) {
                    const std::string dir =
                        (fs::path(args.out_dir) / "runs" / c.label /
                         (e.name + "-" + tag.str() + "-r" + std::to_string(rep)))
                            .string();
                    fs::remove_all(dir);
                    fs::create_directories(dir);
                    std::ostringstream vs;
                    vs << std::setprecision(17) << voxel;
                    std::vector<std::string> argv;
                    if (e.peer) {
                        argv = {peer,
                                c.path,
                                "--engine",
                                e.name.substr(7),
                                "--voxel-size",
                                vs.str(),
                                "--trunc-voxels",
                                trunc_s.str(),
                                "--max-frames",
                                std::to_string(args.max_frames),
                                "--out",
                                dir};
                    } else {
                        argv = {self,
                                "reconstruct",
                                c.path,
                                "--out",
                                dir,
                                "--voxel-size",
                                vs.str(),
                                "--trunc-voxels",
                                trunc_s.str(),
                                "--max-frames",
                                std::to_string(args.max_frames),
                                "--quiet",
                                "--overwrite"};
                        if (e.name == "vantage-carve") argv.push_back("--carve");
                    }
                    if (!args.color) argv.push_back("--no-color");
                    if (!args.quiet)
                        std::cerr << "bench fusion: " << c.label << ", " << tag.str() << ", "
                                  << e.name << " (run " << rep + 1 << "/" << args.repeats << ")\n";
                    const std::size_t rss_at_spawn = CurrentRssBytes();
                    const int rc = RunProcess(argv, env, (fs::path(dir) / "log.txt").string());
                    json run = {{"dataset", c.label}, {"path", c.path}, {"voxel_size_m", voxel},
                                {"engine", e.name},   {"repeat", rep},  {"out", dir},
                                {"exit_code", rc}};
                    const json summary = ReadJsonFile((fs::path(dir) / "summary.json").string());
                    if (rc == 0 && summary.is_object()) {
                        json s = summary;
                        s.erase("integrate_ms_per_frame");  // stays in the run's own file
                        run["summary"] = s;
                        run["bench_rss_bytes_at_start"] = rss_at_spawn;
                    } else {
                        run["error"] = "failed, see " + (fs::path(dir) / "log.txt").string();
                    }
                    per_engine[e.name].push_back(run);
                }
            }
            per_case.push_back({&c, voxel, per_engine});
        }
    }
    // Accuracy after every run, so that no mesh is in this process while engines run: each
    // engine's first repeat against the ground truth.
    for (auto& pc : per_case) {
        if (pc.c->gt.empty()) continue;
        const TriangleMesh gt = ReadPly(pc.c->gt);
        for (auto& [name, list] : pc.per_engine) {
            if (list.empty() || !list[0].contains("summary")) continue;
            const std::string mesh_path =
                (fs::path(list[0]["out"].get<std::string>()) / "mesh.ply").string();
            if (!fs::exists(mesh_path)) continue;
            MeshEvalOptions eo;
            eo.threshold_m = args.eval_threshold_m;
            const MeshEvalResult r = EvaluateMesh(ReadPly(mesh_path), gt, eo);
            list[0]["eval"] = {{"threshold_m", eo.threshold_m},
                               {"accuracy_median_m", NumberOrNull(r.accuracy_median_m)},
                               {"accuracy_p90_m", NumberOrNull(r.accuracy_p90_m)},
                               {"completeness", NumberOrNull(r.completeness)},
                               {"precision", NumberOrNull(r.precision)}};
        }
    }
    for (auto& pc : per_case) {
        const Case& c = *pc.c;
        const double voxel = pc.voxel;
        auto& per_engine = pc.per_engine;
        {
            // One row per engine: medians over the repeats.
            std::map<std::string, json> row_of;
            for (const Engine& e : engines) {
                std::vector<double> med, p90, mesh_s, rss;
                json eval = nullptr;
                int frames = 0;
                for (const json& r : per_engine[e.name]) {
                    if (!r.contains("summary")) continue;
                    const json& s = r["summary"];
                    med.push_back(s["integrate_ms"]["median"].get<double>());
                    p90.push_back(s["integrate_ms"]["p90"].get<double>());
                    mesh_s.push_back(s["mesh_seconds"].get<double>());
                    rss.push_back(s["peak_rss_bytes"].get<double>());
                    frames = s["frames_fused"].get<int>();
                    if (r.contains("eval")) eval = r["eval"];
                }
                json row = {{"dataset", c.label},
                            {"voxel_size_m", voxel},
                            {"engine", e.name},
                            {"runs_ok", med.size()},
                            {"frames", frames},
                            {"integrate_ms_median", NumberOrNull(MedianOf(med))},
                            {"integrate_ms_p90", NumberOrNull(MedianOf(p90))},
                            {"mesh_seconds", NumberOrNull(MedianOf(mesh_s))},
                            {"peak_rss_bytes", NumberOrNull(MedianOf(rss))},
                            {"eval", eval}};
                row_of[e.name] = row;
            }
            for (const Engine& e : engines) {
                json& row = row_of[e.name];
                const json& legacy = row_of.count("open3d-legacy")
                                         ? row_of["open3d-legacy"]["integrate_ms_median"]
                                         : json(nullptr);
                const json& mine = row["integrate_ms_median"];
                row["speedup_vs_open3d_legacy"] =
                    legacy.is_number() && mine.is_number()
                        ? json(legacy.get<double>() / mine.get<double>())
                        : json(nullptr);
                const json& plain = row_of["vantage"]["integrate_ms_median"];
                row["carve_over_plain"] =
                    e.name == "vantage-carve" && plain.is_number() && mine.is_number()
                        ? json(mine.get<double>() / plain.get<double>())
                        : json(nullptr);
                rows.push_back(row);
            }
        }
    }

    json context = {{"tool", "vantage bench fusion"},
                    {"vantage", self},
                    {"peer", have_peer ? json(peer) : json(nullptr)},
                    {"tbb_default_concurrency", tbb::info::default_concurrency()},
                    {"hardware_threads", std::thread::hardware_concurrency()},
                    {"omp_num_threads", args.peer_threads},
                    {"omp_wait_policy", "passive"},
                    {"trunc_voxels", args.trunc_voxels},
                    {"max_frames", args.max_frames},
                    {"repeats", args.repeats},
                    {"color", args.color},
                    {"compiler", __VERSION__},
#ifdef NDEBUG
                    {"assertions", false},
#else
                    {"assertions", true},
#endif
                    {"load_average", nullptr}};
    {
        std::ifstream la("/proc/loadavg");
        double a = 0, b = 0, c = 0;
        if (la >> a >> b >> c) context["load_average"] = {a, b, c};
    }
    json runs = json::array();
    for (const auto& pc : per_case) {
        for (const auto& [name, list] : pc.per_engine) {
            for (const json& r : list) runs.push_back(r);
        }
    }
    json out = {{"context", context}, {"notes", notes}, {"rows", rows}, {"runs", runs}};
    WriteTextFileAtomic((fs::path(args.out_dir) / "fusion.json").string(), out.dump(2) + "\n");
    return out;
}

std::string FormatBenchFusion(const json& j) {
    std::ostringstream s;
    s << "| dataset | voxel | engine | frames | integrate median ms | p90 ms | speed-up vs O3D "
         "legacy | carve / plain | mesh s | peak RSS MB | acc median mm | acc p90 mm | "
         "completeness |\n|";
    for (int i = 0; i < 13; ++i) s << "---|";
    s << "\n";
    for (const json& r : j["rows"]) {
        const json& ev = r["eval"];
        const auto e = [&](const char* k) { return ev.is_object() ? ev[k] : json(nullptr); };
        s << "| " << r["dataset"].get<std::string>() << " | " << Fmt(r["voxel_size_m"], 0, 100)
          << " cm | " << r["engine"].get<std::string>() << " | " << r["frames"] << " | "
          << Fmt(r["integrate_ms_median"], 1) << " | " << Fmt(r["integrate_ms_p90"], 1) << " | "
          << Fmt(r["speedup_vs_open3d_legacy"], 2) << " | " << Fmt(r["carve_over_plain"], 2)
          << " | " << Fmt(r["mesh_seconds"], 2) << " | " << Fmt(r["peak_rss_bytes"], 0, 1e-6)
          << " | " << Fmt(e("accuracy_median_m"), 2, 1e3) << " | "
          << Fmt(e("accuracy_p90_m"), 2, 1e3) << " | " << Fmt(e("completeness"), 3) << " |\n";
    }
    for (const json& n : j["notes"]) s << "note: " << n.get<std::string>() << "\n";
    return s.str();
}

void RegisterBenchFusion(CLI::App& bench, CommandSet& set) {
    auto args = std::make_shared<BenchFusionArgs>();
    auto* cmd = bench.add_subcommand(
        "fusion", "TSDF fusion speed, memory and accuracy against Open3D on the same frames");
    cmd->add_option("--dataset", args->datasets,
                    "Dataset folder, or 'builtin' for the built-in scene; repeatable (default: "
                    "builtin, 7scenes_redkitchen and replica_office0 under $VANTAGE_DATASETS or "
                    "../shared/datasets)");
    cmd->add_option("--voxel-size", args->voxel_sizes_m, "Voxel sizes, metres (repeatable)")
        ->capture_default_str();
    cmd->add_option("--trunc-voxels", args->trunc_voxels, "Truncation, voxels")
        ->capture_default_str();
    cmd->add_option("--frames", args->max_frames, "Depth frames fused per run (0 = all)")
        ->capture_default_str();
    cmd->add_option("--out", args->out_dir, "Output folder (fusion.json, fusion.md, runs/)")
        ->capture_default_str();
    cmd->add_flag("--overwrite", args->overwrite,
                  "Replace the results of an earlier run in --out (its built-in scene is reused)");
    cmd->add_option("--peer", args->peer,
                    "open3d_fusion_peer executable (default: bench/open3d_fusion_peer next to "
                    "this binary)");
    cmd->add_option("--peer-engine", args->peer_engines,
                    "Open3D engines: legacy (ScalableTSDFVolume) and/or tensor (VoxelBlockGrid)")
        ->capture_default_str();
    cmd->add_option("--peer-threads", args->peer_threads, "OpenMP threads of the peer")
        ->capture_default_str();
    cmd->add_option("--repeats", args->repeats, "Interleaved runs per engine (medians kept)")
        ->capture_default_str();
    auto no_carve = std::make_shared<bool>(false), no_color = std::make_shared<bool>(false);
    cmd->add_flag("--no-carve", *no_carve, "Skip vantage's --carve runs");
    cmd->add_flag("--no-color", *no_color, "Fuse depth only (every engine)");
    cmd->add_option("--threshold", args->eval_threshold_m,
                    "Completeness distance threshold, metres")
        ->capture_default_str();
    set.Add(cmd, [args, no_carve, no_color] {
        args->carve = !*no_carve;
        args->color = !*no_color;
        const json j = RunBenchFusion(*args);
        const std::string table = FormatBenchFusion(j);
        WriteTextFileAtomic((fs::path(args->out_dir) / "fusion.md").string(), table);
        std::cout << table << "wrote " << (fs::path(args->out_dir) / "fusion.json").string()
                  << "\n";
        return 0;
    });
}

}  // namespace vantage::apps
