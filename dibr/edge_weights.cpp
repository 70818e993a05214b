#include "dibr/edge_weights.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <cmath>
#include <opencv2/imgproc.hpp>

namespace vantage {

std::string ToString(EdgeWeightKind kind) {
    return kind == EdgeWeightKind::kRational ? "rational" : "exponential";
}

EdgeWeightKind ParseEdgeWeightKind(const std::string& name) {
    if (name == "rational") return EdgeWeightKind::kRational;
    if (name == "exponential" || name == "exp") return EdgeWeightKind::kExponential;
    throw InvalidArgument("unknown edge weight '" + name + "' (rational|exponential)");
}

void EdgeWeightOptions::Validate() const {
    VANTAGE_CHECK_ARG(std::isfinite(s) && s > 0.f, "EdgeWeightOptions::s = " << s);
    VANTAGE_CHECK_ARG(std::isfinite(beta) && beta > 0.f, "EdgeWeightOptions::beta = " << beta);
    VANTAGE_CHECK_ARG(std::isfinite(gamma) && gamma > 0.f, "EdgeWeightOptions::gamma = " << gamma);
    VANTAGE_CHECK_ARG(min_weight >= 0.f && min_weight <= 1.f,
                      "EdgeWeightOptions::min_weight = " << min_weight);
    VANTAGE_CHECK_ARG(std::isfinite(blur_sigma_px) && blur_sigma_px >= 0.f,
                      "EdgeWeightOptions::blur_sigma_px = " << blur_sigma_px);
}

namespace {

// Calls write(out_row, row, below, width) per row, in parallel, with the colour image as float
// (pre-smoothed when asked) and weight(grad2), the options' law floored at min_weight.
template <typename Out, typename F>
void FillWeights(const ColorImage& color,
                 const EdgeWeightOptions& options,
                 const char* who,
                 cv::Mat_<Out>* g,
                 F&& write) {
    options.Validate();
    VANTAGE_CHECK_ARG(!color.empty(), who << ": empty colour image");
    cv::Mat3f c;
    color.convertTo(c, CV_32F);
    if (options.blur_sigma_px > 0.f) {
        cv::GaussianBlur(c, c, cv::Size(), options.blur_sigma_px, options.blur_sigma_px,
                         cv::BORDER_REPLICATE);
    }
    const int W = c.cols, H = c.rows;
    g->create(c.size());
    const float inv_s2 = 1.f / (options.s * options.s);
    const float half_gamma = 0.5f * options.gamma;
    // The weight law is chosen outside the pixel loop (STYLE 3).
    auto fill = [&](auto weight_of_grad2) {
        const auto weight = [&](float grad2) {
            return std::max(weight_of_grad2(grad2), options.min_weight);
        };
        tbb::parallel_for(tbb::blocked_range<int>(0, H), [&](const tbb::blocked_range<int>& rows) {
            for (int y = rows.begin(); y != rows.end(); ++y) {
                write((*g)[y], c[y], c[std::min(y + 1, H - 1)], W, weight);
            }
        });
    };
    if (options.kind == EdgeWeightKind::kRational) {
        fill([&](float grad2) { return 1.f / (1.f + grad2 * inv_s2); });
    } else {
        fill([&](float grad2) { return std::exp(-options.beta * std::pow(grad2, half_gamma)); });
    }
}

}  // namespace

cv::Mat1f ComputeEdgeWeights(const ColorImage& color, const EdgeWeightOptions& options) {
    cv::Mat1f g;
    FillWeights(color, options, "ComputeEdgeWeights", &g,
                [](float* out, const cv::Vec3f* row, const cv::Vec3f* below, int W, auto&& weight) {
                    for (int x = 0; x < W; ++x) {
                        const cv::Vec3f dx = row[std::min(x + 1, W - 1)] - row[x];
                        const cv::Vec3f dy = below[x] - row[x];
                        // RMS over channels
                        out[x] = weight((dx.dot(dx) + dy.dot(dy)) / 3.f);
                    }
                });
    return g;
}

cv::Mat2f ComputeDirectionalEdgeWeights(const ColorImage& color, const EdgeWeightOptions& options) {
    cv::Mat2f g;
    FillWeights(
        color, options, "ComputeDirectionalEdgeWeights", &g,
        [](cv::Vec2f* out, const cv::Vec3f* row, const cv::Vec3f* below, int W, auto&& weight) {
            for (int x = 0; x < W; ++x) {
                const cv::Vec3f dx = row[std::min(x + 1, W - 1)] - row[x];
                const cv::Vec3f dy = below[x] - row[x];
                out[x] = cv::Vec2f(weight(dx.dot(dx) / 3.f), weight(dy.dot(dy) / 3.f));
            }
        });
    return g;
}

cv::Mat ComputeTvWeights(const ColorImage& color, const EdgeWeightOptions& options) {
    if (options.per_direction) return ComputeDirectionalEdgeWeights(color, options);
    return ComputeEdgeWeights(color, options);
}

}  // namespace vantage
