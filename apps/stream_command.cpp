#include "apps/stream_command.h"

#include <tbb/task_arena.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <mutex>
#include <set>
#include <thread>

#include "apps/stats.h"
#include "apps/view_options.h"
#include "datasets/image_io.h"
#include "datasets/readers.h"
#include "datasets/resample.h"
#include "datasets/synthetic.h"

namespace vantage::apps {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

/// "builtin" / "builtin:N": the built-in scene under out_dir/scene (written once).
std::string ResolveDataset(const std::string& dataset, const fs::path& out) {
    if (dataset != "builtin" && dataset.rfind("builtin:", 0) != 0) return dataset;
    int frames = 300;
    if (dataset.size() > 8) {
        const std::string n = dataset.substr(8);
        char* end = nullptr;
        const long v = std::strtol(n.c_str(), &end, 10);
        VANTAGE_CHECK_ARG(!n.empty() && end == n.c_str() + n.size() && v > 0 && v <= 1000000,
                          "DATASET '" << dataset << "': builtin:N needs a frame count N > 0");
        frames = static_cast<int>(v);
    }
    const fs::path scene = out / "scene";
    const fs::path stamp = scene / "stream_scene.txt";
    std::string want = "colour frames " + std::to_string(frames) + "\n";
    std::ifstream in(stamp);
    const std::string have((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (have != want) {
        SynthOptions o;
        o.num_color_frames = frames;
        WriteSyntheticSequence(o, scene.string());
        WriteTextFileAtomic(stamp.string(), want);
    }
    return scene.string();
}

/// The camera DIBR renders from: the colour camera at --size (DepthProtocolRunner's rule).
PinholeIntrinsics OutputCamera(const Sequence& seq, const DepthProtocolOptions& d) {
    return d.width > 0
               ? CropResize::To(seq.color_K.width, seq.color_K.height, d.width, d.height)
                     .Apply(seq.color_K)
               : seq.color_K;
}

nlohmann::json ToJson(const PinholeIntrinsics& K) {
    return {{"fx", K.fx}, {"fy", K.fy}, {"cx", K.cx}, {"cy", K.cy}, {"width", K.width},
            {"height", K.height}};
}

/// Byte comparison of the views two runs wrote (same names, same bytes).
nlohmann::json CompareOutputs(const fs::path& a, const fs::path& b) {
    std::size_t compared = 0, differing = 0, missing = 0;
    std::vector<std::string> examples;
    for (const char* sub : {"color", "depth"}) {
        std::set<std::string> names_a, names_b;
        for (const auto& e : fs::directory_iterator(a / sub)) names_a.insert(e.path().filename());
        for (const auto& e : fs::directory_iterator(b / sub)) names_b.insert(e.path().filename());
        for (const std::string& n : names_a) {
            if (!names_b.count(n)) {
                ++missing;
                continue;
            }
            ++compared;
            std::ifstream fa(a / sub / n, std::ios::binary), fb(b / sub / n, std::ios::binary);
            const std::string da((std::istreambuf_iterator<char>(fa)), {});
            const std::string db((std::istreambuf_iterator<char>(fb)), {});
            if (da != db) {
                ++differing;
                if (examples.size() < 5) examples.push_back(std::string(sub) + "/" + n);
            }
        }
        for (const std::string& n : names_b) missing += names_a.count(n) ? 0 : 1;
    }
    return {{"identical", differing == 0 && missing == 0 && compared > 0},
            {"files_compared", compared},
            {"files_differing", differing},
            {"files_missing", missing},
            {"differing_examples", examples}};
}

/// Status line: rewritten in place on a terminal (at most 5 per second), else one line per
/// `every` views.
class StatusPrinter {
   public:
    StatusPrinter(bool quiet, int every) : quiet_(quiet), every_(every), tty_(isatty(2) == 1) {}
    void operator()(const StreamStatus& s) {
        if (quiet_) return;
        const auto now = Clock::now();
        if (tty_) {
            if (now - last_ < std::chrono::milliseconds(200)) return;
        } else if (every_ <= 0 || s.outputs % static_cast<std::size_t>(every_) != 0) {
            return;
        }
        last_ = now;
        char line[160];
        std::snprintf(line, sizeof line,
                      "stream: %zu views, %.1f views/s, latency %.0f ms, %zu dropped", s.outputs,
                      s.elapsed_s > 0 ? s.outputs / s.elapsed_s : 0.0, s.latency_ms, s.dropped);
        std::cerr << (tty_ ? "\r" : "") << line << (tty_ ? "\033[K" : "\n") << std::flush;
        printed_ = true;
    }
    void Finish() {
        if (tty_ && printed_) std::cerr << "\n";
    }

   private:
    bool quiet_;
    int every_;
    bool tty_;
    bool printed_ = false;
    Clock::time_point last_{};
};

struct GraphRun {
    StreamResult result;
    nlohmann::json per_frame = nlohmann::json::array();
};

GraphRun RunGraph(const Sequence& seq, const StreamArgs& args, const StreamOptions& base,
                  const fs::path& out, bool print_status) {
    GraphRun run;
    std::mutex m;
    StreamOptions o = base;
    o.sink = [&](const StreamOutput& v) {
        const std::string name = FormatTimestampSeconds(v.color_t);
        WriteImage((out / "color" / (name + ".png")).string(), v.color);
        WriteDepthPng((out / "depth" / (name + ".png")).string(), v.depth, 1000.0);
        {
            std::lock_guard<std::mutex> lock(m);
            run.per_frame.push_back({{"t", name},
                                     {"depth_index", v.depth_index},
                                     {"color_index", v.color_index},
                                     {"holes", v.hole_pixels},
                                     {"latency_at_sink_ms", v.latency_ms},
                                     {"done_s", v.done_s}});
        }
        if (args.on_output) args.on_output(v);
    };
    StatusPrinter printer(args.view.quiet || !print_status, args.status_every);
    o.on_status = [&](const StreamStatus& s) { printer(s); };
    o.on_node = args.on_node;
    StreamPipeline pipeline(seq, o);
    if (args.stop) args.stop->Attach(&pipeline);
    run.result = pipeline.Run();
    if (args.stop) args.stop->Attach(nullptr);
    printer.Finish();
    return run;
}

}  // namespace

nlohmann::json RunStream(const StreamArgs& args) {
    const DibrArgs& v = args.view;
    VANTAGE_CHECK_ARG(!v.out_dir.empty(), "--out is required");
    VANTAGE_CHECK_ARG(!v.target_offset && v.target_pose_file.empty() && !v.history &&
                          !v.save_stages,
                      "stream renders the eye's view only (no --target-*, --history, "
                      "--save-stages: use vantage dibr)");
    VANTAGE_CHECK_ARG(args.repeats >= 1, "--repeats = " << args.repeats);
    VANTAGE_CHECK_ARG(std::isfinite(args.rate) && args.rate >= 0, "--rate = " << args.rate);
    v.synthesis.Validate();
    const fs::path out(v.out_dir);
    const std::string summary_path = (out / "summary.json").string();
    PrepareOutputDir(v.out_dir, v.overwrite);
    std::error_code ec;
    for (const char* sub : {"color", "depth"}) fs::create_directories(out / sub, ec);
    if (ec) throw IoError(v.out_dir, "cannot create the output folder: " + ec.message());
    const std::string dataset = ResolveDataset(v.dataset, out);
    const Sequence seq = OpenSequence(dataset, v.reader);
    VANTAGE_CHECK_ARG(!seq.color.empty(), dataset << " has no colour frames");

    StreamOptions o;
    o.mode = args.mode;
    o.rate = args.rate;
    o.depth = v.depth;
    o.synthesis = v.synthesis;
    o.stride = v.stride;
    o.max_frames = v.max_frames;
    o.queue_capacity = args.queue_capacity;
    o.max_in_flight = args.max_in_flight;
    const PinholeIntrinsics K = OutputCamera(seq, v.depth);
    ScreenModel screen = v.screen;
    if (!v.screen_px_given) {
        screen.width_px = K.width;
        screen.height_px = K.height;
    }
    o.target = ScreenViewCamera(screen, v.eye_in_screen_m);
    o.Validate();

    nlohmann::json compare;
    std::vector<double> seq_fps, graph_fps;
    GraphRun run;
    for (int r = 0; r < (args.compare ? args.repeats : 1); ++r) {
        if (args.compare) {
            // `vantage dibr`'s loop on the same input. The colour grid (read only by --history)
            // is off in both, so the comparison measures the graph, not the grid.
            DibrArgs s = v;
            s.dataset = dataset;
            s.out_dir = (out / "sequential").string();
            s.overwrite = true;
            s.quiet = true;
            s.depth.fusion.integrate_color = false;
            const nlohmann::json sj = RunDibr(s);
            seq_fps.push_back(sj["frames_per_second"]["wall"].get<double>());
        }
        run = RunGraph(seq, args, o, out, !args.compare || r + 1 == args.repeats);
        graph_fps.push_back(run.result.wall_s > 0 ? run.result.outputs / run.result.wall_s : 0);
        if (run.result.error || run.result.status != StreamResult::Status::kCompleted) break;
    }
    if (args.compare) {
        compare = CompareOutputs(out, out / "sequential");
        compare["sequential_frames_per_second"] = seq_fps;
        compare["graph_frames_per_second"] = graph_fps;
        compare["sequential_median"] = Median(seq_fps);
        compare["graph_median"] = Median(graph_fps);
        compare["speedup"] = Median(seq_fps) > 0 ? Median(graph_fps) / Median(seq_fps) : 0.0;
        compare["note"] =
            "sequential: vantage dibr's loop (frames / its loop's wall time, reading and writing "
            "included); graph: views / wall time from the sources' start to the drain; same "
            "input, same process, runs interleaved";
    }

    nlohmann::json j;
    j["command"] = "stream";
    j["dataset"] = dataset;
    j["context"] = {{"revision", BuildRevision()},
                    {"build_type", BuildType()},
                    {"threads", tbb::this_task_arena::max_concurrency()}};
    j["options"] = {
        {"mode", ToString(args.mode)},
        {"rate", args.rate > 0 ? nlohmann::json(args.rate) : nlohmann::json("max")},
        {"protocol", ToString(v.depth.protocol)},
        {"size", {K.width, K.height}},
        {"eye_in_screen_m", {v.eye_in_screen_m.x(), v.eye_in_screen_m.y(), v.eye_in_screen_m.z()}},
        {"screen",
         {{"width_m", screen.width_m},
          {"height_m", screen.height_m},
          {"width_px", screen.width_px},
          {"height_px", screen.height_px}}},
        {"stride", v.stride},
        {"max_frames", v.max_frames},
        {"queue_capacity", args.queue_capacity},
        {"max_in_flight", args.max_in_flight},
        {"disocclusion", ToString(v.synthesis.disocclusion.method)},
        {"warp_backend", ToString(v.synthesis.warp.backend)},
        {"restore_iterations", v.synthesis.restore_tv.max_iterations},
        {"fill_iterations", v.synthesis.disocclusion.depth_tv.max_iterations}};
    j["camera"] = {{"source", ToJson(K)}, {"virtual", ToJson(o.target.K)}};
    j.update(run.result.ToJson());
    j["policies"] = {
        {"timestamps",
         "a frame whose timestamp is not greater than the last accepted one of its stream is "
         "dropped and counted (drops.non_increasing_*)"},
        {"live_drops",
         "each node's queue holds queue_capacity frames; a new frame pushes out the oldest "
         "waiting one (drops.queues_by_node)"},
        {"association",
         "the latest colour frame at or before the depth frame (offline: once the colour "
         "stream has passed it; live: among the colour frames received)"}};
    if (args.compare) j["compare"] = compare;
    j["per_frame"] = run.per_frame;
    j["outputs"] = {{"color_dir", (out / "color").string()},
                    {"depth_dir", (out / "depth").string()},
                    {"depth_png_units_per_m", 1000}};
    WriteTextFileAtomic(summary_path, j.dump(2) + "\n");
    if (run.result.error) throw Error(run.result.ErrorMessage());
    return j;
}

namespace {

// Ctrl-C: the handler only writes a byte to a pipe; a watcher thread turns it into Stop().
int g_signal_pipe[2] = {-1, -1};

void OnSigint(int) {
    const char c = 'i';
    const int saved = errno;
    [[maybe_unused]] const auto n = write(g_signal_pipe[1], &c, 1);
    errno = saved;
}

/// Installs the SIGINT handler for its lifetime; the first Ctrl-C stops the stream, a second
/// one (the default action restored) ends the process.
class SigintToStop {
   public:
    explicit SigintToStop(std::shared_ptr<StreamStopSignal> stop) : stop_(std::move(stop)) {
        if (pipe(g_signal_pipe) != 0) return;
        watcher_ = std::thread([this] {
            char c = 0;
            while (read(g_signal_pipe[0], &c, 1) == 1) {
                if (c == 'q') return;
                std::cerr << "\nstream: interrupted, draining\n";
                stop_->Request();
                std::signal(SIGINT, SIG_DFL);
            }
        });
        struct sigaction sa {};
        sa.sa_handler = OnSigint;
        sigemptyset(&sa.sa_mask);
        sigaction(SIGINT, &sa, &old_);
        installed_ = true;
    }
    ~SigintToStop() {
        if (installed_) sigaction(SIGINT, &old_, nullptr);
        if (watcher_.joinable()) {
            const char c = 'q';
            [[maybe_unused]] const auto n = write(g_signal_pipe[1], &c, 1);
            watcher_.join();
        }
        for (int& fd : g_signal_pipe) {
            if (fd >= 0) close(fd);
            fd = -1;
        }
    }

   private:
    std::shared_ptr<StreamStopSignal> stop_;
    std::thread watcher_;
    struct sigaction old_ {};
    bool installed_ = false;
};

}  // namespace

void RegisterStreamCommand(CLI::App& app, CommandSet& set) {
    auto args = std::make_shared<StreamArgs>();
    auto text = std::make_shared<ViewFlagText>();
    auto mode = std::make_shared<std::string>("offline");
    auto rate = std::make_shared<std::string>("1.0");
    auto* cmd = app.add_subcommand(
        "stream", "The real-time pipeline (TBB flow graph): play a sequence through fusion, "
                  "raycast and DIBR, write the views and latency / throughput / drops");
    AddViewOptions(cmd, &args->view, text.get());
    cmd->add_option("--mode", *mode, "offline (every frame, identical to dibr) | live (bounded "
                                     "queues, oldest frames dropped)")
        ->capture_default_str();
    cmd->add_option("--rate", *rate, "Playback: multiple of the recorded rate, or max")
        ->capture_default_str();
    cmd->add_option("--queue", args->queue_capacity, "Live: frames waiting per node (>= 1)")
        ->capture_default_str();
    cmd->add_option("--in-flight", args->max_in_flight, "Offline: frames in the graph (>= 1)")
        ->capture_default_str();
    cmd->add_option("--status-every", args->status_every,
                    "Status line every N views when stderr is not a terminal")
        ->capture_default_str();
    cmd->add_flag("--compare", args->compare,
                  "Also run vantage dibr's sequential loop (into DIR/sequential) and compare");
    cmd->add_option("--repeats", args->repeats, "--compare: sequential/graph pairs (medians)")
        ->capture_default_str();
    set.Add(cmd, [args, text, mode, rate] {
        ApplyViewOptions(*text, &args->view);
        args->mode = ParseStreamMode(*mode);
        if (*rate == "max") {
            args->rate = 0;
        } else {
            args->rate = ParseNumberList(*rate, 1, "--rate")[0];
            VANTAGE_CHECK_ARG(args->rate > 0, "--rate '" << *rate << "': > 0 or max");
        }
        args->stop = std::make_shared<StreamStopSignal>();
        nlohmann::json j;
        {
            SigintToStop sigint(args->stop);
            j = RunStream(*args);
        }
        const auto& lat = j["latency_ms"];
        std::cout << "stream: " << j["frames"] << " views (" << j["status"].get<std::string>()
                  << ", " << j["options"]["mode"].get<std::string>() << ", "
                  << j["frames_per_second"].get<double>() << " views/s";
        if (j["sustained_frames_per_second"].get<double>() > 0) {
            std::cout << " (sustained " << j["sustained_frames_per_second"].get<double>() << ")";
        }
        std::cout << ", latency p50/p90/p99 " << lat["p50"].get<double>() << "/"
                  << lat["p90"].get<double>() << "/" << lat["p99"].get<double>() << " ms, "
                  << j["drops"]["total"] << " dropped)";
        if (j.contains("compare")) {
            const auto& c = j["compare"];
            std::cout << "; sequential " << c["sequential_median"].get<double>()
                      << " views/s, graph " << c["graph_median"].get<double>() << " views/s, "
                      << (c["identical"].get<bool>() ? "identical" : "DIFFERENT") << " outputs";
        }
        std::cout << " -> " << args->view.out_dir << "\n";
        return 0;
    });
}

}  // namespace vantage::apps
