#pragma once
/// @file
/// Image-weighted Huber-TV inpainting by the Chambolle-Pock primal-dual algorithm, solved only on
/// the narrow band of the holes (thesis chapter 3, eqs. 3.1, 3.2, 3.16-3.19):
///
///   min_u  sum_x g(x) |grad u(x)|_alpha  [+ lambda/2 sum_{x in E} |u(x) - f(x)|^2]
///   subject to u = f on the known pixels outside E,
///
/// where |z|_alpha is the Huber norm of the (channel-coupled, Frobenius) gradient: |z|^2/(2 alpha)
/// for |z| <= alpha, |z| - alpha/2 beyond (alpha = 0 gives TV), grad uses forward differences
/// with Neumann boundaries and div = -grad^T backward differences, so <grad u, p> = -<u, div p>
/// holds exactly. E is empty in the thesis's hard-constraint mode (lambda = 0); with lambda > 0
/// it is the ring of known pixels within data_ring_px of a hole (the thesis's extended domain).
/// With weights per direction (g_x, g_y; ComputeDirectionalEdgeWeights) the term at pixel x is
/// h_{g alpha}(|(g_x d_x u, g_y d_y u)|) with g = max(g_x, g_y), the same model when g_x = g_y.
///
/// Only the holes and the pixels their gradients touch are iterated: the holes are split into
/// 8-connected components (independent problems), each indexed once as row spans of
/// structure-of-arrays storage and solved in parallel (TBB); a component whose boundary is
/// constant is filled exactly, a one-pixel hole is minimised directly (1-D convex problem), and
/// the others start from a push-pull fill.

#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <string>

#include "datasets/types.h"

