#include "apps/stream_pipeline.h"

#include <tbb/flow_graph.h>

#include <algorithm>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <exception>
#include <limits>
#include <mutex>
#include <numeric>
#include <sstream>
#include <thread>
#include <tuple>
#include <utility>

#include "apps/stats.h"
#include "datasets/resample.h"
#include "datasets/synthetic.h"
#include "dibr/edge_weights.h"
#include "fusion/tsdf_volume.h"
#include "raycast/tsdf_raycaster.h"

namespace vantage::apps {
namespace {

using Clock = std::chrono::steady_clock;
namespace flow = tbb::flow;

double Seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

struct Tick {};   // "an item is waiting in the node's inbox"
struct Token {};  // ownership of the TSDF, passed fusion -> raycast -> fusion

/// A frame on its way from the depth source to the sink. Each stage fills its fields; the
/// images are owned by the frame (the raycast image is a copy, the volume stays in fusion).
struct Frame {
    std::size_t depth_index = 0;
    Timestamp depth_t = 0;
    Clock::time_point released;  // capture time on the stream clock
    DepthImage depth_raw;        // the depth camera's image
    std::optional<Pose> world_from_depth;
    PreparedDepthFrame prepared;  // fusion's frame-only part, made by the synchronizer
    bool render = false;
    std::string no_output;  // why it gives no view (render == false)
    std::size_t color_index = 0;
    Timestamp color_t = 0;
    ColorImage color;  // at the output size
    Pose world_from_color = Pose::Identity();
    DepthImage depth;     // the protocol's depth in the output camera
    DepthImage restored;  // after restoration
    WarpResult warped;
    DepthImage view_depth;
    ColorImage view_color;
    std::int64_t hole_pixels = 0;
    bool skipped = false;
};
using FramePtr = std::shared_ptr<Frame>;

/// What a source puts into the synchronizer.
struct SourceMsg {
    enum class Kind { kDepth, kColor, kDepthEnd, kColorEnd } kind = Kind::kDepth;
    bool complete = true;  // an end marker: the stream ended by itself (not by Stop or an error)
    std::size_t index = 0;
    Timestamp t = 0;
    Clock::time_point released;
    DepthImage depth;
    ColorImage color;
    std::optional<Pose> pose;
};

/// A node's input queue: FIFO; with a capacity, a push into a full queue pushes the oldest
/// item out (returned to the caller, who counts it).
template <class T>
class Inbox {
   public:
    explicit Inbox(std::size_t capacity = 0) : capacity_(capacity) {}
    std::optional<T> Push(T item) {
        std::lock_guard<std::mutex> lock(m_);
        std::optional<T> out;
        if (capacity_ > 0 && q_.size() >= capacity_) {
            out = std::move(q_.front());
            q_.pop_front();
            ++dropped_;
        }
        q_.push_back(std::move(item));
        max_size_ = std::max(max_size_, q_.size());
        return out;
    }
    std::optional<T> Pop() {
        std::lock_guard<std::mutex> lock(m_);
        if (q_.empty()) return std::nullopt;
        std::optional<T> out(std::move(q_.front()));
        q_.pop_front();
        return out;
    }
    std::size_t max_size() const {
        std::lock_guard<std::mutex> lock(m_);
        return max_size_;
    }
    std::size_t dropped() const {
        std::lock_guard<std::mutex> lock(m_);
        return dropped_;
    }

