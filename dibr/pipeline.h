#pragma once
/// @file
/// The view synthesis pipeline of the reference thesis (4.2, Figure 4.2): restore the input
/// depth (colour-weighted Huber-TV), warp depth and colour into the virtual camera through the
/// split depth mesh, fill the disocclusions (contour-weighted TV). A virtual camera equal to the
/// source camera skips warping and disocclusion: only the depth holes are inpainted.

#include <opencv2/core.hpp>

#include "datasets/types.h"
#include "dibr/depth_mesh_warp.h"
#include "dibr/disocclusion.h"
#include "dibr/edge_weights.h"
#include "dibr/tv_inpaint.h"
#include "dibr/viewpoint.h"

namespace vantage {

struct ViewSynthesisOptions {
    bool restore = true;  // restore the input depth first (false: it is already complete)
    TvInpaintOptions restore_tv = [] {
        TvInpaintOptions o;
        // Huber-TV as `vantage restore`, but with the library's step ratio (0.3), not the
        // restore command's 0.1: with 0.1 the views from the eye at 20 cm lost 0.28 dB and the
        // held-out views 0.04-0.09 dB (`vantage demo`, built-in scene), although 0.1 restores
        // three of the four built-in `bench restore` cases to a lower RMSE.
        o.huber_alpha = 0.02f;  // m / px
        // No local refinement: these solves stop at the 400-iteration cap 25-60x above the
        // tolerance, where its passes buy nothing (`vantage bench dibr`, 640x480 restore 13.6
        // -> 14.5 ms with it, teddy and cones unchanged).
        o.hot_row_iterations = 0;
        return o;
    }();
    // Colour weights of the restoration: one per pixel here, where `vantage restore` takes one
    // per direction (dibr/README.md "Weights per direction": per direction with this alpha the
    // built-in views from the eye gained 0.02 / 0.05 dB at 15 / 20 cm and the held-out views
    // 0.06-0.17 dB, but their disoccluded pixels lost 0.04 / 0.25 dB, and Middlebury stayed
    // within 0.02 dB; with alpha 0.1 too the views lost 0.02 / 0.27 dB).
    EdgeWeightOptions restore_weights;
    WarpOptions warp;
    DisocclusionOptions disocclusion;

    /// @throws vantage::InvalidArgument naming the field.
    void Validate() const;
};

struct ViewSynthesisResult {
    DepthImage restored;   // the restored input depth (source camera), m
    WarpResult warped;     // empty when skipped
    DepthImage depth;      // the virtual view's depth, m
    ColorImage color;      // the virtual view's colour, BGR8
    cv::Mat1f weights;     // the disocclusion weight image (empty when skipped)
    bool skipped = false;  // the virtual camera is the source camera
    std::int64_t hole_pixels = 0, history_pixels = 0;
    double restore_ms = 0, warp_ms = 0, disocclusion_ms = 0, total_ms = 0;
};

/// Runs the pipeline frame by frame, reusing its solvers' scratch. Not thread-safe on one
/// object; every stage runs in parallel (TBB) and the result does not depend on the thread count.
class ViewSynthesizer {
   public:
    /// @throws vantage::InvalidArgument if options.Validate() throws, vantage::Error if the
    ///         OSMesa back end cannot make a context.
    explicit ViewSynthesizer(const ViewSynthesisOptions& options = {});

    /// Renders depth (metres, 0 = invalid) and colour (registered to it, camera K) into target.
    /// history_depth / history_color: optional images of target from earlier observations
    /// (DisocclusionFiller::Fill).
    /// @throws vantage::InvalidArgument on size mismatches or invalid cameras.
    ViewSynthesisResult Render(const DepthImage& depth,
                               const ColorImage& color,
                               const PinholeIntrinsics& K,
                               const VirtualCamera& target,
                               const DepthImage& history_depth = DepthImage(),
                               const ColorImage& history_color = ColorImage());

    const ViewSynthesisOptions& options() const { return options_; }

   private:
    const ViewSynthesisOptions options_;
    TvInpainter restorer_;
    DepthMeshWarper warper_;
    DisocclusionFiller filler_;
};

}  // namespace vantage