namespace vantage {

/// How the primal and dual step sizes are chosen.
enum class TvStepRule {
    kPreconditioned,  // diagonal preconditioning (Pock-Chambolle 2011, alpha = 1), per pixel from g
    kScalar,          // constant tau, sigma with tau * sigma * L^2 < 1, L^2 = 8 (CP 2011, Alg. 1)
};

/// How the unknown pixels are initialised.
enum class TvWarmStart {
    kPushPull,      // push-pull pyramid interpolation of the known pixels (Gortler et al. 1996)
    kMean,          // the mean of the component's boundary values (a cold start)
    kCoarseToFine,  // solve the 2x downsampled problem first (recursively, push-pull at the
                    // coarsest level) and start from its bilinear upsampling
    kInput,         // the input image's own values at the unknown pixels, clamped to their
                    // component's boundary range (a caller's guess); push-pull where they
                    // are not finite
};

/// "preconditioned" / "scalar", "push-pull" / "mean" / "coarse-to-fine" / "input".
std::string ToString(TvStepRule rule);
std::string ToString(TvWarmStart warm_start);

/// Options of TvInpainter. Units: "u" is the unit of the image values (metres for depth).
struct TvInpaintOptions {
    float huber_alpha = 0.f;  // Huber transition of |grad u|, u per pixel, >= 0 (0 = TV)
    float lambda = 0.f;       // data weight on the ring E, 1 / u, >= 0 (0 = hard constraint)
    int data_ring_px = 2;     // width of E when lambda > 0 (Chebyshev distance), px, [1, 64]
    TvStepRule step_rule = TvStepRule::kPreconditioned;
    float tau = 0.35f;              // kScalar primal step (times step_scale), > 0
    float sigma = 0.35f;            // kScalar dual step (divided by step_scale), > 0;
                                    // tau * sigma * 8 < 1
    float step_scale = 0.f;         // primal / dual step ratio, u, >= 0: it makes the iteration
                                    // equivariant to scaling u. 0 = automatic per component:
                                    // auto_step_factor x the range of its boundary values
    float auto_step_factor = 0.3f;  // see step_scale, > 0
    float step_adapt_ratio = 1e-3f;      // adaptive steps: at a stopping test, a component whose
                                         // gap's node terms (the dual side) are below this fraction
                                         // of its variables' box terms has its primal / dual step
                                         // ratio raised by sqrt(this / (node / box)), at most 2x a
                                         // test and step_adapt_max_growth overall, >= 0 (0 = fixed
                                         // steps). On the eight `vantage bench restore` cases it
                                         // took the iterations to the 1e-3 gap from 1200 to 680 and
                                         // 540 (640x480) and from 1080 to 380 (cones), none more
    float step_adapt_max_growth = 64.f;  // see step_adapt_ratio, >= 1
    float step_adapt_min_gap = 3e-4f;    // a component whose relative gap falls below this goes
                                         // back to its first steps and adapts no more: long
                                         // primal steps carry the float rounding of div p into
                                         // u, and their iterates met a tight gap further from
                                         // the minimiser (tests to 1e-5 .. 1e-9), >= 0
    float dual_repair_trigger = 10.f;    // a stopping test whose gap is within this factor of
                                         // the tolerance also takes the gap at a repaired dual
                                         // (its divergence at the unknowns routed to the known
                                         // pixels; within 4x, also at the dual the primal
                                         // iterate defines, repaired alike) and keeps the
                                         // smallest, >= 0 (0 = off). On the
                                         // eight `vantage bench restore` cases it took the
                                         // iterations to the 1e-3 gap from 360 to 240 (320x180)
                                         // and from 700 to 520 (640x480)
    // Local refinement: at a stopping test that missed the tolerance by at most 30x, the rows
    // holding 90% of the gap's terms (and 4 rows on either side) run this many iterations on
    // their own, the rest of the band held, if they are at most 35% of the band's work; then the
    // band goes on; twice as many when the rows all lie within the last refinement's. A slow
    // spot (a cut along a weak colour edge) no longer holds up the whole band: built-in 640x480
    // view 1 reached the 1e-3 gap in 200 iterations instead of 380, >= 0 (0 = off).
    int hot_row_iterations = 100;
    float relaxation = 1.9f;        // over-relaxation rho of the primal-dual step, in (0, 2): each
                                    // step moves (u, p) rho times the plain Chambolle-Pock step
                                    // (Condat 2013, Alg. 3.1); 1 = plain. The steps next to a
                                    // stopping test are plain, so the gap is taken at a feasible
                                    // pair. 1.9 reached the same gap in 0.55-0.65x the iterations
                                    // of 1 on the built-in restore cases
    int max_iterations = 400;       // per component, > 0
    float gap_tolerance = 1e-3f;    // a component stops when its relative primal-dual gap
                                    // (gap / energy) falls below this, and all stop when the
                                    // call's does (gap and energy summed over the components),
                                    // >= 0 (0 = off)
    float change_tolerance = 0.f;   // or when max |u^{k+1} - u^k| falls below this, u, >= 0
                                    // (0 = off)
    int check_every = 20;           // iterations between stopping tests (one extra pass; the
                                    // steps next to a test are plain), > 0. 20 reached the
                                    // 1e-3 gap in 0.58-0.97x the time of 10 on the eight
                                    // `vantage bench restore` cases
    TvWarmStart warm_start = TvWarmStart::kPushPull;
    int coarse_min_variables = 512;  // kCoarseToFine: a level is solved from a coarser one only
                                     // if its largest component has at least this many
                                     // variables (else push-pull), > 0
    int coarse_min_size_px = 16;     // kCoarseToFine: the coarser level's width and height
                                     // are at least this, px, >= 2
    bool direct_single_pixels = true;  // solve one-pixel holes directly (1 channel, lambda = 0)
    int batch_variables = 2048;        // small components are solved together in batches of about
                                       // this many variables (one storage, one pass), > 0
    int parallel_min_pixels = 16384;   // batches with at least this many stored pixels run
                                       // their loops in parallel over spans, > 0