   private:
    mutable std::mutex m_;
    std::deque<T> q_;
    std::size_t capacity_ = 0, max_size_ = 0, dropped_ = 0;
};

/// Busy time and frame count of one node (written by that node only, read after the run).
struct NodeClock {
    explicit NodeClock(std::string n) : name(std::move(n)) {}
    std::string name;
    std::atomic<std::int64_t> busy_ns{0};
    std::atomic<std::size_t> frames{0};
};

}  // namespace

const char* ToString(StreamMode mode) { return mode == StreamMode::kLive ? "live" : "offline"; }

StreamMode ParseStreamMode(const std::string& name) {
    if (name == "offline") return StreamMode::kOffline;
    if (name == "live") return StreamMode::kLive;
    throw InvalidArgument("--mode '" + name + "': offline|live");
}

void StreamOptions::Validate() const {
    VANTAGE_CHECK_ARG(std::isfinite(rate) && rate >= 0, "StreamOptions::rate = " << rate);
    VANTAGE_CHECK_ARG(stride >= 1, "StreamOptions::stride = " << stride);
    VANTAGE_CHECK_ARG(max_frames >= 0, "StreamOptions::max_frames = " << max_frames);
    VANTAGE_CHECK_ARG(queue_capacity >= 1, "StreamOptions::queue_capacity = " << queue_capacity);
    VANTAGE_CHECK_ARG(max_in_flight >= 1, "StreamOptions::max_in_flight = " << max_in_flight);
    VANTAGE_CHECK_ARG(color_buffer >= 2, "StreamOptions::color_buffer = " << color_buffer);
    VANTAGE_CHECK_ARG((depth.width == 0) == (depth.height == 0) && depth.width >= 0 &&
                          depth.height >= 0,
                      "output size " << depth.width << "x" << depth.height);
    depth.raycast.Validate();
    synthesis.Validate();
    target.K.Validate();
    ValidatePose(target.source_from_virtual, "StreamOptions::target.source_from_virtual");
}

std::string StreamResult::ErrorMessage() const {
    if (!error) return {};
    std::ostringstream os;
    os << "stream: node '" << error->node << "' failed on "
       << (error->node == "colour source" ? "colour" : "depth") << " frame " << error->frame;
    if (error->t != 0) os << " (t = " << FormatTimestampSeconds(error->t) << " s)";
    os << ": " << error->message;
    return os.str();
}

double StreamResult::SustainedFramesPerSecond() const {
    const std::size_t n = done_s.size();
    if (n < 10) return 0.0;
    const std::size_t k = std::max<std::size_t>(1, n / 10);
    const double dt = done_s[n - 1] - done_s[k];
    return dt > 0 ? static_cast<double>(n - 1 - k) / dt : 0.0;
}

nlohmann::json StreamResult::ToJson() const {
    const char* names[] = {"completed", "interrupted", "error"};
    nlohmann::json j;
    j["status"] = names[static_cast<int>(status)];
    j["frames"] = outputs;  // views written (`vantage dibr` calls them frames too)
    j["frames_in"] = {{"depth", depth_frames}, {"color", color_frames}};
    j["wall_s"] = wall_s;
    j["frames_per_second"] = wall_s > 0 ? outputs / wall_s : 0.0;
    j["sustained_frames_per_second"] = SustainedFramesPerSecond();
    j["throughput_note"] =
        "frames_per_second: outputs / wall_s (sources' start to drain, filling the graph "
        "included); sustained: outputs after the first tenth / the time between their "
        "completions at the sink (0 below 10 outputs)";
    const double mean = latency_ms.empty() ? 0.0
                                           : std::accumulate(latency_ms.begin(), latency_ms.end(),
                                                             0.0) /
                                                 latency_ms.size();
    j["latency_ms"] = {{"p50", Quantile(latency_ms, 0.5)},
                       {"p90", Quantile(latency_ms, 0.9)},
                       {"p99", Quantile(latency_ms, 0.99)},
                       {"max", latency_ms.empty()
                                   ? 0.0
                                   : *std::max_element(latency_ms.begin(), latency_ms.end())},
                       {"mean", mean},
                       {"note", "depth frame's capture time on the stream clock -> sink done"}};
    nlohmann::json nodes_j = nlohmann::json::array();
    for (const StreamNodeStats& n : nodes) {
        nodes_j.push_back({{"name", n.name},
                           {"frames", n.frames},
                           {"busy_s", n.busy_s},
                           {"busy_ms_per_frame", n.frames ? 1e3 * n.busy_s / n.frames : 0.0},
                           {"utilization", wall_s > 0 ? n.busy_s / wall_s : 0.0},
                           {"queue_max", n.queue_max},
                           {"dropped", n.dropped}});
    }
    j["nodes"] = nodes_j;
    nlohmann::json per_node = nlohmann::json::object();
    for (const StreamNodeStats& n : nodes) {
        if (n.dropped) per_node[n.name] = n.dropped;
    }
    j["drops"] = {{"total", dropped()},
                  {"queues", dropped_queues},
                  {"queues_by_node", per_node},
                  {"non_increasing_depth_t", dropped_non_increasing_depth},
                  {"non_increasing_color_t", dropped_non_increasing_color}};
    j["no_output"] = no_output;
    j["discarded"] = discarded;
    if (error) {
        j["error"] = {{"node", error->node},
                      {"frame", error->frame},
                      {"t", error->t ? FormatTimestampSeconds(error->t) : std::string()},
                      {"message", error->message}};
    } else {
        j["error"] = nullptr;
    }
    return j;
}

struct StreamPipeline::Impl {
    using SyncNode = flow::function_node<Tick, flow::continue_msg>;
    using StageNode = flow::function_node<Tick, flow::continue_msg>;
    using FusionJoin = flow::join_node<std::tuple<Tick, Token>, flow::queueing>;
    using FusionNode = flow::function_node<std::tuple<Tick, Token>, flow::continue_msg>;

