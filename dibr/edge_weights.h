#pragma once
/// @file
/// Regularization weights from a colour image (thesis section 3.4): low across colour edges, so
/// that a depth jump costs less where the colour jumps too.

#include <opencv2/core.hpp>
#include <string>

#include "datasets/types.h"

namespace vantage {

enum class EdgeWeightKind {
    kRational,     // g = 1 / (1 + |grad I|^2 / s^2) (thesis, Perona-Malik)
    kExponential,  // g = exp(-beta |grad I|^gamma)
};

/// "rational" / "exponential".
std::string ToString(EdgeWeightKind kind);
/// Inverse of ToString. @throws vantage::InvalidArgument on an unknown name.
EdgeWeightKind ParseEdgeWeightKind(const std::string& name);

/// Options of ComputeEdgeWeights. |grad I| is in 8-bit grey levels per pixel: the RMS over the
/// B, G, R channels of the forward-difference gradient at the pixel (the same differences the
/// TV solver applies at that pixel), so colour edges of equal brightness count too.
struct EdgeWeightOptions {
    EdgeWeightKind kind = EdgeWeightKind::kRational;
    float s = 8.f;            // kRational: gradient scale, levels / px, > 0
    float beta = 0.2f;        // kExponential: rate, > 0
    float gamma = 0.8f;       // kExponential: exponent, > 0
    float min_weight = 0.02f;  // lower bound of g, [0, 1]. Both laws saturate across strong
                               // edges (g ~ 1e-3), so a hole pixel whose colour differs from
                               // all its neighbours (a thin rim, a small patch) would take the
                               // side of the largest of several tiny weights, i.e. of colour
                               // noise; the floor keeps a minimum length cost, so such pixels
                               // follow the geometry (the shorter cut) instead
    float blur_sigma_px = 0;  // Gaussian pre-smoothing of the colour image, px, >= 0 (0 = none)
    bool per_direction = false;  // ComputeTvWeights: (g_x, g_y) per pixel, each from its own
                                 // colour difference (ComputeDirectionalEdgeWeights), instead
                                 // of one g per pixel (ComputeEdgeWeights, the thesis's)

    /// @throws vantage::InvalidArgument naming the field.
    void Validate() const;
};

/// Per-pixel weights g in [min_weight, 1], CV_32FC1, same size as color. Parallel over rows;
/// the result does not depend on the thread count.
/// @throws vantage::InvalidArgument if color is empty or options are invalid.
cv::Mat1f ComputeEdgeWeights(const ColorImage& color, const EdgeWeightOptions& options = {});

/// Per-direction weights (g_x, g_y), CV_32FC2, same size as color: g_x at a pixel from the
/// colour difference to its right neighbour only, g_y from the one to the pixel below only
/// (the same law and floor as ComputeEdgeWeights; 1 where the difference leaves the image).
/// A depth jump between two pixels then costs what the colour difference of those two pixels
/// says: beside a horizontal colour edge a vertical depth jump is not made cheap, as it is
/// with one weight per pixel, whose g is low wherever any of its two differences is large.
/// The TV solver takes them as CV_32FC2 weights (TvInpainter::Inpaint). Parallel over rows;
/// the result does not depend on the thread count.
/// @throws vantage::InvalidArgument if color is empty or options are invalid.
cv::Mat2f ComputeDirectionalEdgeWeights(const ColorImage& color,
                                        const EdgeWeightOptions& options = {});

/// The TV solver's weights as the options ask: ComputeDirectionalEdgeWeights (CV_32FC2) when
/// options.per_direction, else ComputeEdgeWeights (CV_32FC1).
/// @throws vantage::InvalidArgument if color is empty or options are invalid.
cv::Mat ComputeTvWeights(const ColorImage& color, const EdgeWeightOptions& options = {});

}  // namespace vantage
