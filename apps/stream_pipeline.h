#pragma once
/// @file
/// The real-time pipeline (reference thesis 4.3): a tbb::flow graph from two sensor streams to
/// virtual views, as the tablet runs it.
///
///   depth source ─┐                                   ┌─ token ─┐
///                 ├─► synchronizer ─► [join: frame, token] ─► fusion ─► raycast ─► restore
///   colour source ┘                                                   ─► warp ─► disocclusion ─►
///   sink
///
/// - Sources: one thread each (a sensor is outside the graph), reading a Sequence in list order
///   and releasing every frame at its capture time on the stream clock (start + (t - t0) / rate),
///   or as fast as possible (rate 0). They put into the graph through reserve_wait/release_wait.
/// - Synchronizer: serial; a bounded buffer of recent colour frames and their poses; pairs
///   every depth frame with the latest colour frame at or before it (datasets/sync.h, thesis 4.3),
///   keeps `vantage dibr`'s rules (stride, one view per colour frame, frames without a pose).
/// - Fusion and raycast: the only writer and the only reader of the TSDF. One token circulates
///   between them (a join before fusion), so raycast of frame k runs right after fusion of k and
///   before fusion of k+1; the raycast image is a copy, so DIBR of frame k overlaps fusion of
///   later frames. With the single protocol fusion passes frames through and raycast moves the
///   raw depth into the colour camera.
///   Offline, a colour frame's pixels are read only once the synchronizer has picked it
///   (in the restore node), so unused colour frames cost nothing; live, the colour source
///   delivers decoded frames as a camera does.
/// - Restore, warp, disocclusion: serial nodes, each owning its solver's scratch; frames
///   k, k+1, k+2 are in different stages at once. Every stage's inner loops are TBB-parallel
///   and thread-count independent, so the scheduling never changes a pixel.
/// - Sink: a thread of its own, serving the frames in order (one tick per frame, as a serial
///   node); a sink that blocks on a disk or a display idles no TBB worker. Each frame handed to
///   it holds the graph (reserve_wait) until served, so the drain waits for the sink.
///
/// Modes. Offline: every frame is processed and none dropped; the depth source waits while
/// max_in_flight frames are between it and the sink, and the synchronizer decides a depth frame
/// only once the colour stream has passed its timestamp (or ended), so outputs are identical,
/// bit for bit, to `vantage dibr`'s, in order. Live: the synchronizer decides on arrival with
/// the colour frames received so far (the thesis's "last colour image already captured"), and
/// each node's input queue holds at most queue_capacity frames: a frame arriving at a full
/// queue pushes out the oldest waiting one, which is dropped and counted under that node.
///
/// Timestamps. Each stream must be strictly increasing in arrival order. A frame whose
/// timestamp is not greater than the last accepted one of its stream (out of order or a
/// duplicate) is dropped by the synchronizer and counted (drops.non_increasing_*); the stream
/// then behaves as if the frame had never been recorded.
///
/// Shutdown. End of both streams drains the graph. Stop() (Ctrl-C) ends the sources at once;
/// frames already decided are finished, depth frames whose colour had not yet arrived are
/// discarded. An exception in any node or source records the node and the depth frame, stops
/// the sources and discards every later frame; Run() then returns with `error` set. Outputs
/// already handed to the sink stay valid. No node ever waits on another thread's progress
/// except through the graph, so nothing can hang.

#include <atomic>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "datasets/sequence.h"
#include "dibr/pipeline.h"
#include "dibr/viewpoint.h"
#include "raycast/depth_protocols.h"

namespace vantage::apps {

enum class StreamMode { kOffline, kLive };
const char* ToString(StreamMode mode);
/// "offline" or "live". @throws vantage::InvalidArgument otherwise.
StreamMode ParseStreamMode(const std::string& name);

/// One virtual view handed to the sink (in output order).
struct StreamOutput {
    std::size_t index = 0;        // 0, 1, 2, ... over the outputs of the run
    std::size_t depth_index = 0;  // the depth frame (list position in the Sequence)
    std::size_t color_index = 0;  // the colour frame it is aligned to
    Timestamp depth_t = 0, color_t = 0;
    DepthImage depth;  // the virtual view's depth, m, 0 = none
    ColorImage color;  // the virtual view's colour, BGR8
    std::int64_t hole_pixels = 0;
    bool skipped = false;  // the virtual camera is the source camera: restore only
    double latency_ms = 0;  // depth frame's release on the stream clock -> sink call
    double done_s = 0;      // the sink call, s since the sources started
};

/// What the sink sees after every output (for a status line).
struct StreamStatus {
    std::size_t outputs = 0;
    std::size_t dropped = 0;  // all drops so far (queues and non-increasing timestamps)
    double elapsed_s = 0;     // since the sources started
    double latency_ms = 0;    // of this output
};

struct StreamOptions {
    StreamMode mode = StreamMode::kOffline;
    double rate = 0;  // playback speed, multiple of the recorded rate, > 0; 0 = as fast as possible
    DepthProtocolOptions depth;        // protocol, fusion, raycast, output size
    ViewSynthesisOptions synthesis;    // restore, warp, disocclusion
    VirtualCamera target;              // the eye's camera (its pose relative to the colour camera)
    int stride = 1;                    // an output every stride-th depth frame, >= 1
    int max_frames = 0;                // outputs, 0 = all; the stream ends after the last one
    std::size_t queue_capacity = 3;    // live: frames waiting in front of each node, >= 1;
                                       // 3 absorbs the start-up (the first fusion allocates
                                       // the map: 100-150 ms, 3-4 periods at 30 Hz)
    std::size_t max_in_flight = 6;     // offline: frames between depth source and sink, >= 1
    std::size_t color_buffer = 8;      // recent colour frames the synchronizer keeps, >= 2
    /// Called for every output, in order, on the sink's own thread (not a TBB worker); may
    /// block (back pressure in offline mode, drops in live mode). An exception counts as the
    /// sink's.
    std::function<void(const StreamOutput&)> sink;
    /// Called after every output (e.g. a status line); must not throw.
    std::function<void(const StreamStatus&)> on_status;
    /// Called at the start of every node's work on a frame with the node's name and the depth
    /// frame index ("depth source", "colour source" pass their own index). For fault injection
    /// and tests; an exception thrown here counts as that node's.
    std::function<void(const std::string& node, std::size_t frame)> on_node;

