#pragma once
/// @file
/// Piecewise-affine inpainting: second-order total generalized variation (Bredies, Kunisch, Pock
/// 2010; thesis future work 6.1.3), for slanted planes where TV staircases:
///
///   min_{u, w}  sum_{x in D} alpha1 g(x) |grad u(x) - w(x)| + alpha0 |eps(w)(x)|_F
///   subject to u = f on the known pixels,
///
/// on the domain D of each hole dilated by ring_px (the thesis's extended domain E u D). grad
/// uses forward differences, the symmetrized gradient eps(w) backward differences, both masked
/// to D; |.|_F counts the off-diagonal entry twice. Solved by Chambolle-Pock (Alg. 1) with
/// scalar steps, tau * sigma * L^2 < 1 with L^2 = 12, from a Huber-TV warm start.

#include <cstdint>
#include <opencv2/core.hpp>

#include "datasets/types.h"
#include "dibr/tv_inpaint.h"

namespace vantage {

/// Options of TgvInpainter. "u" is the unit of the image values (metres for depth).
struct TgvInpaintOptions {
    float alpha1 = 1.f;              // weight of |grad u - w|, > 0
    float alpha0 = 2.f;              // weight of |eps(w)|, > 0 (alpha0 / alpha1 = 2 is classic)
    int ring_px = 3;                 // domain D = holes dilated by this (Chebyshev), px, [1, 64]
    float tau = 0.28f;               // primal step (times step_scale), > 0
    float sigma = 0.28f;             // dual step (divided by step_scale), > 0; tau * sigma * 12 < 1
    float step_scale = 0.f;          // u, >= 0; 0 = 0.3 x the range of each domain's known values
    int max_iterations = 3000;       // per component, > 0
    float change_tolerance = 1e-6f;  // stop when max |u^{k+1} - u^k| < this x step scale, >= 0
    int check_every = 50;            // iterations between stopping tests, > 0
    TvInpaintOptions warm_start;     // the Huber-TV solve that initialises u (w = its gradient)

    /// @throws vantage::InvalidArgument naming the field.
    void Validate() const;
};

/// What one TGV call did; energies are summed in component order.
struct TgvInpaintResult {
    cv::Mat image;           // CV_32FC1
    int iterations = 0;      // largest over components
    double energy = 0;       // TGV energy of the domains
    bool converged = false;  // every component met change_tolerance
    int components = 0;
    std::int64_t hole_pixels = 0, domain_pixels = 0;
    std::int64_t unfilled_pixels = 0;  // holes left as they were (no known pixel at all)
    double seconds = 0;
};

/// Second-order TGV inpainting of one-channel images. Not thread-safe on one object; results do
/// not depend on the thread count.
class TgvInpainter {
   public:
    /// @throws vantage::InvalidArgument if options.Validate() throws.
    explicit TgvInpainter(const TgvInpaintOptions& options = {});

    /// Same contract as TvInpainter::Inpaint, for CV_32FC1 images.
    /// @throws vantage::InvalidArgument on bad inputs (see TvInpainter::Inpaint).
    TgvInpaintResult Inpaint(const cv::Mat1f& image,
                             const cv::Mat1b& known,
                             const cv::Mat1f& weights = cv::Mat1f());
    /// Depth restoration: pixels with depth <= 0 are holes.
    /// @throws vantage::InvalidArgument if depth holds NaN or inf (see TvInpainter).
    TgvInpaintResult RestoreDepth(const DepthImage& depth_m,
                                  const cv::Mat1f& weights = cv::Mat1f());

    const TgvInpaintOptions& options() const { return options_; }

   private:
    TgvInpaintOptions options_;
    TvInpainter warm_;
};

}  // namespace vantage
