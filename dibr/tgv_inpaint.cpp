#include "dibr/tgv_inpaint.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <vector>

#include "dibr/internal/components.h"

namespace vantage {

void TgvInpaintOptions::Validate() const {
    VANTAGE_CHECK_ARG(std::isfinite(alpha1) && alpha1 > 0.f,
                      "TgvInpaintOptions::alpha1 = " << alpha1);
    VANTAGE_CHECK_ARG(std::isfinite(alpha0) && alpha0 > 0.f,
                      "TgvInpaintOptions::alpha0 = " << alpha0);
    VANTAGE_CHECK_ARG(ring_px >= 1 && ring_px <= 64, "TgvInpaintOptions::ring_px = " << ring_px);
    VANTAGE_CHECK_ARG(std::isfinite(tau) && tau > 0.f, "TgvInpaintOptions::tau = " << tau);
    VANTAGE_CHECK_ARG(std::isfinite(sigma) && sigma > 0.f, "TgvInpaintOptions::sigma = " << sigma);
    VANTAGE_CHECK_ARG(tau * sigma * 12.f < 1.f, "TgvInpaintOptions: tau * sigma * L^2 = "
                                                    << tau * sigma * 12.f
                                                    << " with L^2 = 12, need < 1 (unstable)");
    VANTAGE_CHECK_ARG(std::isfinite(step_scale) && step_scale >= 0.f,
                      "TgvInpaintOptions::step_scale = " << step_scale);
    VANTAGE_CHECK_ARG(max_iterations > 0, "TgvInpaintOptions::max_iterations = " << max_iterations);
    VANTAGE_CHECK_ARG(std::isfinite(change_tolerance) && change_tolerance >= 0.f,
                      "TgvInpaintOptions::change_tolerance = " << change_tolerance);
    VANTAGE_CHECK_ARG(check_every > 0, "TgvInpaintOptions::check_every = " << check_every);
    warm_start.Validate();
}

namespace {

// One domain on a dense box with a one-pixel frame. Index (y, x) of the box -> y * w + x.
struct TgvGrid {
    int x0 = 0, y0 = 0, w = 0, h = 0;  // box origin in the image (frame included) and size
    std::vector<float> u, ubar, w1, w2, w1bar, w2bar, p1, p2, q11, q22, q12, g, et1, et2;
    std::vector<std::uint8_t> var, dom, ex, ey, mx, my;  // masks (see Build)
    float scale = 1.f;

    // var: unknown pixel of the component; dom: pixel in the dilated domain; ex / ey: forward
    // differences that exist (neighbour inside the image); mx / my: backward differences of w
    // inside the domain.
    void Build(const cv::Mat1f& image,
               const cv::Mat1b& known,
               const cv::Mat1f& weights,
               const cv::Mat1f& warm,
               const cv::Mat1i& labels,
               int label,
               const cv::Rect& box) {
        const int W = image.cols, H = image.rows;
        x0 = box.x - 1;
        y0 = box.y - 1;
        w = box.width + 2;
        h = box.height + 2;
        const std::size_t n = static_cast<std::size_t>(w) * h;
        for (auto* v :
             {&u, &ubar, &w1, &w2, &w1bar, &w2bar, &p1, &p2, &q11, &q22, &q12, &g, &et1, &et2}) {
            v->assign(n, 0.f);
        }
        for (auto* v : {&var, &dom, &ex, &ey, &mx, &my}) v->assign(n, 0);
        float lo = INFINITY, hi = -INFINITY;
        for (int y = 0; y < h; ++y) {
            const int iy = y0 + y;
            if (iy < 0 || iy >= H) continue;
            for (int x = 0; x < w; ++x) {
                const int ix = x0 + x;
                if (ix < 0 || ix >= W) continue;
                const std::size_t i = static_cast<std::size_t>(y) * w + x;
                u[i] = warm(iy, ix);
                dom[i] = labels(iy, ix) == label;
                var[i] = dom[i] && !known(iy, ix);
                g[i] = weights.empty() ? 1.f : weights(iy, ix);
                ex[i] = ix + 1 < W && x + 1 < w;
                ey[i] = iy + 1 < H && y + 1 < h;
                if (dom[i] && known(iy, ix)) {
                    lo = std::min(lo, image(iy, ix));
                    hi = std::max(hi, image(iy, ix));
                }
            }
        }
        for (int y = 1; y < h; ++y) {
            for (int x = 1; x < w; ++x) {
                const std::size_t i = static_cast<std::size_t>(y) * w + x;
                mx[i] = dom[i] && dom[i - 1];
                my[i] = dom[i] && dom[i - w];
            }
        }
        scale = hi > lo ? 0.3f * (hi - lo) : 1.f;
        // w starts at the gradient of the warm start.
        for (std::size_t i = 0; i < n; ++i) {
            if (!dom[i]) continue;
            w1[i] = ex[i] ? u[i + 1] - u[i] : 0.f;
            w2[i] = ey[i] ? u[i + w] - u[i] : 0.f;
        }
        ubar = u;
        w1bar = w1;
        w2bar = w2;
    }