    const Sequence& seq;
    StreamOptions opt;
    PinholeIntrinsics out_K;
    CropResize crop;
    bool fuse = false;  // integrated or carved
    std::unique_ptr<TsdfVolume> volume;
    std::unique_ptr<TsdfRaycaster> caster;
    TvInpainter restorer;
    DepthMeshWarper warper;
    DisocclusionFiller filler;

    // Run state.
    Clock::time_point start;
    Timestamp t0 = 0;
    std::atomic<bool> stop{false}, failed{false};
    // Capture time of the earliest failed frame: frames captured before it finish their way
    // through the graph (their views are written), later ones are discarded.
    std::atomic<Timestamp> fail_t{std::numeric_limits<Timestamp>::max()};
    std::mutex src_m;  // sources' waits: pacing, in-flight, colour buffer
    std::condition_variable src_cv;
    std::size_t in_flight = 0;           // depth frames released and not yet finished
    std::size_t color_outstanding = 0;   // colour frames released and not yet let go by sync
    std::atomic<std::size_t> depth_released{0}, color_released{0};

    std::mutex result_m;  // the result's counters and the first error
    StreamResult result;

    // Synchronizer state (its node is serial).
    std::deque<SourceMsg> colors, pending;
    bool depth_ended = false, color_ended = false, color_complete = false;
    std::optional<Timestamp> last_depth_t, last_color_t, last_decided_t;
    long last_output_color = -1;
    std::size_t decided_outputs = 0;
    std::size_t sink_outputs = 0;

    NodeClock c_depth{"depth source"}, c_color{"colour source"}, c_sync{"synchronizer"},
        c_fusion{"fusion"}, c_raycast{"raycast"}, c_restore{"restore"}, c_warp{"warp"},
        c_disocc{"disocclusion"}, c_sink{"sink"};
    Inbox<SourceMsg> in_sync;
    Inbox<FramePtr> in_fusion, in_raycast, in_restore, in_warp, in_disocc, in_sink;

    flow::graph g;
    SyncNode sync_node;
    FusionJoin fusion_join;
    FusionNode fusion_node;
    StageNode raycast_node, restore_node, warp_node, disocc_node;
    // The sink runs on a thread of its own, outside TBB's workers: a writer blocks on the disk
    // (and a display on its frame), which on a worker idles a core the other nodes could use.
    // Every frame put to the sink holds the graph (reserve_wait) until its tick is served.
    std::thread sink_thread;
    std::mutex sink_m;
    std::condition_variable sink_cv;
    std::size_t sink_ticks = 0;
    bool sink_quit = false;

    /// A serial node's body: one tick runs `body` once.
    auto Runs(void (Impl::*body)()) {
        return [this, body](Tick) {
            (this->*body)();
            return flow::continue_msg();
        };
    }

    static std::size_t Capacity(const StreamOptions& o) {
        return o.mode == StreamMode::kLive ? o.queue_capacity : 0;
    }
    static StreamOptions Prepared(StreamOptions o) {
        o.Validate();
        o.depth.fusion.carve = o.depth.protocol == DepthProtocol::kCarved;
        // The colour grid is read only by a colour raycast (`dibr --history`); the depth the
        // views use does not depend on it.
        o.depth.fusion.integrate_color = false;
        return o;
    }

