#include "dibr/disocclusion.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>

namespace vantage {
namespace {

double MsSince(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

cv::Mat1b Dilate(const cv::Mat1b& m, int r) {
    if (r <= 0) return m.clone();
    cv::Mat1b out;
    cv::dilate(m, out, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * r + 1, 2 * r + 1)));
    return out;
}

// The pixels whose forward-difference term couples a pixel of edge to a neighbour: the edge
// pixels themselves (their right and lower pairs) and the pixels just left of and above them.
cv::Mat1b ForwardPairsOf(const cv::Mat1b& edge) {
    cv::Mat1b out = edge.clone();
    for (int v = 0; v < edge.rows; ++v) {
        const std::uint8_t* e = edge[v];
        const std::uint8_t* below = v + 1 < edge.rows ? edge[v + 1] : nullptr;
        std::uint8_t* o = out[v];
        for (int u = 0; u < edge.cols; ++u) {
            if ((u + 1 < edge.cols && e[u + 1]) || (below && below[u])) o[u] = 255;
        }
    }
    return out;
}

// Covered pixels within 2 px of a hole that are nearer than the farthest covered pixel of
// their 5x5 window by more than jump_m.
cv::Mat1b DepthForeground(const DepthImage& depth, const cv::Mat1b& hole, float jump_m) {
    cv::Mat1f far;
    cv::dilate(depth, far, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(5, 5)));
    const cv::Mat1b near_hole = Dilate(hole, 2);
    cv::Mat1b fg(depth.size(), 0);
    tbb::parallel_for(tbb::blocked_range<int>(0, depth.rows, 16), [&](const tbb::blocked_range<int>& r) {
        for (int v = r.begin(); v < r.end(); ++v) {
            const float* d = depth[v];
            const float* f = far[v];
            const std::uint8_t* h = hole[v];
            const std::uint8_t* n = near_hole[v];
            std::uint8_t* o = fg[v];
            for (int u = 0; u < depth.cols; ++u) {
                o[u] = (!h[u] && n[u] && IsValidDepth(d[u]) && f[u] - d[u] > jump_m) ? 255 : 0;
            }
        }
    });
    return fg;
}

// The colour solver's row start (DisocclusionOptions::color_row_start), written into the hole
// pixels of color: a hole run closed on both sides in its row takes the colour of the end whose
// depth is nearer the filled depth there (the contour-weighted fill gave the hole the
// background's depth, so that end is the background); other hole pixels become NaN, where the
// solver starts from push-pull. Known pixels are only read.
void StartRowsFromTheBackground(const cv::Mat1b& known,
                                const DepthImage& filled,
                                cv::Mat3f* color) {
    const float nan = std::numeric_limits<float>::quiet_NaN();
    const int w = color->cols;
    tbb::parallel_for(
        tbb::blocked_range<int>(0, color->rows, 16), [&](const tbb::blocked_range<int>& r) {
            for (int v = r.begin(); v < r.end(); ++v) {
                const std::uint8_t* k = known[v];
                const float* d = filled[v];
                cv::Vec3f* c = (*color)[v];
                for (int u = 0; u < w;) {
                    if (k[u]) {
                        ++u;
                        continue;
                    }
                    int end = u;
                    while (end < w && !k[end]) ++end;
                    const int left = u - 1, right = end;  // the run's known ends, if inside
                    const bool closed = left >= 0 && right < w;
                    for (int x = u; x < end; ++x) {
                        c[x] = !closed ? cv::Vec3f(nan, nan, nan)
                               : std::abs(d[left] - d[x]) <= std::abs(d[right] - d[x]) ? c[left]
                                                                                       : c[right];
                    }
                    u = end;
                }
            }
        });
}

}  // namespace

std::string ToString(DisocclusionMethod method) {
    return method == DisocclusionMethod::kContourWeighted ? "contour" : "depth-aware";
}

DisocclusionMethod ParseDisocclusionMethod(const std::string& name) {
    if (name == "contour") return DisocclusionMethod::kContourWeighted;
    if (name == "depth-aware") return DisocclusionMethod::kDepthAware;
    throw InvalidArgument("disocclusion method must be contour|depth-aware, not '" + name + "'");
}

void DisocclusionOptions::Validate() const {
    VANTAGE_CHECK_ARG(contour_weight >= 0.f && contour_weight <= 1.f,
                      "DisocclusionOptions::contour_weight = " << contour_weight
                                                               << ", need [0, 1]");
    VANTAGE_CHECK_ARG(contour_dilate_px >= 0 && contour_dilate_px <= 8,
                      "DisocclusionOptions::contour_dilate_px = " << contour_dilate_px
                                                                  << ", need [0, 8]");
    VANTAGE_CHECK_ARG(std::isfinite(depth_jump_m) && depth_jump_m > 0.f,
                      "DisocclusionOptions::depth_jump_m = " << depth_jump_m << ", need > 0");
    depth_tv.Validate();
    color_tv.Validate();
}

