// The streaming pipeline (apps/stream_pipeline.h, `vantage stream`) on tiny built-in scenes:
// offline outputs equal `vantage dibr`'s byte for byte, live drops are counted and queues stay
// bounded, a failing node ends the run naming the frame, non-increasing timestamps are dropped
// as documented, and a stop request leaves valid outputs and a summary. No timed assertions:
// the live test orders events with a promise, never with a clock.

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <future>
#include <iterator>
#include <mutex>
#include <opencv2/imgcodecs.hpp>
#include <set>
#include <stdexcept>

#include "apps/dibr_command.h"
#include "apps/stream_command.h"
#include "apps/stream_pipeline.h"
#include "datasets/readers.h"
#include "datasets/synthetic.h"
#include "tests/support/temp_dir.h"

namespace vantage {
namespace {

namespace fs = std::filesystem;

std::string ReadBytes(const fs::path& p) {
    std::ifstream f(p, std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

std::set<std::string> Names(const fs::path& dir) {
    std::set<std::string> out;
    for (const auto& e : fs::directory_iterator(dir)) out.insert(e.path().filename().string());
    return out;
}

/// Every file of a/sub is in b/sub with the same bytes (and, when `all`, the other way round).
void ExpectSameFiles(const fs::path& a, const fs::path& b, bool all = true) {
    for (const char* sub : {"color", "depth"}) {
        const auto na = Names(a / sub), nb = Names(b / sub);
        EXPECT_FALSE(na.empty()) << a / sub;
        if (all) {
            EXPECT_EQ(na, nb) << sub;
        }
        for (const std::string& n : na) {
            ASSERT_TRUE(nb.count(n)) << sub << "/" << n;
            EXPECT_EQ(ReadBytes(a / sub / n), ReadBytes(b / sub / n)) << sub << "/" << n;
        }
    }
}

bool SameImage(const cv::Mat& a, const cv::Mat& b) {
    if (a.size() != b.size() || a.type() != b.type()) return false;
    cv::Mat diff;
    cv::compare(a.reshape(1), b.reshape(1), diff, cv::CMP_NE);
    return cv::countNonZero(diff) == 0;
}

class Stream : public ::testing::Test {
   protected:
    static void SetUpTestSuite() {
        short_ = new testing::TempDir;
        long_ = new testing::TempDir;
        SynthOptions o;
        o.num_color_frames = 24;  // 0.8 s: 8 depth frames at 10 Hz (0.02, 0.12, ..., 0.72 s)
        o.width = 160;
        o.height = 120;
        WriteSyntheticSequence(o, short_->path().string());
        o.num_color_frames = 90;  // 30 depth frames
        WriteSyntheticSequence(o, long_->path().string());
    }
    static void TearDownTestSuite() {
        delete short_;
        delete long_;
    }

    static apps::DibrArgs View(const std::string& dataset, const std::string& out,
                               DepthProtocol protocol) {
        apps::DibrArgs a;
        a.dataset = dataset;
        a.out_dir = out;
        a.depth.protocol = protocol;
        a.depth.width = 160;
        a.depth.height = 90;
        a.quiet = true;
        return a;
    }
    /// The pipeline's options as `vantage stream` builds them.
    static apps::StreamOptions Options(const Sequence& seq, DepthProtocol protocol) {
        apps::StreamOptions o;
        o.depth.protocol = protocol;
        o.depth.width = 160;
        o.depth.height = 90;
        const PinholeIntrinsics K = CropResize::To(seq.color_K.width, seq.color_K.height, 160, 90)
                                        .Apply(seq.color_K);
        ScreenModel screen;
        screen.width_px = K.width;
        screen.height_px = K.height;
        o.target = ScreenViewCamera(screen, Eigen::Vector3d(0, 0, 0.15));
        return o;
    }

    static testing::TempDir* short_;
    static testing::TempDir* long_;
    testing::TempDir out_;
};
testing::TempDir* Stream::short_ = nullptr;
testing::TempDir* Stream::long_ = nullptr;

struct Collected {
    std::mutex m;
    std::vector<apps::StreamOutput> views;
    void Add(const apps::StreamOutput& v) {
        std::lock_guard<std::mutex> lock(m);
        views.push_back(v);
    }
};

// Offline: the graph's files are the sequential command's, byte for byte, for each protocol;
// --compare finds the same. Carved also runs the stride and max-frames rules.
TEST_F(Stream, OfflineOutputsEqualTheSequentialCommand) {
    struct Case {
        DepthProtocol protocol;
        double rate;
        int stride, max_frames;
    };
    for (const Case c : {Case{DepthProtocol::kIntegrated, 0.0, 1, 0},
                         Case{DepthProtocol::kSingle, 4.0, 1, 0},  // paced playback, 4x
                         Case{DepthProtocol::kCarved, 0.0, 2, 3}}) {
        SCOPED_TRACE(ToString(c.protocol));
        const std::string name = ToString(c.protocol);
        apps::DibrArgs ref = View(short_->path().string(), out_.file("dibr_" + name), c.protocol);
        ref.stride = c.stride;
        ref.max_frames = c.max_frames;
        const nlohmann::json rj = apps::RunDibr(ref);

        apps::StreamArgs s;
        s.view = ref;
        s.view.out_dir = out_.file("stream_" + name);
        s.rate = c.rate;
        s.compare = true;
        const nlohmann::json j = apps::RunStream(s);
        EXPECT_EQ(j["status"], "completed");
        EXPECT_EQ(j["frames"].get<int>(), rj["frames"].get<int>());
        EXPECT_GT(j["frames"].get<int>(), 1);
        if (c.max_frames > 0) {
            EXPECT_EQ(j["frames"].get<int>(), c.max_frames);
        }
        EXPECT_EQ(j["drops"]["total"].get<int>(), 0);
        EXPECT_TRUE(j["compare"]["identical"].get<bool>()) << j["compare"].dump();
        ExpectSameFiles(out_.path() / ("stream_" + name), out_.path() / ("dibr_" + name));
        EXPECT_TRUE(fs::exists(out_.path() / ("stream_" + name) / "summary.json"));
        for (const char* key : {"p50", "p90", "p99"}) {
            EXPECT_GT(j["latency_ms"][key].get<double>(), 0.0) << key;
        }
        EXPECT_EQ(j["nodes"].size(), 9u);
    }
}

// Live: a sink that blocks until the depth source has released its last frame forces the
// graph behind; the oldest waiting frames are dropped and counted, no queue holds more than its
// capacity, every depth frame is accounted for, and the views still come in order.
TEST_F(Stream, LiveSlowSinkDropsOldestFramesWithBoundedQueues) {
    const Sequence seq = OpenSequence(long_->path().string());
    apps::StreamOptions o = Options(seq, DepthProtocol::kIntegrated);
    o.mode = apps::StreamMode::kLive;
    o.rate = 0;
    o.queue_capacity = 1;
    std::promise<void> last_released;
    std::shared_future<void> released = last_released.get_future().share();
    const std::size_t last = seq.depth.size() - 1;
    o.on_node = [&](const std::string& node, std::size_t frame) {
        if (node == "synchronizer" && frame == last) last_released.set_value();
    };
    Collected got;
    o.sink = [&](const apps::StreamOutput& v) {
        if (v.index == 0) released.wait();
        got.Add(v);
    };
    apps::StreamPipeline pipeline(seq, o);
    const apps::StreamResult r = pipeline.Run();
    ASSERT_FALSE(r.error) << r.ErrorMessage();
    EXPECT_EQ(r.status, apps::StreamResult::Status::kCompleted);
    EXPECT_EQ(r.depth_frames, seq.depth.size());
    // 30 depth frames, at most 2 per stage (one in service, one waiting) beyond the sink's.
    EXPECT_GT(r.dropped_queues, 0u);
    EXPECT_EQ(r.outputs, got.views.size());
    std::size_t no_output = 0;
    for (const auto& kv : r.no_output) no_output += kv.second;
    EXPECT_EQ(r.outputs + r.dropped() + no_output + r.discarded, r.depth_frames);
    for (const auto& n : r.nodes) {
        if (n.name == "synchronizer" || n.name.find("source") != std::string::npos) continue;
        EXPECT_LE(n.queue_max, o.queue_capacity) << n.name;
    }
    for (std::size_t i = 1; i < got.views.size(); ++i) {
        EXPECT_GT(got.views[i].color_t, got.views[i - 1].color_t);
    }
    const nlohmann::json j = r.ToJson();
    EXPECT_EQ(j["drops"]["queues"].get<std::size_t>(), r.dropped_queues);
}

// An exception in a node ends the run: the error names the node and the frame, summary.json
// says so, and the views written before it are intact.
TEST_F(Stream, NodeExceptionEndsTheRunNamingTheFrame) {
    apps::DibrArgs ref =
        View(short_->path().string(), out_.file("ref"), DepthProtocol::kIntegrated);
    apps::RunDibr(ref);
    apps::StreamArgs s;
    s.view = ref;
    s.view.out_dir = out_.file("fail");
    s.on_node = [](const std::string& node, std::size_t frame) {
        if (node == "warp" && frame == 3) throw std::runtime_error("injected fault");
    };
    try {
        apps::RunStream(s);
        FAIL() << "no error";
    } catch (const Error& e) {
        const std::string what = e.what();
        EXPECT_NE(what.find("'warp'"), std::string::npos) << what;
        EXPECT_NE(what.find("depth frame 3"), std::string::npos) << what;
        EXPECT_NE(what.find("injected fault"), std::string::npos) << what;
    }
    std::ifstream f(out_.path() / "fail" / "summary.json");
    const nlohmann::json j = nlohmann::json::parse(f);
    EXPECT_EQ(j["status"], "error");
    EXPECT_EQ(j["error"]["node"], "warp");
    EXPECT_EQ(j["error"]["frame"].get<int>(), 3);
    // Every frame captured before the failed one finishes: its view is written, byte-identical
    // to the sequential command's; nothing of the failed frame or later ones is.
    std::set<std::string> before_fault;
    {
        std::ifstream rf(out_.path() / "ref" / "summary.json");
        const nlohmann::json ref_summary = nlohmann::json::parse(rf);
        for (const auto& pf : ref_summary["per_frame"]) {
            if (pf["depth_index"].get<int>() < 3) before_fault.insert(pf["t"].get<std::string>() + ".png");
        }
    }
    ASSERT_FALSE(before_fault.empty());
    EXPECT_EQ(j["frames"].get<std::size_t>(), before_fault.size());
    EXPECT_EQ(Names(out_.path() / "fail" / "color"), before_fault);
    EXPECT_EQ(Names(out_.path() / "fail" / "depth"), before_fault);
    ExpectSameFiles(out_.path() / "fail", out_.path() / "ref", /*all=*/false);

    // A source failing (an unreadable file, as a dying sensor) ends the run the same way.
    const Sequence seq = OpenSequence(short_->path().string());
    apps::StreamOptions o = Options(seq, DepthProtocol::kIntegrated);
    o.on_node = [](const std::string& node, std::size_t frame) {
        if (node == "depth source" && frame == 5) throw IoError("depth/5.png", "truncated");
    };
    Collected got;
    o.sink = [&](const apps::StreamOutput& v) { got.Add(v); };
    apps::StreamPipeline pipeline(seq, o);
    const apps::StreamResult r = pipeline.Run();
    ASSERT_TRUE(r.error);
    EXPECT_EQ(r.status, apps::StreamResult::Status::kError);
    EXPECT_EQ(r.error->node, "depth source");
    EXPECT_EQ(r.error->frame, 5u);
    // Views of frames the synchronizer had decided before the fault still reach the sink
    // (frames still waiting there for their colour frame are discarded: the sources stop).
    EXPECT_EQ(r.outputs, got.views.size());
    EXPECT_LE(r.outputs, 5u);
    for (const auto& v : got.views) EXPECT_LT(v.depth_index, 5u);
    EXPECT_NE(r.ErrorMessage().find("truncated"), std::string::npos);

    // The sink failing (a full disk) ends the run the same way; the sink runs on a thread of
    // its own, and the run still drains without a hang.
    std::size_t failed_frame = 0;
    Collected written;
    o.on_node = nullptr;
    o.sink = [&](const apps::StreamOutput& v) {
        if (v.index == 2) {
            failed_frame = v.depth_index;
            throw IoError("color/x.png", "no space left on device");
        }
        written.Add(v);
    };
    apps::StreamPipeline sink_fails(seq, o);
    const apps::StreamResult rs = sink_fails.Run();
    ASSERT_TRUE(rs.error);
    EXPECT_EQ(rs.error->node, "sink");
    EXPECT_EQ(rs.error->frame, failed_frame);
    EXPECT_EQ(written.views.size(), 2u);
    EXPECT_EQ(rs.outputs, 2u);
    EXPECT_NE(rs.ErrorMessage().find("no space left"), std::string::npos);
}

// The sustained rate leaves the first tenth of the outputs out (the graph filling up) and
// divides the outputs after them by the time between their completions.
TEST(StreamResult, SustainedRateSkipsTheFirstTenth) {
    apps::StreamResult r;
    for (int i = 0; i < 9; ++i) r.done_s.push_back(0.5 + 0.1 * i);
    EXPECT_EQ(r.SustainedFramesPerSecond(), 0.0);  // too few to tell
    r.done_s = {2.0};                              // a slow first output
    for (int i = 1; i < 20; ++i) r.done_s.push_back(2.0 + 0.05 * i);
    // Outputs 2..19 (first tenth: 0 and 1): 17 intervals of 0.05 s.
    EXPECT_NEAR(r.SustainedFramesPerSecond(), 20.0, 1e-9);
    EXPECT_NEAR(r.ToJson()["sustained_frames_per_second"].get<double>(), 20.0, 1e-9);
}

// Documented timestamp policy: a frame whose timestamp does not increase (out of order or a
// duplicate) is dropped and counted; the run equals the one on the stream without it.
TEST_F(Stream, NonIncreasingTimestampsAreDroppedAndCounted) {
    const Sequence clean_in = OpenSequence(short_->path().string());
    ASSERT_GE(clean_in.depth.size(), 6u);
    ASSERT_GE(clean_in.color.size(), 8u);
    Sequence perturbed = clean_in, clean = clean_in;
    const auto& d = clean_in.depth;
    const auto& c = clean_in.color;
    // Depth: 0, 2, 1 (late), 3, 3 (duplicate), 4, 5, ...
    perturbed.depth = {d[0], d[2], d[1], d[3], d[3]};
    clean.depth = {d[0], d[2], d[3]};
    for (std::size_t i = 4; i < d.size(); ++i) {
        perturbed.depth.push_back(d[i]);
        clean.depth.push_back(d[i]);
    }
    // Colour: frame 4 again after frame 6 (late), frame 7 twice.
    perturbed.color.assign(c.begin(), c.begin() + 7);
    perturbed.color.push_back(c[4]);
    perturbed.color.push_back(c[7]);
    perturbed.color.push_back(c[7]);
    perturbed.color.insert(perturbed.color.end(), c.begin() + 8, c.end());

    const auto run = [&](const Sequence& seq, Collected* got) {
        apps::StreamOptions o = Options(seq, DepthProtocol::kIntegrated);
        o.sink = [got](const apps::StreamOutput& v) { got->Add(v); };
        apps::StreamPipeline p(seq, o);
        return p.Run();
    };
    Collected a, b;
    const apps::StreamResult ra = run(perturbed, &a);
    const apps::StreamResult rb = run(clean, &b);
    ASSERT_FALSE(ra.error) << ra.ErrorMessage();
    ASSERT_FALSE(rb.error) << rb.ErrorMessage();
    EXPECT_EQ(ra.dropped_non_increasing_depth, 2u);
    EXPECT_EQ(ra.dropped_non_increasing_color, 2u);
    EXPECT_EQ(rb.dropped(), 0u);
    ASSERT_EQ(a.views.size(), b.views.size());
    ASSERT_GT(a.views.size(), 1u);
    for (std::size_t i = 0; i < a.views.size(); ++i) {
        EXPECT_EQ(a.views[i].color_t, b.views[i].color_t) << i;
        EXPECT_EQ(a.views[i].depth_t, b.views[i].depth_t) << i;
        EXPECT_TRUE(SameImage(a.views[i].color, b.views[i].color)) << i;
        EXPECT_TRUE(SameImage(a.views[i].depth, b.views[i].depth)) << i;
    }
}

// Ctrl-C path: a stop request drains the graph; the views written are valid and equal the
// sequential ones, and summary.json reports the interruption.
TEST_F(Stream, StopRequestLeavesValidOutputsAndSummary) {
    apps::DibrArgs ref =
        View(short_->path().string(), out_.file("ref"), DepthProtocol::kIntegrated);
    const nlohmann::json rj = apps::RunDibr(ref);
    apps::StreamArgs s;
    s.view = ref;
    s.view.out_dir = out_.file("stopped");
    s.stop = std::make_shared<apps::StreamStopSignal>();
    s.on_output = [stop = s.stop](const apps::StreamOutput& v) {
        if (v.index == 1) stop->Request();
    };
    const nlohmann::json j = apps::RunStream(s);
    EXPECT_EQ(j["status"], "interrupted");
    EXPECT_GE(j["frames"].get<int>(), 2);
    EXPECT_LT(j["frames"].get<int>(), rj["frames"].get<int>());
    std::ifstream f(out_.path() / "stopped" / "summary.json");
    const nlohmann::json written = nlohmann::json::parse(f);
    EXPECT_EQ(written["status"], "interrupted");
    EXPECT_EQ(written["frames"], j["frames"]);
    for (const auto& e : fs::directory_iterator(out_.path() / "stopped" / "color")) {
        const cv::Mat img = cv::imread(e.path().string(), cv::IMREAD_UNCHANGED);
        EXPECT_EQ(img.cols, 160);
        EXPECT_EQ(img.rows, 90);
    }
    EXPECT_EQ(static_cast<int>(Names(out_.path() / "stopped" / "color").size()),
              j["frames"].get<int>());
    ExpectSameFiles(out_.path() / "stopped", out_.path() / "ref", /*all=*/false);
    EXPECT_TRUE(s.stop->requested());
}

TEST_F(Stream, RejectsBadOptions) {
    const Sequence seq = OpenSequence(short_->path().string());
    apps::StreamOptions o = Options(seq, DepthProtocol::kIntegrated);
    o.queue_capacity = 0;
    EXPECT_THROW(apps::StreamPipeline(seq, o), InvalidArgument);
    o = Options(seq, DepthProtocol::kIntegrated);
    o.rate = -1;
    EXPECT_THROW(apps::StreamPipeline(seq, o), InvalidArgument);
    EXPECT_THROW(apps::ParseStreamMode("realtime"), InvalidArgument);
    apps::StreamArgs s;
    s.view = View(short_->path().string(), out_.file("bad"), DepthProtocol::kIntegrated);
    s.view.history = true;
    EXPECT_THROW(apps::RunStream(s), InvalidArgument);
}

}  // namespace
}  // namespace vantage