    Impl(const Sequence& s, const StreamOptions& o)
        : seq(s),
          opt(Prepared(o)),
          restorer(opt.synthesis.restore_tv),
          warper(opt.synthesis.warp),
          filler(opt.synthesis.disocclusion),
          in_fusion(Capacity(opt)),
          in_raycast(Capacity(opt)),
          in_restore(Capacity(opt)),
          in_warp(Capacity(opt)),
          in_disocc(Capacity(opt)),
          in_sink(Capacity(opt)),
          sync_node(g, flow::serial, Runs(&Impl::SyncBody)),
          fusion_join(g),
          fusion_node(g,
                      flow::serial,
                      [this](const std::tuple<Tick, Token>&) {
                          FusionBody();
                          return flow::continue_msg();
                      }),
          raycast_node(g, flow::serial, Runs(&Impl::RaycastBody)),
          restore_node(g, flow::serial, Runs(&Impl::RestoreBody)),
          warp_node(g, flow::serial, Runs(&Impl::WarpBody)),
          disocc_node(g, flow::serial, Runs(&Impl::DisoccBody)) {
        VANTAGE_CHECK_ARG(!seq.color.empty(), "the sequence has no colour frames");
        VANTAGE_CHECK_ARG(!seq.depth.empty(), "the sequence has no depth frames");
        out_K = opt.depth.width > 0 ? CropResize::To(seq.color_K.width, seq.color_K.height,
                                                     opt.depth.width, opt.depth.height)
                                          .Apply(seq.color_K)
                                    : seq.color_K;
        crop = CropResize::To(seq.color_K.width, seq.color_K.height, out_K.width, out_K.height);
        fuse = opt.depth.protocol != DepthProtocol::kSingle;
        if (fuse) {
            volume = std::make_unique<TsdfVolume>(opt.depth.fusion);
            caster = std::make_unique<TsdfRaycaster>(*volume);
        }
        flow::make_edge(fusion_join, fusion_node);
    }

    // ---- accounting -----------------------------------------------------------------------

    void Fail(const std::string& node, std::size_t frame, Timestamp t, const std::string& what) {
        {
            std::lock_guard<std::mutex> lock(result_m);
            if (!result.error) result.error = StreamResult::Failure{node, frame, t, what};
            if (t < fail_t.load()) fail_t = t;
        }
        failed = true;
        RequestStop();
    }

    void RequestStop() {
        {
            std::lock_guard<std::mutex> lock(src_m);
            stop = true;
        }
        src_cv.notify_all();
    }

    /// A depth frame leaves the graph (output, no output, drop or discard).
    void Release() {
        {
            std::lock_guard<std::mutex> lock(src_m);
            --in_flight;
        }
        src_cv.notify_all();
    }
    void ReleaseColors(std::size_t n) {
        if (n == 0) return;
        {
            std::lock_guard<std::mutex> lock(src_m);
            color_outstanding -= n;
        }
        src_cv.notify_all();
    }
    void NoOutput(const std::string& reason) {
        std::lock_guard<std::mutex> lock(result_m);
        ++result.no_output[reason];
    }
    void Discard() {
        {
            std::lock_guard<std::mutex> lock(result_m);
            ++result.discarded;
        }
        Release();
    }

    /// Runs one node's work on a frame: the hook, the body, its busy time. On an exception the
    /// run fails with the node and frame. Returns false when the frame must be discarded.
    template <class Fn>
    bool Work(NodeClock& clock, std::size_t frame, Timestamp t, Fn&& fn) {
        if (failed && t >= fail_t.load()) return false;
        const auto t_start = Clock::now();
        bool ok = true;
        try {
            if (opt.on_node) opt.on_node(clock.name, frame);
            fn();
        } catch (const std::exception& e) {
            Fail(clock.name, frame, t, e.what());
            ok = false;
        } catch (...) {
            Fail(clock.name, frame, t, "unknown exception");
            ok = false;
        }
        clock.busy_ns += std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now() - t_start)
                             .count();
        ++clock.frames;
        return ok;
    }

    /// Puts f into a node's inbox and wakes the node; a frame pushed out is a counted drop.
    void Forward(Inbox<FramePtr>& inbox, StageNode* node, const FramePtr& f) {
        if (inbox.Push(f)) Release();  // the drop count lives in the inbox
        if (node) {
            node->try_put(Tick{});
        } else {
            flow::input_port<0>(fusion_join).try_put(Tick{});
        }
    }
    void ReturnToken() { flow::input_port<1>(fusion_join).try_put(Token{}); }

    /// Forward to the sink thread: one tick per frame, as a serial node would get.
    void ForwardToSink(const FramePtr& f) {
        g.reserve_wait();
        if (in_sink.Push(f)) Release();
        {
            std::lock_guard<std::mutex> lock(sink_m);
            ++sink_ticks;
        }
        sink_cv.notify_one();
    }
    void SinkLoop() {
        for (;;) {
            {
                std::unique_lock<std::mutex> lock(sink_m);
                sink_cv.wait(lock, [this] { return sink_ticks > 0 || sink_quit; });
                if (sink_ticks == 0) return;  // quit, and every tick served
                --sink_ticks;
            }
            SinkBody();
            g.release_wait();
        }
    }

    // ---- sources (threads outside the graph) ----------------------------------------------

