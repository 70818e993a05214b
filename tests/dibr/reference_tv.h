#pragma once
// Slow full-image reference solver for TvInpainter (STYLE 7: a scalar oracle): the textbook
// Chambolle-Pock iteration (Alg. 1, theta = 1, constant steps) over every pixel of the image
// with at<>() access, no narrow band, no components, no warm start. Shares no code with dibr/.
#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

namespace vantage::testing {

struct ReferenceTvProblem {
    std::vector<cv::Mat1f> f;  // channels
    cv::Mat1b known;           // nonzero = known
    cv::Mat1f g;               // weights, or empty
    cv::Mat2f g2;              // directional weights (g_x, g_y), or empty (1 channel, no
                               // data term: ReferenceDirectionalTvSolve)
    float alpha = 0.f;         // Huber
    float lambda = 0.f;        // data weight on the known pixels within ring of a hole
    int ring = 2;
};

// Forward-difference gradient with Neumann boundary (0 in the last column / row).
inline void ReferenceGradient(const cv::Mat1f& u, cv::Mat1f* gx, cv::Mat1f* gy) {
    *gx = cv::Mat1f::zeros(u.size());
    *gy = cv::Mat1f::zeros(u.size());
    for (int y = 0; y < u.rows; ++y) {
        for (int x = 0; x < u.cols; ++x) {
            if (x + 1 < u.cols) gx->at<float>(y, x) = u.at<float>(y, x + 1) - u.at<float>(y, x);
            if (y + 1 < u.rows) gy->at<float>(y, x) = u.at<float>(y + 1, x) - u.at<float>(y, x);
        }
    }
}

// Backward-difference divergence, the negative adjoint of ReferenceGradient.
inline cv::Mat1f ReferenceDivergence(const cv::Mat1f& px, const cv::Mat1f& py) {
    cv::Mat1f d = cv::Mat1f::zeros(px.size());
    const int W = px.cols, H = px.rows;
    for (int y = 0; y < H; ++y) {
        for (int x = 0; x < W; ++x) {
            float v = 0;
            if (x + 1 < W) v += px.at<float>(y, x);
            if (x > 0) v -= px.at<float>(y, x - 1);
            if (y + 1 < H) v += py.at<float>(y, x);
            if (y > 0) v -= py.at<float>(y - 1, x);
            d.at<float>(y, x) = v;
        }
    }
    return d;
}

// Solves to a fixed iteration count; returns the channels of u.
inline std::vector<cv::Mat1f> ReferenceTvSolve(const ReferenceTvProblem& pr,
                                               int iterations,
                                               float tau,
                                               float sigma) {
    const int C = static_cast<int>(pr.f.size());
    const int W = pr.known.cols, H = pr.known.rows;
    cv::Mat1b hole = pr.known == 0;
    cv::Mat1b vars = hole.clone();
    if (pr.lambda > 0) {
        cv::dilate(
            hole, vars,
            cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * pr.ring + 1, 2 * pr.ring + 1)));
    }
    std::vector<cv::Mat1f> u(C), ubar(C), px(C), py(C);
    for (int c = 0; c < C; ++c) {
        double mean = cv::mean(pr.f[c], pr.known)[0];
        u[c] = pr.f[c].clone();
        u[c].setTo(mean, hole);
        ubar[c] = u[c].clone();
        px[c] = cv::Mat1f::zeros(H, W);
        py[c] = cv::Mat1f::zeros(H, W);
    }
    for (int it = 0; it < iterations; ++it) {
        std::vector<cv::Mat1f> gx(C), gy(C);
        for (int c = 0; c < C; ++c) ReferenceGradient(ubar[c], &gx[c], &gy[c]);
        for (int y = 0; y < H; ++y) {
            for (int x = 0; x < W; ++x) {
                const double gw = pr.g.empty() ? 1.0 : pr.g.at<float>(y, x);
                double n2 = 0;
                std::vector<double> a(C), b(C);
                for (int c = 0; c < C; ++c) {
                    const double shrink = gw > 0 ? gw / (gw + sigma * pr.alpha) : 0.0;
                    a[c] = (px[c].at<float>(y, x) + sigma * gx[c].at<float>(y, x)) * shrink;
                    b[c] = (py[c].at<float>(y, x) + sigma * gy[c].at<float>(y, x)) * shrink;
                    n2 += a[c] * a[c] + b[c] * b[c];
                }
                const double n = std::sqrt(n2);
                const double s = n > gw ? gw / n : 1.0;
                for (int c = 0; c < C; ++c) {
                    px[c].at<float>(y, x) = static_cast<float>(a[c] * s);
                    py[c].at<float>(y, x) = static_cast<float>(b[c] * s);
                }
            }
        }
        for (int c = 0; c < C; ++c) {
            const cv::Mat1f div = ReferenceDivergence(px[c], py[c]);
            for (int y = 0; y < H; ++y) {
                for (int x = 0; x < W; ++x) {
                    if (!vars(y, x)) continue;
                    const float old = u[c].at<float>(y, x);
                    float v = old + tau * div.at<float>(y, x);
                    if (pr.known(y, x) && pr.lambda > 0) {
                        v = (v + tau * pr.lambda * pr.f[c].at<float>(y, x)) / (1 + tau * pr.lambda);
                    }
                    u[c].at<float>(y, x) = v;
                    ubar[c].at<float>(y, x) = 2 * v - old;
                }
            }
        }
    }
    return u;
}

