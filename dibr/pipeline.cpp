#include "dibr/pipeline.h"

#include <chrono>

namespace vantage {
namespace {

double MsSince(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

void ViewSynthesisOptions::Validate() const {
    restore_tv.Validate();
    restore_weights.Validate();
    warp.Validate();
    disocclusion.Validate();
}

ViewSynthesizer::ViewSynthesizer(const ViewSynthesisOptions& options)
    : options_((options.Validate(), options)),
      restorer_(options.restore_tv),
      warper_(options.warp),
      filler_(options.disocclusion) {}

ViewSynthesisResult ViewSynthesizer::Render(const DepthImage& depth,
                                            const ColorImage& color,
                                            const PinholeIntrinsics& K,
                                            const VirtualCamera& target,
                                            const DepthImage& history_depth,
                                            const ColorImage& history_color) {
    const auto t_start = std::chrono::steady_clock::now();
    K.Validate();
    VANTAGE_CHECK_ARG(depth.cols == K.width && depth.rows == K.height,
                      "depth " << depth.cols << "x" << depth.rows << " vs K " << K.width << "x"
                               << K.height);
    VANTAGE_CHECK_ARG(color.size() == depth.size(), "colour " << color.cols << "x" << color.rows
                                                              << " vs depth " << depth.cols
                                                              << "x" << depth.rows);
    ViewSynthesisResult out;
    if (options_.restore) {
        const auto t0 = std::chrono::steady_clock::now();
        const cv::Mat g = ComputeTvWeights(color, options_.restore_weights);
        out.restored = DepthImage(restorer_.RestoreDepth(depth, g).image);
        out.restore_ms = MsSince(t0);
    } else {
        out.restored = depth;
    }
    if (target.IsIdentity(K)) {
        out.skipped = true;
        out.depth = out.restored;
        out.color = color;
        out.total_ms = MsSince(t_start);
        return out;
    }
    out.warped = warper_.Warp(out.restored, color, K, target);
    out.warp_ms = out.warped.seconds * 1e3;
    const DisocclusionResult f = filler_.Fill(out.warped, history_depth, history_color);
    out.disocclusion_ms = f.seconds * 1e3;
    out.depth = f.depth;
    out.color = f.color;
    out.weights = f.weights;
    out.hole_pixels = f.hole_pixels;
    out.history_pixels = f.history_pixels;
    out.total_ms = MsSince(t_start);
    return out;
}

}  // namespace vantage