    // eps(w) at node i (backward differences, masked to the domain).
    void Eps(
        const float* a, const float* b, std::size_t i, float* e11, float* e22, float* e12) const {
        const float dx1 = mx[i] ? a[i] - a[i - 1] : 0.f, dy1 = my[i] ? a[i] - a[i - w] : 0.f;
        const float dx2 = mx[i] ? b[i] - b[i - 1] : 0.f, dy2 = my[i] ? b[i] - b[i - w] : 0.f;
        *e11 = dx1;
        *e22 = dy2;
        *e12 = 0.5f * (dy1 + dx2);
    }

    double Energy(float alpha1, float alpha0) const {
        double e = 0;
        for (int y = 0; y < h; ++y) {
            for (int x = 0; x < w; ++x) {
                const std::size_t i = static_cast<std::size_t>(y) * w + x;
                if (!dom[i]) continue;
                const double gx = (ex[i] ? u[i + 1] - u[i] : 0.f) - w1[i];
                const double gy = (ey[i] ? u[i + w] - u[i] : 0.f) - w2[i];
                float e11, e22, e12;
                Eps(w1.data(), w2.data(), i, &e11, &e22, &e12);
                e += alpha1 * g[i] * std::sqrt(gx * gx + gy * gy) +
                     alpha0 * std::sqrt(double(e11) * e11 + double(e22) * e22 + 2.0 * e12 * e12);
            }
        }
        return e;
    }