    /// Waits until the capture time of t on the stream clock; false when stopped first.
    bool WaitRelease(Timestamp t) {
        std::unique_lock<std::mutex> lock(src_m);
        if (opt.rate > 0) {
            const auto due = start + std::chrono::duration_cast<Clock::duration>(
                                         std::chrono::duration<double>((t - t0) * 1e-9 / opt.rate));
            src_cv.wait_until(lock, due, [this] { return stop.load(); });
        }
        return !stop;
    }

    ColorImage ReadColorFor(std::size_t i) const {
        ColorImage c = seq.ReadColor(i);
        return crop.IsIdentity() ? c : crop.Apply(c);
    }

    void PushSource(SourceMsg m) {
        in_sync.Push(std::move(m));
        sync_node.try_put(Tick{});
    }

    void DepthSource() {
        bool complete = true;
        for (std::size_t i = 0; i < seq.depth.size(); ++i) {
            if (stop) {
                complete = false;
                break;
            }
            SourceMsg m;
            m.kind = SourceMsg::Kind::kDepth;
            m.index = i;
            m.t = seq.depth[i].t;
            if (!Work(c_depth, i, m.t, [&] {
                    m.depth = seq.ReadDepth(i);
                    if (fuse) m.pose = seq.DepthPoseAt(m.t);
                })) {
                complete = false;
                break;
            }
            if (!WaitRelease(m.t)) {
                complete = false;
                break;
            }
            {
                std::unique_lock<std::mutex> lock(src_m);
                if (opt.mode == StreamMode::kOffline) {
                    src_cv.wait(lock, [this] { return stop || in_flight < opt.max_in_flight; });
                    if (stop) {
                        complete = false;
                        break;
                    }
                }
                ++in_flight;
            }
            m.released = Clock::now();
            ++depth_released;
            PushSource(std::move(m));
        }
        SourceMsg end;
        end.kind = SourceMsg::Kind::kDepthEnd;
        end.complete = complete;
        PushSource(std::move(end));
        g.release_wait();
    }

    void ColorSource() {
        bool complete = true;
        for (std::size_t i = 0; i < seq.color.size(); ++i) {
            if (stop) {
                complete = false;
                break;
            }
            SourceMsg m;
            m.kind = SourceMsg::Kind::kColor;
            m.index = i;
            m.t = seq.color[i].t;
            if (!Work(c_color, i, m.t, [&] {
                    // Live, the camera delivers pixels; offline, a recorded frame is decoded
                    // only if the synchronizer picks it (ReadColorFor), as `vantage dibr` does.
                    if (opt.mode == StreamMode::kLive) m.color = ReadColorFor(i);
                    m.pose = seq.ColorPoseAt(m.t);
                })) {
                complete = false;
                break;
            }
            if (!WaitRelease(m.t)) {
                complete = false;
                break;
            }
            {
                std::unique_lock<std::mutex> lock(src_m);
                if (opt.mode == StreamMode::kOffline) {
                    src_cv.wait(lock,
                                [this] { return stop || color_outstanding < opt.color_buffer; });
                    if (stop) {
                        complete = false;
                        break;
                    }
                }
                ++color_outstanding;
            }
            m.released = Clock::now();
            ++color_released;
            PushSource(std::move(m));
        }
        SourceMsg end;
        end.kind = SourceMsg::Kind::kColorEnd;
        end.complete = complete;
        PushSource(std::move(end));
        g.release_wait();
    }

    // ---- synchronizer ---------------------------------------------------------------------

    void SyncBody() {
        std::optional<SourceMsg> m = in_sync.Pop();
        if (!m) return;
        using K = SourceMsg::Kind;
        const bool is_depth = m->kind == K::kDepth;
        const bool is_frame = is_depth || m->kind == K::kColor;
        bool ok = true;
        if (is_depth) {  // the hook sees depth frames only (their index names the frame)
            ok = Work(c_sync, m->index, m->t, [&] { Accept(std::move(*m)); });
        } else if (is_frame) {
            const auto t_start = Clock::now();
            Accept(std::move(*m));
            c_sync.busy_ns += std::chrono::duration_cast<std::chrono::nanoseconds>(
                                  Clock::now() - t_start)
                                  .count();
        }
        if (!is_frame) {
            if (m->kind == K::kDepthEnd) depth_ended = true;
            if (m->kind == K::kColorEnd) {
                color_ended = true;
                color_complete = m->complete;
            }
        } else if (!ok) {
            if (is_depth) Discard();
            if (!is_depth) ReleaseColors(1);
        }
        Decide();
    }