// The directional model's textbook iteration in the q form (one channel, hard constraint):
// K u = (g_x d_x u, g_y d_y u), min_u sum h_beta(|K u|) with beta = max(g_x, g_y) alpha, i.e.
// q <- proj_{|q| <= 1}((q + sigma K ubar) / (1 + sigma beta)), u <- u - tau K^T q on the holes.
// |K| <= sqrt(8) for weights in [0, 1]: tau sigma 8 < 1 suffices. Independent of the solver's
// p = g q form and its ellipse.
inline cv::Mat1f ReferenceDirectionalTvSolve(const ReferenceTvProblem& pr,
                                             int iterations,
                                             float tau,
                                             float sigma) {
    const int W = pr.known.cols, H = pr.known.rows;
    const cv::Mat1f& f = pr.f[0];
    cv::Mat1f u = f.clone();
    u.setTo(cv::mean(f, pr.known)[0], pr.known == 0);
    cv::Mat1f ubar = u.clone();
    cv::Mat1f qx = cv::Mat1f::zeros(H, W), qy = cv::Mat1f::zeros(H, W);
    const auto gx = [&](int y, int x) { return pr.g2(y, x)[0]; };
    const auto gy = [&](int y, int x) { return pr.g2(y, x)[1]; };
    for (int it = 0; it < iterations; ++it) {
        cv::Mat1f dx, dy;
        ReferenceGradient(ubar, &dx, &dy);
        for (int y = 0; y < H; ++y) {
            for (int x = 0; x < W; ++x) {
                const double beta = std::max(gx(y, x), gy(y, x)) * pr.alpha;
                double a = (qx(y, x) + sigma * gx(y, x) * dx(y, x)) / (1 + sigma * beta);
                double b = (qy(y, x) + sigma * gy(y, x) * dy(y, x)) / (1 + sigma * beta);
                const double n = std::sqrt(a * a + b * b);
                if (n > 1) {
                    a /= n;
                    b /= n;
                }
                qx(y, x) = static_cast<float>(a);
                qy(y, x) = static_cast<float>(b);
            }
        }
        cv::Mat1f px(H, W), py(H, W);  // K^T q = -div(g_x q_x, g_y q_y)
        for (int y = 0; y < H; ++y) {
            for (int x = 0; x < W; ++x) {
                px(y, x) = gx(y, x) * qx(y, x);
                py(y, x) = gy(y, x) * qy(y, x);
            }
        }
        const cv::Mat1f div = ReferenceDivergence(px, py);
        for (int y = 0; y < H; ++y) {
            for (int x = 0; x < W; ++x) {
                if (pr.known(y, x)) continue;
                const float old = u(y, x);
                const float v = old + tau * div(y, x);
                u(y, x) = v;
                ubar(y, x) = 2 * v - old;
            }
        }
    }
    return u;
}

}  // namespace vantage::testing
