#pragma once
/// @file
/// The command-line flags that `vantage dibr` and `vantage stream` share (dataset, output,
/// reader options, depth protocol, eye and screen, output size, view-synthesis back ends,
/// stride, frame limit), parsed into one DibrArgs so that both commands accept the same
/// spellings and defaults.

#include <CLI/CLI.hpp>
#include <cstddef>
#include <string>
#include <vector>

#include "apps/dibr_command.h"

namespace vantage::apps {

/// The flags kept as text until ApplyViewOptions parses them (CLI11 binds them here).
struct ViewFlagText {
    std::string format = "auto";
    std::string protocol = "integrated";
    std::string eye;     // "X,Y,Z" in the screen frame, m
    std::string screen;  // "W_M,H_M,W_PX,H_PX"
    std::string size;    // "WxH"
    std::string method = "contour";
    std::string backend = "cpu";
    std::string split = "absolute";
};

/// Adds DATASET, --out, the reader options, --protocol, --eye, --screen, --size,
/// --disocclusion, --backend, --split, --split-threshold, the solver caps (AddSolverCapOptions),
/// --stride, --max-frames, --overwrite and --quiet to cmd, bound to args and text (both must
/// outlive the parse).
void AddViewOptions(CLI::App* cmd, DibrArgs* args, ViewFlagText* text);

/// Adds --restore-iterations (the restoration's Huber-TV cap) and --fill-iterations (the
/// disocclusion's depth and colour TV caps, SetFillIterations) to cmd, bound to synthesis (which
/// must outlive the parse): what users tune to trade run time against error.
void AddSolverCapOptions(CLI::App* cmd, ViewSynthesisOptions* synthesis);

/// Sets both disocclusion solvers' max_iterations.
void SetFillIterations(int max_iterations, ViewSynthesisOptions* synthesis);

/// Parses the text flags into args (format, protocol, eye, screen, size, disocclusion method,
/// warp back end, split rule).
/// @throws vantage::InvalidArgument naming the flag and its value.
void ApplyViewOptions(const ViewFlagText& text, DibrArgs* args);

/// The n comma-separated finite numbers of a flag's value ("0,0.02,0.15").
/// @throws vantage::InvalidArgument naming the flag when the count or a number is wrong.
std::vector<double> ParseNumberList(const std::string& text, std::size_t n, const std::string& flag);

}  // namespace vantage::apps