    /// Takes a frame into the buffers, or drops it when its timestamp does not increase.
    void Accept(SourceMsg m) {
        if (m.kind == SourceMsg::Kind::kDepth) {
            if (last_depth_t && m.t <= *last_depth_t) {
                {
                    std::lock_guard<std::mutex> lock(result_m);
                    ++result.dropped_non_increasing_depth;
                }
                Release();
                return;
            }
            last_depth_t = m.t;
            pending.push_back(std::move(m));
        } else {
            if (last_color_t && m.t <= *last_color_t) {
                {
                    std::lock_guard<std::mutex> lock(result_m);
                    ++result.dropped_non_increasing_color;
                }
                ReleaseColors(1);
                return;
            }
            last_color_t = m.t;
            colors.push_back(std::move(m));
        }
    }

    /// Decides every pending depth frame that can be decided; then lets go of colour frames
    /// no future depth frame can pick.
    void Decide() {
        while (!pending.empty()) {
            SourceMsg& d = pending.front();
            const Timestamp t_depth = d.t;
            if (failed) {
                Discard();
            } else if (opt.max_frames > 0 &&
                       decided_outputs >= static_cast<std::size_t>(opt.max_frames)) {
                NoOutput("past_max_frames");
                Release();
            } else {
                const bool colour_passed = !colors.empty() && colors.back().t > d.t;
                if (opt.mode == StreamMode::kOffline && !colour_passed && !color_complete) {
                    if (!color_ended) break;  // wait for the colour stream to pass d.t
                    Discard();                // stopped: its colour frame may never arrive
                } else {
                    Emit(std::move(d));
                }
            }
            last_decided_t = t_depth;
            pending.pop_front();
        }
        // The latest colour frame at or before a bound stays; earlier ones can never be picked.
        std::size_t released = 0;
        const std::optional<Timestamp> bound =
            pending.empty() ? last_decided_t : std::optional<Timestamp>(pending.front().t);
        while (bound && colors.size() >= 2 && colors[1].t <= *bound) {
            colors.pop_front();
            ++released;
        }
        if (opt.mode == StreamMode::kLive) {
            while (colors.size() > opt.color_buffer) {
                colors.pop_front();
                ++released;
            }
        }
        if (depth_ended && pending.empty() && color_ended) {
            released += colors.size();
            colors.clear();
        }
        ReleaseColors(released);
    }

    /// The dibr rules for one depth frame (DepthProtocolRunner::Step and RunDibr's loop).
    void Emit(SourceMsg d) {
        auto f = std::make_shared<Frame>();
        f->depth_index = d.index;
        f->depth_t = d.t;
        f->released = d.released;
        f->depth_raw = d.depth;
        f->world_from_depth = d.pose;
        if (fuse && !d.pose) {  // never fused with a made-up pose, and no view
            NoOutput("no_pose");
            Release();
            return;
        }
        const bool wanted = d.index % static_cast<std::size_t>(opt.stride) == 0;
        const SourceMsg* c = nullptr;
        for (auto it = colors.rbegin(); it != colors.rend(); ++it) {
            if (it->t <= d.t) {
                c = &*it;
                break;
            }
        }
        if (!wanted) {
            f->no_output = "stride";
        } else if (!c) {
            f->no_output = "no_color";
        } else if (fuse && !c->pose) {
            f->no_output = "no_pose";
        } else if (static_cast<long>(c->index) == last_output_color) {
            f->no_output = "same_color";
        } else {
            f->render = true;
            last_output_color = static_cast<long>(c->index);
            f->color_index = c->index;
            f->color_t = c->t;
            f->color = c->color;
            if (c->pose) f->world_from_color = *c->pose;
            ++decided_outputs;
            if (opt.max_frames > 0 && decided_outputs >= static_cast<std::size_t>(opt.max_frames)) {
                RequestStop();  // as `vantage dibr --max-frames`: nothing after the last view
            }
        }
        if (fuse) Prepare(*f);
        Forward(in_fusion, nullptr, f);
    }

    /// The depth frame fusion integrates.
    DepthFrame FusedFrame(const Frame& f) const {
        DepthFrame df;
        df.t = f.depth_t;
        df.depth = f.depth_raw;
        df.K = seq.depth_K;
        df.world_from_cam = *f.world_from_depth;
        return df;
    }

