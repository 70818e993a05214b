#include "apps/view_options.h"

#include <cmath>
#include <cstdlib>
#include <sstream>
#include <tuple>

#include "apps/cli.h"

namespace vantage::apps {

std::vector<double> ParseNumberList(const std::string& text, std::size_t n, const std::string& flag) {
    std::vector<double> out;
    std::string item;
    std::istringstream is(text);
    while (std::getline(is, item, ',')) {
        char* end = nullptr;
        const double v = std::strtod(item.c_str(), &end);
        VANTAGE_CHECK_ARG(!item.empty() && end == item.c_str() + item.size() && std::isfinite(v),
                          flag << " '" << text << "': '" << item << "' is not a number");
        out.push_back(v);
    }
    VANTAGE_CHECK_ARG(out.size() == n, flag << " '" << text << "': need " << n << " numbers");
    return out;
}

void AddViewOptions(CLI::App* cmd, DibrArgs* args, ViewFlagText* text) {
    cmd->add_option("DATASET", args->dataset, "Dataset folder")->required();
    cmd->add_option("--out", args->out_dir, "Output folder (color/, depth/, summary.json)")
        ->required();
    AddReaderOptions(cmd, &args->reader, &text->format);
    cmd->add_option("--protocol", text->protocol, "Depth: single|integrated|carved")
        ->capture_default_str();
    cmd->add_option("--eye", text->eye,
                    "Eye X,Y,Z in the screen frame, m (x right, y up, z towards the user; "
                    "default 0,0,0.15)");
    cmd->add_option("--screen", text->screen,
                    "Screen W_M,H_M,W_PX,H_PX (default 0.1512,0.0945 m at the output size)");
    cmd->add_option("--size", text->size, "Process and render at WxH (centre crop, then resample)");
    cmd->add_option("--disocclusion", text->method, "contour|depth-aware")->capture_default_str();
    cmd->add_option("--backend", text->backend, "Warp back end: cpu|osmesa")->capture_default_str();
    cmd->add_option("--split", text->split, "Mesh split rule: absolute|relative")
        ->capture_default_str();
    cmd->add_option("--split-threshold", args->synthesis.warp.split_threshold_m,
                    "Absolute split threshold, m")
        ->capture_default_str();
    AddSolverCapOptions(cmd, &args->synthesis);
    cmd->add_option("--stride", args->stride, "An output every K-th depth frame")
        ->capture_default_str();
    cmd->add_option("--max-frames", args->max_frames, "Output frames (0 = all)")
        ->capture_default_str();
    cmd->add_flag("--overwrite", args->overwrite, "Replace existing outputs");
    cmd->add_flag("--quiet", args->quiet, "No progress output");
}

void AddSolverCapOptions(CLI::App* cmd, ViewSynthesisOptions* synthesis) {
    cmd->add_option("--restore-iterations", synthesis->restore_tv.max_iterations,
                    "Depth restoration: Huber-TV iterations at most per hole component")
        ->check(CLI::PositiveNumber)
        ->capture_default_str();
    cmd->add_option_function<int>(
           "--fill-iterations", [synthesis](int n) { SetFillIterations(n, synthesis); },
           "Disocclusion: TV iterations at most per hole component, depth and colour "
           "(default " +
               std::to_string(synthesis->disocclusion.depth_tv.max_iterations) + ")")
        ->check(CLI::PositiveNumber);
}

void SetFillIterations(int max_iterations, ViewSynthesisOptions* synthesis) {
    synthesis->disocclusion.depth_tv.max_iterations = max_iterations;
    synthesis->disocclusion.color_tv.max_iterations = max_iterations;
}

void ApplyViewOptions(const ViewFlagText& text, DibrArgs* args) {
    ApplyReaderFormat(text.format, &args->reader);
    args->depth.protocol = ParseDepthProtocol(text.protocol);
    if (!text.eye.empty()) {
        const auto e = ParseNumberList(text.eye, 3, "--eye");
        args->eye_in_screen_m = {e[0], e[1], e[2]};
    }
    if (!text.screen.empty()) {
        const auto s = ParseNumberList(text.screen, 4, "--screen");
        args->screen.width_m = s[0];
        args->screen.height_m = s[1];
        VANTAGE_CHECK_ARG(s[2] == std::floor(s[2]) && s[3] == std::floor(s[3]) && s[2] > 0 &&
                              s[3] > 0 && s[2] < 1e5 && s[3] < 1e5,
                          "--screen '" << text.screen << "': pixel counts must be positive integers");
        args->screen.width_px = static_cast<int>(s[2]);
        args->screen.height_px = static_cast<int>(s[3]);
        args->screen_px_given = true;
    }
    if (!text.size.empty()) {
        std::tie(args->depth.width, args->depth.height) = ParseImageSize(text.size, "--size");
    }
    args->synthesis.disocclusion.method = ParseDisocclusionMethod(text.method);
    args->synthesis.warp.backend = ParseWarpBackend(text.backend);
    args->synthesis.warp.split_rule = ParseSplitRule(text.split);
}

}  // namespace vantage::apps