    /// @throws vantage::InvalidArgument naming the field.
    void Validate() const;
};

/// Per-node accounting.
struct StreamNodeStats {
    std::string name;
    std::size_t frames = 0;       // frames the node worked on
    double busy_s = 0;            // wall time inside the node's body
    std::size_t queue_max = 0;    // largest number of frames waiting in front of it
    std::size_t dropped = 0;      // frames pushed out of its queue (live mode)
};

/// What Run() returns.
struct StreamResult {
    enum class Status { kCompleted, kInterrupted, kError } status = Status::kCompleted;
    std::size_t outputs = 0;
    std::size_t depth_frames = 0, color_frames = 0;  // released by the sources
    double wall_s = 0;                               // sources' start to the graph's drain
    std::vector<double> latency_ms;                  // per output, in order
    std::vector<double> done_s;                      // per output: sink done, s since start
    std::vector<StreamNodeStats> nodes;              // in graph order
    std::size_t dropped_non_increasing_depth = 0, dropped_non_increasing_color = 0;
    std::size_t dropped_queues = 0;                  // sum of the nodes' queue drops
    /// Depth frames that gave no output by the dibr rules (not drops): no pose, no colour
    /// frame yet, the colour frame already shown, not on the stride, past max_frames.
    std::map<std::string, std::size_t> no_output;
    std::size_t discarded = 0;  // frames abandoned by Stop() or after an error
    struct Failure {
        std::string node;
        std::size_t frame = 0;  // depth frame index (a source's own index for the sources)
        Timestamp t = 0;        // its timestamp, 0 when unknown
        std::string message;
    };
    std::optional<Failure> error;

    /// Outputs per second once the graph is full: over the outputs after the first tenth (at
    /// least the first), from the sink's completion of the first of them to that of the last;
    /// 0 with fewer than 10 outputs.
    double SustainedFramesPerSecond() const;
    std::size_t dropped() const {
        return dropped_queues + dropped_non_increasing_depth + dropped_non_increasing_color;
    }
    /// "stream: node 'restore' failed on depth frame 3 (t = ... s): ...".
    std::string ErrorMessage() const;
    /// Throughput, latency quantiles, per-node busy time, drops, as summary.json holds them.
    nlohmann::json ToJson() const;
};

/// The graph over one Sequence. Build it, call Run() once (from one thread), and Stop() from
/// any thread (a signal watcher) at any time.
class StreamPipeline {
   public:
    /// @throws vantage::InvalidArgument on invalid options or a sequence without colour frames.
    StreamPipeline(const Sequence& sequence, const StreamOptions& options);
    ~StreamPipeline();
    StreamPipeline(const StreamPipeline&) = delete;
    StreamPipeline& operator=(const StreamPipeline&) = delete;

    /// Streams the sequence through the graph; returns when the graph has drained. Errors in
    /// nodes are returned in StreamResult::error, never thrown.
    StreamResult Run();
    /// Ends the sources and lets the graph drain (thread-safe, idempotent, never blocks).
    void Stop();
    /// The camera of the depth and colour fed to DIBR (the output size).
    const PinholeIntrinsics& output_K() const;

   private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

/// A stop request that outlives pipelines: a signal watcher calls Request() from its thread;
/// the pipeline attached at that moment (or the next one attached) stops. Thread-safe.
class StreamStopSignal {
   public:
    void Request();
    bool requested() const;
    /// Attaches a running pipeline (stopped at once if a request came first); nullptr detaches.
    void Attach(StreamPipeline* pipeline);

   private:
    mutable std::mutex m_;
    StreamPipeline* pipeline_ = nullptr;
    bool requested_ = false;
};

}  // namespace vantage::apps