    /// Fusion's part that reads only the frame (depth bounds, band leaves: TsdfVolume::Prepare),
    /// done here, while the fusion -> raycast chain that holds the volume works on the frames
    /// before: that chain bounds the graph's throughput. Counted as the synchronizer's time. A
    /// frame Prepare rejects is left unprepared: fusion then reports the same error.
    void Prepare(Frame& f) {
        const auto t_start = Clock::now();
        try {
            f.prepared = volume->Prepare(FusedFrame(f));
        } catch (const std::exception&) {
        }
        c_sync.busy_ns +=
            std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now() - t_start).count();
    }

    // ---- fusion and raycast: the TSDF's writer and reader ---------------------------------

    void FusionBody() {
        std::optional<FramePtr> p = in_fusion.Pop();
        if (!p) {  // pushed out by a newer frame: the token goes straight back
            ReturnToken();
            return;
        }
        const FramePtr f = *p;
        const bool ok = Work(c_fusion, f->depth_index, f->depth_t, [&] {
            if (!fuse) return;
            volume->Integrate(FusedFrame(*f), nullptr, f->prepared);
            f->prepared = PreparedDepthFrame();  // its buffers are not needed any more
        });
        if (!ok) {
            Discard();
            ReturnToken();
        } else if (!f->render) {
            NoOutput(f->no_output);
            Release();
            ReturnToken();
        } else {
            Forward(in_raycast, &raycast_node, f);  // raycast returns the token
        }
    }

    void RaycastBody() {
        std::optional<FramePtr> p = in_raycast.Pop();
        if (!p) {
            ReturnToken();
            return;
        }
        const FramePtr f = *p;
        const bool ok = Work(c_raycast, f->depth_index, f->depth_t, [&] {
            if (fuse) {
                f->depth = caster->Render(out_K, f->world_from_color, opt.depth.raycast).depth;
            } else {
                f->depth = ReprojectDepth(f->depth_raw, seq.depth_K, seq.color_from_depth, out_K);
            }
            f->depth_raw = DepthImage();
        });
        ReturnToken();  // the volume is free: fusion of the next frame may start
        if (!ok) {
            Discard();
            return;
        }
        Forward(in_restore, &restore_node, f);
    }

    // ---- DIBR: the steps of ViewSynthesizer::Render, one node each ------------------------

    void RestoreBody() {
        std::optional<FramePtr> p = in_restore.Pop();
        if (!p) return;
        const FramePtr f = *p;
        const bool ok = Work(c_restore, f->depth_index, f->depth_t, [&] {
            if (f->color.empty()) f->color = ReadColorFor(f->color_index);
            if (opt.synthesis.restore) {
                const cv::Mat g_img = ComputeTvWeights(f->color, opt.synthesis.restore_weights);
                f->restored = DepthImage(restorer.RestoreDepth(f->depth, g_img).image);
            } else {
                f->restored = f->depth;
            }
            f->skipped = opt.target.IsIdentity(out_K);
        });
        if (!ok) return Discard();
        Forward(in_warp, &warp_node, f);
    }

    void WarpBody() {
        std::optional<FramePtr> p = in_warp.Pop();
        if (!p) return;
        const FramePtr f = *p;
        const bool ok = Work(c_warp, f->depth_index, f->depth_t, [&] {
            if (!f->skipped) f->warped = warper.Warp(f->restored, f->color, out_K, opt.target);
        });
        if (!ok) return Discard();
        Forward(in_disocc, &disocc_node, f);
    }

    void DisoccBody() {
        std::optional<FramePtr> p = in_disocc.Pop();
        if (!p) return;
        const FramePtr f = *p;
        const bool ok = Work(c_disocc, f->depth_index, f->depth_t, [&] {
            if (f->skipped) {
                f->view_depth = f->restored;
                f->view_color = f->color;
            } else {
                const DisocclusionResult r = filler.Fill(f->warped);
                f->view_depth = r.depth;
                f->view_color = r.color;
                f->hole_pixels = r.hole_pixels;
                f->warped = WarpResult();
            }
        });
        if (!ok) return Discard();
        ForwardToSink(f);
    }

    void SinkBody() {
        std::optional<FramePtr> p = in_sink.Pop();
        if (!p) return;
        const FramePtr f = *p;
        StreamOutput out;
        out.index = sink_outputs;
        out.depth_index = f->depth_index;
        out.color_index = f->color_index;
        out.depth_t = f->depth_t;
        out.color_t = f->color_t;
        out.depth = f->view_depth;
        out.color = f->view_color;
        out.hole_pixels = f->hole_pixels;
        out.skipped = f->skipped;
        const bool ok = Work(c_sink, f->depth_index, f->depth_t, [&] {
            const auto now = Clock::now();
            out.latency_ms = 1e3 * Seconds(now - f->released);
            out.done_s = Seconds(now - start);
            if (opt.sink) opt.sink(out);
        });
        if (!ok) return Discard();
        const auto done = Clock::now();  // the sink is done: latency and completion time
        const double latency_ms = 1e3 * Seconds(done - f->released);
        ++sink_outputs;
        std::size_t dropped = 0;
        {
            std::lock_guard<std::mutex> lock(result_m);
            result.latency_ms.push_back(latency_ms);
            result.done_s.push_back(Seconds(done - start));
            result.outputs = sink_outputs;
            dropped = result.dropped_non_increasing_color + result.dropped_non_increasing_depth;
        }
        for (const auto* q : {&in_fusion, &in_raycast, &in_restore, &in_warp, &in_disocc, &in_sink}) {
            dropped += q->dropped();
        }
        Release();
        if (opt.on_status) {
            StreamStatus s;
            s.outputs = sink_outputs;
            s.dropped = dropped;
            s.elapsed_s = Seconds(done - start);
            s.latency_ms = latency_ms;
            opt.on_status(s);
        }
    }

    // ---- run --------------------------------------------------------------------------------

    StreamResult Run() {
        t0 = std::min(seq.depth.front().t, seq.color.front().t);
        for (const auto& s : seq.depth) t0 = std::min(t0, s.t);
        for (const auto& s : seq.color) t0 = std::min(t0, s.t);
        ReturnToken();  // the one token: fusion may take the first frame
        start = Clock::now();
        g.reserve_wait();
        g.reserve_wait();
        sink_thread = std::thread([this] { SinkLoop(); });
        std::thread depth_thread([this] { DepthSource(); });
        std::thread color_thread([this] { ColorSource(); });
        g.wait_for_all();  // the sink's ticks hold it too: every frame has left the graph
        depth_thread.join();
        color_thread.join();
        {
            std::lock_guard<std::mutex> lock(sink_m);
            sink_quit = true;
        }
        sink_cv.notify_one();
        sink_thread.join();
        const double wall = Seconds(Clock::now() - start);

        std::lock_guard<std::mutex> lock(result_m);
        StreamResult r = result;
        r.wall_s = wall;
        r.depth_frames = depth_released;
        r.color_frames = color_released;
        const auto stats = [](const NodeClock& c, std::size_t qmax, std::size_t dropped) {
            StreamNodeStats s;
            s.name = c.name;
            s.frames = c.frames;
            s.busy_s = c.busy_ns * 1e-9;
            s.queue_max = qmax;
            s.dropped = dropped;
            return s;
        };
        r.nodes = {stats(c_depth, 0, 0),
                   stats(c_color, 0, 0),
                   stats(c_sync, in_sync.max_size(), 0),
                   stats(c_fusion, in_fusion.max_size(), in_fusion.dropped()),
                   stats(c_raycast, in_raycast.max_size(), in_raycast.dropped()),
                   stats(c_restore, in_restore.max_size(), in_restore.dropped()),
                   stats(c_warp, in_warp.max_size(), in_warp.dropped()),
                   stats(c_disocc, in_disocc.max_size(), in_disocc.dropped()),
                   stats(c_sink, in_sink.max_size(), in_sink.dropped())};
        r.dropped_queues = 0;
        for (const auto& n : r.nodes) r.dropped_queues += n.dropped;
        r.status = r.error ? StreamResult::Status::kError
                           : (stop && !(opt.max_frames > 0 &&
                                        decided_outputs >= static_cast<std::size_t>(opt.max_frames))
                                  ? StreamResult::Status::kInterrupted
                                  : StreamResult::Status::kCompleted);
        return r;
    }
};

StreamPipeline::StreamPipeline(const Sequence& sequence, const StreamOptions& options)
    : impl_(std::make_unique<Impl>(sequence, options)) {}

StreamPipeline::~StreamPipeline() = default;

StreamResult StreamPipeline::Run() { return impl_->Run(); }

void StreamPipeline::Stop() { impl_->RequestStop(); }

const PinholeIntrinsics& StreamPipeline::output_K() const { return impl_->out_K; }

void StreamStopSignal::Request() {
    std::lock_guard<std::mutex> lock(m_);
    requested_ = true;
    if (pipeline_) pipeline_->Stop();
}

bool StreamStopSignal::requested() const {
    std::lock_guard<std::mutex> lock(m_);
    return requested_;
}

void StreamStopSignal::Attach(StreamPipeline* pipeline) {
    std::lock_guard<std::mutex> lock(m_);
    pipeline_ = pipeline;
    if (pipeline_ && requested_) pipeline_->Stop();
}

}  // namespace vantage::apps