DisocclusionFiller::DisocclusionFiller(const DisocclusionOptions& options)
    : options_((options.Validate(), options)), depth_tv_(options.depth_tv), color_tv_([&] {
          TvInpaintOptions o = options.color_tv;
          if (options.color_row_start) o.warm_start = TvWarmStart::kInput;
          return o;
      }()) {}

DisocclusionResult DisocclusionFiller::Fill(const WarpResult& warped,
                                            const DepthImage& history_depth,
                                            const ColorImage& history_color) {
    const auto t_start = std::chrono::steady_clock::now();
    const cv::Size size = warped.depth.size();
    VANTAGE_CHECK_ARG(warped.color.size() == size && warped.hole.size() == size &&
                          warped.contour.size() == size,
                      "WarpResult images differ in size");
    VANTAGE_CHECK_ARG(history_depth.empty() || history_depth.size() == size,
                      "history depth " << history_depth.cols << "x" << history_depth.rows
                                       << " vs view " << size.width << "x" << size.height);
    VANTAGE_CHECK_ARG(history_color.empty() || history_color.size() == size,
                      "history colour " << history_color.cols << "x" << history_color.rows
                                        << " vs view " << size.width << "x" << size.height);
    DisocclusionResult out;
    out.hole_pixels = warped.hole_pixels;
    DepthImage depth = warped.depth.clone();
    ColorImage color = warped.color.clone();
    cv::Mat1b hole = warped.hole.clone();

    // Fill from history first: real observations beat any inpainting.
    if (!history_depth.empty()) {
        const auto t0 = std::chrono::steady_clock::now();
        for (int v = 0; v < size.height; ++v) {
            std::uint8_t* h = hole[v];
            const float* hd = history_depth[v];
            float* d = depth[v];
            for (int u = 0; u < size.width; ++u) {
                if (!h[u] || !IsValidDepth(hd[u])) continue;
                d[u] = hd[u];
                if (!history_color.empty()) color(v, u) = history_color(v, u);
                h[u] = 0;
                ++out.history_pixels;
            }
        }
        out.history_ms = MsSince(t0);
    }

    // Known set and weights.
    const float w_low = options_.contour_weight;
    cv::Mat1b known;
    cv::bitwise_not(hole, known);
    cv::Mat1b excluded;  // kDepthAware: foreground pixels taken out of the known set
    cv::Mat1b low;
    if (options_.method == DisocclusionMethod::kContourWeighted) {
        low = ForwardPairsOf(Dilate(warped.contour, options_.contour_dilate_px));
    } else {
        excluded = DepthForeground(depth, hole, options_.depth_jump_m);
        known.setTo(0, excluded);
        low = ForwardPairsOf(Dilate(excluded, options_.contour_dilate_px));
    }
    out.weights.create(size);
    out.weights.setTo(1.f);
    out.weights.setTo(w_low, low);
    out.known = known;

    const bool any_unknown = cv::countNonZero(known) < static_cast<int>(known.total());
    const auto t_depth = std::chrono::steady_clock::now();
    if (any_unknown) {
        const TvInpaintResult r = depth_tv_.Inpaint(depth, known, out.weights);
        out.depth = DepthImage(r.image);
        out.depth_iterations = r.iterations;
        out.converged = out.converged && r.converged;
        if (!excluded.empty()) depth.copyTo(out.depth, excluded);
    } else {
        out.depth = depth;
    }
    out.depth_ms = MsSince(t_depth);

    const auto t_color = std::chrono::steady_clock::now();
    if (options_.fill_color && any_unknown) {
        cv::Mat1f gc = out.weights;
        if (options_.method == DisocclusionMethod::kDepthAware) {
            // Cut forward differences across jumps of the filled depth (their term sits at the
            // left / upper pixel of the pair).
            gc = out.weights.clone();
            const float jump = options_.depth_jump_m;
            for (int v = 0; v < size.height; ++v) {
                const float* d = out.depth[v];
                const float* dn = out.depth[std::min(v + 1, size.height - 1)];
                float* g = gc[v];
                for (int u = 0; u < size.width; ++u) {
                    const float right = d[std::min(u + 1, size.width - 1)];
                    if (std::abs(right - d[u]) > jump || std::abs(dn[u] - d[u]) > jump) g[u] = w_low;
                }
            }
        }
        cv::Mat3f cf;
        color.convertTo(cf, CV_32FC3);
        if (options_.color_row_start) StartRowsFromTheBackground(known, out.depth, &cf);
        const TvInpaintResult r = color_tv_.Inpaint(cf, known, gc);
        cv::Mat3b filled;
        r.image.convertTo(filled, CV_8UC3);
        out.color = ColorImage(filled);
        if (!excluded.empty()) color.copyTo(out.color, excluded);
        out.color_iterations = r.iterations;
        out.converged = out.converged && r.converged;
    } else {
        out.color = color;
    }
    out.color_ms = MsSince(t_color);
    out.seconds = MsSince(t_start) / 1e3;
    return out;
}

}  // namespace vantage
