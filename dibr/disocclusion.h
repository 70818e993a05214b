#pragma once
/// @file
/// Disocclusion filling (reference thesis 4.2, Figure 4.3): the holes of a warped view are
/// filled by the weighted TV inpainting of tv_inpaint.h, with a weight map that makes gradients
/// cheap on the foreground edges next to the holes, so that only background information flows
/// into them. Depth is filled first; colour uses the channel-coupled solver (B, G, R share one
/// index and one weight image).
///
/// Methods:
/// - kContourWeighted (the thesis): g = contour_weight on the warper's contour image (the
///   foreground side of the mesh splits, optionally dilated) and on the pixels just left of and
///   above it (whose forward differences reach into it), 1 elsewhere; every covered pixel is
///   known.
/// - kDepthAware: the foreground is found from depth alone: a covered pixel within 2 px of a
///   hole that is nearer than the farthest covered pixel of its 5x5 window by more than
///   depth_jump_m. Those pixels leave the known set (the solve does not see their values; they
///   are put back afterwards) and get g = contour_weight (as the contour above). Colour then also
///   cuts every forward difference across a jump of the filled virtual depth.
///
/// Fill from history: with a depth (and colour) rendered at the virtual pose from a fused model
/// of earlier frames, hole pixels that the model saw take its values first; only the rest is
/// inpainted.

#include <cstdint>
#include <opencv2/core.hpp>
#include <string>

#include "datasets/types.h"
#include "dibr/depth_mesh_warp.h"
#include "dibr/tv_inpaint.h"

namespace vantage {

enum class DisocclusionMethod { kContourWeighted, kDepthAware };
/// "contour" / "depth-aware".
std::string ToString(DisocclusionMethod method);
/// @throws vantage::InvalidArgument on an unknown name.
DisocclusionMethod ParseDisocclusionMethod(const std::string& name);

struct DisocclusionOptions {
    static TvInpaintOptions CappedTv(int max_iterations, float huber_alpha = 0.f) {
        TvInpaintOptions o;
        o.max_iterations = max_iterations;
        o.huber_alpha = huber_alpha;
        return o;
    }

    DisocclusionMethod method = DisocclusionMethod::kContourWeighted;
    float contour_weight = 1e-3f;  // g on the foreground edges, [0, 1]
    int contour_dilate_px = 0;     // dilation of the contour (Chebyshev), px, [0, 8]
    float depth_jump_m = 0.2f;     // kDepthAware: foreground test and colour cuts, m, > 0
    bool fill_color = true;        // also fill the colour (false: depth only)
    // The solvers stop at 50 iterations by default: the holes start from push-pull and the
    // contour weights decide in the first tens of iterations which side flows in; later ones
    // only smooth, and cost 4x the time for no better view (dibr/README.md, "Disocclusion: the
    // iteration cap").
    TvInpaintOptions depth_tv = CappedTv(50);  // depth solver (TV by default)
    // Colour solver, values in 8-bit levels: Huber-TV with alpha 8 levels / px, which fills
    // texture smoothly where TV leaves flat patches: Middlebury holes +0.18 dB (teddy) and
    // +0.14 dB (cones) over TV, SSIM up on both (dibr/README.md, "Disocclusion: Huber colour").
    TvInpaintOptions color_tv = CappedTv(50, 8.f);
    // The colour solver's warm start: a hole run closed on both sides in its row starts from the
    // colour of the end whose depth is nearer the filled depth (the background, iVSRS-style),
    // the rest from push-pull. Middlebury holes +0.06 dB (teddy) and +0.05 dB (cones), SSIM up;
    // built-in scene disoccluded pixels +0.06 / +0.21 dB at 15 / 20 cm (dibr/README.md,
    // "Disocclusion: background row start"). true sets color_tv.warm_start to kInput; false
    // keeps color_tv.warm_start (push-pull by default).
    bool color_row_start = true;

    /// @throws vantage::InvalidArgument naming the field.
    void Validate() const;
};

struct DisocclusionResult {
    DepthImage depth;    // filled virtual depth, m (0 only where the image has no known pixel)
    ColorImage color;    // filled virtual colour (the warped one when fill_color is false)
    cv::Mat1f weights;   // the depth solver's weight image g
    cv::Mat1b known;     // the known set of the depth solve (255 = known)
    std::int64_t hole_pixels = 0;     // holes of the warped view
    std::int64_t history_pixels = 0;  // of those, filled from history
    int depth_iterations = 0, color_iterations = 0;
    bool converged = true;
    double history_ms = 0, depth_ms = 0, color_ms = 0, seconds = 0;
};

/// Fills disocclusions. Keeps its two TV inpainters (and their scratch) between calls: not
/// thread-safe on one object.
class DisocclusionFiller {
   public:
    /// @throws vantage::InvalidArgument if options.Validate() throws.
    explicit DisocclusionFiller(const DisocclusionOptions& options = {});

    /// Fills warped's holes. history_depth / history_color: optional images of the virtual
    /// camera from earlier observations (0 = none there); history_color may be empty.
    /// @throws vantage::InvalidArgument on image size mismatches.
    DisocclusionResult Fill(const WarpResult& warped,
                            const DepthImage& history_depth = DepthImage(),
                            const ColorImage& history_color = ColorImage());

    const DisocclusionOptions& options() const { return options_; }

   private:
    const DisocclusionOptions options_;
    TvInpainter depth_tv_, color_tv_;
};

}  // namespace vantage