    // One Chambolle-Pock iteration; returns max |u_new - u|.
    float Iterate(float alpha1, float alpha0, float tau, float sigma) {
        const std::size_t n = u.size();
        // Dual: p <- proj_{alpha1 g}(p + sigma (grad ubar - wbar)), q <- proj_{alpha0}(q +
        // sigma eps(wbar)).
        for (std::size_t i = 0; i < n; ++i) {
            if (!dom[i]) continue;
            const float gx = (ex[i] ? ubar[i + 1] - ubar[i] : 0.f) - w1bar[i];
            const float gy = (ey[i] ? ubar[i + w] - ubar[i] : 0.f) - w2bar[i];
            float a = p1[i] + sigma * gx, b = p2[i] + sigma * gy;
            const float r = alpha1 * g[i];
            const float s = r / std::max(std::max(r, std::sqrt(a * a + b * b)), 1e-30f);
            p1[i] = a * s;
            p2[i] = b * s;
            float e11, e22, e12;
            Eps(w1bar.data(), w2bar.data(), i, &e11, &e22, &e12);
            const float c11 = q11[i] + sigma * e11, c22 = q22[i] + sigma * e22,
                        c12 = q12[i] + sigma * e12;
            const float nq = std::sqrt(c11 * c11 + c22 * c22 + 2.f * c12 * c12);
            const float t = alpha0 / std::max(alpha0, nq);
            q11[i] = c11 * t;
            q22[i] = c22 * t;
            q12[i] = c12 * t;
        }
        // eps^T q by scatter: the exact transpose of Eps under <e, q> = e11 q11 + e22 q22 +
        // 2 e12 q12.
        std::fill(et1.begin(), et1.end(), 0.f);
        std::fill(et2.begin(), et2.end(), 0.f);
        for (std::size_t i = 0; i < n; ++i) {
            if (mx[i]) {
                et1[i] += q11[i];
                et1[i - 1] -= q11[i];
                et2[i] += q12[i];
                et2[i - 1] -= q12[i];
            }
            if (my[i]) {
                et2[i] += q22[i];
                et2[i - w] -= q22[i];
                et1[i] += q12[i];
                et1[i - w] -= q12[i];
            }
        }
        // Primal: u <- u + tau div p (variables), w <- w + tau (p - eps^T q) (domain).
        float change = 0.f;
        for (std::size_t i = 0; i < n; ++i) {
            if (var[i]) {
                const float pxl = (i >= 1 && ex[i - 1]) ? p1[i - 1] : 0.f;
                const float pyu = (i >= static_cast<std::size_t>(w) && ey[i - w]) ? p2[i - w] : 0.f;
                const float div = (ex[i] ? p1[i] : 0.f) - pxl + (ey[i] ? p2[i] : 0.f) - pyu;
                const float v = u[i] + tau * div;
                change = std::max(change, std::abs(v - u[i]));
                ubar[i] = 2.f * v - u[i];
                u[i] = v;
            }
            if (dom[i]) {
                const float a = w1[i] + tau * (p1[i] - et1[i]);
                const float b = w2[i] + tau * (p2[i] - et2[i]);
                w1bar[i] = 2.f * a - w1[i];
                w2bar[i] = 2.f * b - w2[i];
                w1[i] = a;
                w2[i] = b;
            }
        }
        return change;
    }
};

}  // namespace

TgvInpainter::TgvInpainter(const TgvInpaintOptions& options)
    : options_(options), warm_((options.Validate(), options.warm_start)) {}

TgvInpaintResult TgvInpainter::Inpaint(const cv::Mat1f& image,
                                       const cv::Mat1b& known,
                                       const cv::Mat1f& weights) {
    const auto t0 = std::chrono::steady_clock::now();
    const TgvInpaintOptions& o = options_;
    // Validates the inputs and gives the warm start.
    const TvInpaintResult tv = warm_.Inpaint(image, known, weights);
    TgvInpaintResult res;
    res.image = tv.image.clone();
    res.hole_pixels = tv.hole_pixels;
    res.unfilled_pixels = tv.unfilled_pixels;
    res.converged = true;
    if (tv.hole_pixels == 0 || tv.unfilled_pixels > 0) {
        res.converged = tv.unfilled_pixels == 0;
        res.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        return res;
    }
    dibr_internal::Components comps;
    dibr_internal::FindComponents(known, o.ring_px, &comps);
    const int ncomp = static_cast<int>(comps.boxes.size());
    std::vector<double> energy(ncomp, 0.0);
    std::vector<int> iterations(ncomp, 0);
    std::vector<std::uint8_t> converged(ncomp, 0);
    const cv::Mat1f warm = tv.image;
    cv::Mat1f& out = reinterpret_cast<cv::Mat1f&>(res.image);
    tbb::parallel_for(tbb::blocked_range<int>(0, ncomp, 1), [&](const tbb::blocked_range<int>& r) {
        TgvGrid grid;
        for (int j = r.begin(); j != r.end(); ++j) {
            const int c = comps.order[j];
            grid.Build(image, known, weights, warm, comps.labels, c + 1, comps.boxes[c]);
            const float s = o.step_scale > 0.f ? o.step_scale : grid.scale;
            const float tau = o.tau * s, sigma = o.sigma / s;
            for (int it = 1; it <= o.max_iterations; ++it) {
                const float change = grid.Iterate(o.alpha1, o.alpha0, tau, sigma);
                iterations[c] = it;
                if (it % o.check_every == 0 && change < o.change_tolerance * s) {
                    converged[c] = 1;
                    break;
                }
            }
            energy[c] = grid.Energy(o.alpha1, o.alpha0);
            for (int y = 0; y < grid.h; ++y) {
                for (int x = 0; x < grid.w; ++x) {
                    const std::size_t i = static_cast<std::size_t>(y) * grid.w + x;
                    if (grid.var[i]) out(grid.y0 + y, grid.x0 + x) = grid.u[i];
                }
            }
        }
    });
    res.components = ncomp;
    for (int c = 0; c < ncomp; ++c) {
        res.energy += energy[c];
        res.iterations = std::max(res.iterations, iterations[c]);
        res.converged = res.converged && converged[c];
        res.domain_pixels += comps.areas[c];
    }
    res.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return res;
}

TgvInpaintResult TgvInpainter::RestoreDepth(const DepthImage& depth_m, const cv::Mat1f& weights) {
    VANTAGE_CHECK_ARG(!depth_m.empty(), "TgvInpainter::RestoreDepth: empty depth image");
    for (int y = 0; y < depth_m.rows; ++y) {
        for (int x = 0; x < depth_m.cols; ++x) {
            VANTAGE_CHECK_ARG(std::isfinite(depth_m(y, x)),
                              "TgvInpainter::RestoreDepth: depth at (u="
                                  << x << ", v=" << y << ") is " << depth_m(y, x)
                                  << "; NaN and inf are never stored (0 = invalid)");
        }
    }
    cv::Mat1b known = depth_m > 0.f;
    return Inpaint(depth_m, known, weights);
}

}  // namespace vantage
