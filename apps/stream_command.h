#pragma once
/// @file
/// `vantage stream DATASET --out DIR`: the real-time pipeline (apps/stream_pipeline.h) over a
/// recorded sequence played back at its recorded rate, a multiple of it, or as fast as
/// possible. Writes the virtual views as `vantage dibr` does (DIR/color/<t>.png,
/// DIR/depth/<t>.png, 16-bit mm) and DIR/summary.json (throughput, latency p50/p90/p99,
/// per-node busy time, drops). With --compare it also runs `vantage dibr`'s sequential loop on
/// the same input in the same process (into DIR/sequential/) and reports both frame rates and
/// whether every output file is identical.

#include <CLI/CLI.hpp>
#include <cstddef>
#include <functional>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "apps/cli.h"
#include "apps/dibr_command.h"
#include "apps/stream_pipeline.h"

namespace vantage::apps {

struct StreamArgs {
    /// Dataset, reader, --out, protocol, --size, view synthesis, screen, eye, stride,
    /// max-frames, overwrite, quiet: the flags shared with `vantage dibr`. DATASET may also be
    /// "builtin" or "builtin:N" (the built-in scene with N colour frames, default 300, written
    /// to DIR/scene/ unless it is there already).
    DibrArgs view;
    StreamMode mode = StreamMode::kOffline;
    double rate = 0;                // multiple of the recorded rate, > 0; 0 = as fast as possible
    std::size_t queue_capacity = 3;  // live: frames waiting per node (see StreamOptions)
    std::size_t max_in_flight = 6;   // offline: frames in the graph
    int status_every = 10;           // status line every N views when stderr is not a terminal
    bool compare = false;            // also run the sequential loop and compare outputs
    int repeats = 1;                 // --compare: sequential/graph pairs, medians reported
    std::shared_ptr<StreamStopSignal> stop;  // Ctrl-C; may be null
    /// Called after each view is written (tests).
    std::function<void(const StreamOutput&)> on_output;
    /// Fault injection (StreamOptions::on_node).
    std::function<void(const std::string& node, std::size_t frame)> on_node;
};

/// Runs the stream; returns summary.json's content (written also when a node fails).
/// @throws vantage::InvalidArgument on bad arguments, vantage::IoError on unreadable data or
///         existing outputs without overwrite, vantage::Error when a node failed (the message
///         names the node and the frame; the views written before stay valid).
nlohmann::json RunStream(const StreamArgs& args);

/// Adds `vantage stream`.
void RegisterStreamCommand(CLI::App& app, CommandSet& set);

}  // namespace vantage::apps