    /// @throws vantage::InvalidArgument naming the field, its value and the violated range.
    void Validate() const;
};

/// What one inpainting call did. energy and gap are over the terms that depend on the unknowns
/// (the band), summed over components in a fixed order: they do not depend on the thread count.
struct TvInpaintResult {
    cv::Mat image;                      // CV_32FC(C): the input with the holes (and E) filled
    int iterations = 0;                 // largest iteration count over the components
    std::int64_t pixel_iterations = 0;  // sum over components of iterations x variables
                                        // (coarser levels of kCoarseToFine and the variables of
                                        // local refinements included)
    double energy = 0;                  // primal energy of the band
    double gap = 0;                     // primal-dual gap (>= 0; 0 for components solved exactly)
    double relative_gap = 0;            // gap / energy (0 when energy is 0)
    bool converged = false;             // the call's relative gap met gap_tolerance, or every
                                        // component met a stopping tolerance (or was exact)
    int components = 0;                 // connected components of unknown pixels
    int exact_components = 0;          // of those, solved without iterating (constant or one pixel)
    int hot_row_passes = 0;            // local refinements run (hot_row_iterations)
    int primal_certified = 0;          // batches whose gap was met at the dual their primal
                                       // iterate defines (see dual_repair_trigger)
    float step_growth = 1.f;           // largest factor by which the adaptive steps raised a
                                       // component's primal / dual step ratio (1: never)
    std::int64_t hole_pixels = 0;      // unknown pixels
    std::int64_t variable_pixels = 0;  // hole pixels + E
    std::int64_t band_pixels = 0;      // pixels stored for the band (variables + their ring)
    std::int64_t unfilled_pixels = 0;  // unknown pixels left as they were (no known pixel at
                                       // all in the image)
    double seconds = 0;                // wall time of the call
};

/// Huber-TV inpainting with scratch buffers reused between calls. Not thread-safe on one object
/// (the calls themselves run in parallel with TBB); results do not depend on the thread count.
class TvInpainter {
   public:
    /// @throws vantage::InvalidArgument if options.Validate() throws.
    explicit TvInpainter(const TvInpaintOptions& options = {});
    ~TvInpainter();
    TvInpainter(const TvInpainter&) = delete;
    TvInpainter& operator=(const TvInpainter&) = delete;
    TvInpainter(TvInpainter&&) noexcept;
    TvInpainter& operator=(TvInpainter&&) noexcept;

    /// Inpaints the unknown pixels of a 1- to 4-channel float image, channels coupled.
    /// @param image   CV_32FC1..CV_32FC4; values of unknown pixels are ignored.
    /// @param known   CV_8UC1, same size; nonzero = known.
    /// @param weights CV_32FC1, same size, finite and >= 0 (g of the thesis's eq. 3.16, per
    ///                pixel: the weight of the forward-difference gradient at that pixel), or
    ///                CV_32FC2 (g_x, g_y: the weights of the x and y differences at that pixel;
    ///                the term is then h_{g alpha}(|(g_x d_x u, g_y d_y u)|) with g the larger,
    ///                which is g h_alpha(|grad u|) when g_x = g_y = g), or empty for g = 1.
    /// @throws vantage::InvalidArgument on a type or size mismatch, a non-finite known value or
    ///         a non-finite or negative weight (the message names the first such pixel).
    TvInpaintResult Inpaint(const cv::Mat& image,
                            const cv::Mat1b& known,
                            const cv::Mat& weights = cv::Mat());

    /// Restores a depth map: pixels with depth <= 0 are the holes (STYLE: 0 = invalid).
    /// result.image is CV_32FC1 in metres; an image without a known pixel is returned as is.
    /// @throws vantage::InvalidArgument if depth holds NaN or inf, or as Inpaint for weights.
    TvInpaintResult RestoreDepth(const DepthImage& depth_m, const cv::Mat& weights = cv::Mat());

    const TvInpaintOptions& options() const { return options_; }

   private:
    struct Scratch;
    TvInpaintOptions options_;
    std::unique_ptr<Scratch> scratch_;
};

}  // namespace vantage
