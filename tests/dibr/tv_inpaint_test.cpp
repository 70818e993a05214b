#include "dibr/tv_inpaint.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <random>
#include <set>

#include "dibr/edge_weights.h"
#include "dibr/internal/band.h"
#include "dibr/internal/components.h"
#include "tests/dibr/reference_tv.h"

namespace vantage {
namespace {

// Random smooth-ish image with a few steps, and a random hole mask of ~frac.
cv::Mat1f RandomImage(int w, int h, std::mt19937* rng, float scale = 1.f) {
    std::uniform_real_distribution<float> u(0.f, 1.f);
    cv::Mat1f f(h, w);
    const float a = u(*rng), b = u(*rng), c = u(*rng);
    for (int y = 0; y < h; ++y) {
        for (int x = 0; x < w; ++x) {
            f(y, x) = scale * (a * x / w + b * y / h + (x > w / 2 ? c : 0.f) + 0.05f * u(*rng));
        }
    }
    return f;
}

cv::Mat1b RandomHoles(int w, int h, std::mt19937* rng, int blobs = 4) {
    std::uniform_int_distribution<int> px(0, w - 1), py(0, h - 1), r(1, 4);
    cv::Mat1b hole = cv::Mat1b::zeros(h, w);
    for (int k = 0; k < blobs; ++k) cv::circle(hole, {px(*rng), py(*rng)}, r(*rng), 255, -1);
    for (int k = 0; k < 3; ++k) hole(py(*rng), px(*rng)) = 255;  // single pixels
    return hole;
}

TvInpaintOptions Tight(float alpha = 0.f) {
    TvInpaintOptions o;
    o.huber_alpha = alpha;
    o.max_iterations = 20000;
    o.gap_tolerance = 1e-7f;
    return o;
}

double MaxAbsDiff(const cv::Mat& a, const cv::Mat& b) { return cv::norm(a, b, cv::NORM_INF); }

// One band holding every component of (f, known), unit TV steps (scalar test problems).
dibr_internal::Band MakeBand(const cv::Mat1f& f,
                             const cv::Mat1b& known,
                             dibr_internal::Components* comps) {
    dibr_internal::FindComponents(known, 0, comps);
    dibr_internal::BandInputs in;
    in.image = &f;
    in.known = &known;
    in.components = comps;
    dibr_internal::Band band;
    float constant[4];
    for (std::size_t c = 0; c < comps->boxes.size(); ++c) {
        dibr_internal::AppendComponent(in, static_cast<int>(c) + 1, comps->boxes[c], true, &band,
                                       constant);
    }
    dibr_internal::Finalize(0.f, 0.3f, 0.35f, 0.35f, 0.f, 0.f, &band);
    return band;
}

TEST(TvOperators, ReferenceGradientAndDivergenceAreAdjoint) {
    std::mt19937 rng(1);
    std::normal_distribution<float> n;
    for (int trial = 0; trial < 5; ++trial) {
        cv::Mat1f u(17, 23), px(17, 23), py(17, 23);
        for (auto* m : {&u, &px, &py}) {
            for (float& v : *m) v = n(rng);
        }
        cv::Mat1f gx, gy;
        testing::ReferenceGradient(u, &gx, &gy);
        px.col(22) = 0.f;  // no x difference leaves the image
        py.row(16) = 0.f;
        const double lhs = gx.dot(px) + gy.dot(py);
        const double rhs = -u.dot(testing::ReferenceDivergence(px, py));
        EXPECT_NEAR(lhs, rhs, 1e-4 * (std::abs(lhs) + 1));
    }
}

TEST(TvOperators, BandGradientAndDivergenceAreAdjoint) {
    std::mt19937 rng(2);
    std::normal_distribution<float> n;
    for (int trial = 0; trial < 5; ++trial) {
        const cv::Mat1f f = RandomImage(40, 30, &rng);
        cv::Mat1b hole = RandomHoles(40, 30, &rng, 6);
        hole(0, 0) = hole(29, 39) = hole(15, 0) = hole(0, 20) = 255;  // image borders
        const cv::Mat1b known = hole == 0;
        dibr_internal::Components comps;
        const dibr_internal::Band band = MakeBand(f, known, &comps);
        const int s = band.size;
        std::vector<float> u(s, 0.f), px(s, 0.f), py(s, 0.f), gx(s), gy(s), div(s);
        for (int i = 0; i < s; ++i) {
            if (band.var[i]) u[i] = n(rng);  // A acts on the variables only
        }
        for (const auto& sp : band.dual) {
            for (int i = sp.i0; i < sp.i1; ++i) {
                if (band.edge[i] & 1) px[i] = n(rng);
                if (band.edge[i] & 2) py[i] = n(rng);
            }
        }
        dibr_internal::BandGradient(band, u.data(), gx.data(), gy.data());
        dibr_internal::BandDivergence(band, px.data(), py.data(), div.data());
        double lhs = 0, rhs = 0;
        for (int i = 0; i < s; ++i) {
            lhs += double(gx[i]) * px[i] + double(gy[i]) * py[i];
            if (band.var[i]) rhs -= double(u[i]) * div[i];
        }
        EXPECT_NEAR(lhs, rhs, 1e-4 * (std::abs(lhs) + 1));
    }
}

// Spans are rounded up to whole vectors over inactive nodes, fixed pixels and each row's slack:
// every read of a kernel (u at i + 1 and i + down, p at i - 1 and i + up) must stay inside the
// band's storage (channel c of a planar array starts at c * size), and the rounded-up elements
// must be ones the steps leave alone.
TEST(TvOperators, RoundedSpansReadInsideTheStorageAndTouchNothingElse) {
    std::mt19937 rng(12);
    for (int trial = 0; trial < 20; ++trial) {
        const int w = 9 + trial * 3, h = 7 + trial * 2;
        const cv::Mat1f f = RandomImage(w, h, &rng);
        cv::Mat1b hole = RandomHoles(w, h, &rng, 2 + trial % 7);
        hole.col(w - 1).rowRange(0, h / 2) = 255;  // the right and bottom borders
        hole.row(h - 1).colRange(w / 3, w) = 255;
        const cv::Mat1b known = hole == 0;
        dibr_internal::Components comps;
        const dibr_internal::Band band = MakeBand(f, known, &comps);
        const std::int64_t n = band.size;
        for (const auto& sp : band.dual) {
            ASSERT_EQ((sp.i1 - sp.i0) % dibr_internal::kLanes, 0);
            for (int i = sp.i0; i < sp.i1; ++i) {
                ASSERT_GE(i, 0);
                ASSERT_LT(i + 1, n) << "u at i + 1 (trial " << trial << ")";
                ASSERT_GE(i + sp.down, 0);
                ASSERT_LT(i + sp.down, n) << "u at i + down (trial " << trial << ")";
            }
        }
        std::vector<int> visits(band.size, 0);
        for (const auto& sp : band.primal) {
            ASSERT_EQ((sp.i1 - sp.i0) % dibr_internal::kLanes, 0);
            for (int i = sp.i0; i < sp.i1; ++i) {
                ASSERT_GE(i - 1, 0);
                ASSERT_LT(i, n);
                ASSERT_GE(i + sp.up, 0);
                ASSERT_LT(i + sp.up, n) << "p at i + up (trial " << trial << ")";
                ++visits[i];
                if (!band.var[i]) {
                    EXPECT_EQ(band.tau[i], 0.f) << "trial " << trial;
                }
            }
        }
        for (std::int64_t i = 0; i < n; ++i) {
            ASSERT_LE(visits[i], 1) << "a pixel in two primal spans (trial " << trial << ")";
            if (band.var[i]) {
                EXPECT_EQ(visits[i], 1) << "a variable left out (trial " << trial << ")";
            }
        }
        // Nodes visited by two dual spans would take two steps in one iteration.
        std::vector<int> nodes(band.size, 0);
        for (const auto& sp : band.dual) {
            for (int i = sp.i0; i < sp.i1; ++i) ASSERT_EQ(++nodes[i], 1) << "trial " << trial;
        }
        for (std::int64_t i = 0; i < n; ++i) {
            if (band.radius[i] > 0.f) {
                EXPECT_EQ(nodes[i], 1) << "an active node left out (trial " << trial << ")";
            }
        }
    }
}

// The set-up against its definitions, pixel by pixel: for blobs, dropout lines, image borders
// and a data ring, 1 and 3 channels, weights with exact zeros. Each component's box is the
// range of the known values among its variables' 8 neighbours; every pixel a step reads is
// stored once in its component's rows; a stored pixel holds its known value, its variable
// flag, its edge bits, and g where it is a node (g > 0 and itself, its right or its lower
// neighbour a variable), else 0; the warm start lies in the box.
TEST(TvOperators, TheBandsBoxValuesAndRadiiMatchTheirDefinitions) {
    std::mt19937 rng(41);
    for (int trial = 0; trial < 24; ++trial) {
        SCOPED_TRACE(trial);
        const int C = trial % 3 == 2 ? 3 : 1;
        const int ring = trial % 4 == 3 ? 2 : 0;
        const int w = 12 + 5 * (trial % 7), h = 9 + 4 * (trial % 5);
        cv::Mat image(h, w, CV_32FC(C));
        std::uniform_real_distribution<float> u(0.5f, 4.f);
        for (int y = 0; y < h; ++y) {
            for (int x = 0; x < w * C; ++x) image.ptr<float>(y)[x] = u(rng);
        }
        cv::Mat1b hole = RandomHoles(w, h, &rng, 1 + trial % 4);
        std::uniform_int_distribution<int> px(0, w - 1), py(0, h - 1);
        for (int k = 0; k < 2; ++k) {  // dropout lines, some reaching a border
            cv::line(hole, {px(rng), py(rng)}, {px(rng), py(rng)}, 255);
        }
        if (trial % 2) hole.col(0).rowRange(h / 3, h).setTo(255);
        if (trial % 5 == 1) hole.row(h - 1).setTo(255);
        const cv::Mat1b known = hole == 0;
        cv::Mat1f g(h, w);
        for (float& v : g) v = u(rng) / 4.f;
        for (int k = 0; k < 6; ++k) g(py(rng), px(rng)) = 0.f;

        dibr_internal::Components comps;
        dibr_internal::FindComponents(known, ring, &comps);
        dibr_internal::BandInputs in;
        in.image = &image;
        in.known = &known;
        in.weights = &g;
        in.components = &comps;
        in.channels = C;
        in.data_term = ring > 0;
        dibr_internal::Band band;
        std::vector<int> appended;  // component index of each band component
        for (std::size_t c = 0; c < comps.boxes.size(); ++c) {
            float constant[4];
            if (dibr_internal::AppendComponent(in, static_cast<int>(c) + 1, comps.boxes[c], true,
                                               &band, constant)) {
                appended.push_back(static_cast<int>(c));
            }
        }
        ASSERT_EQ(appended.size(), band.components.size());
        const cv::Mat1i& lab = comps.labels;
        const auto is_var = [&](int y, int x, int label) {
            return y >= 0 && y < h && x >= 0 && x < w && lab(y, x) == label;
        };
        for (std::size_t k = 0; k < band.components.size(); ++k) {
            const dibr_internal::BandComponent& comp = band.components[k];
            const int label = appended[k] + 1;
            ASSERT_EQ(comp.label, label);
            // The box, by brute force over the image.
            float lo[3], hi[3];
            std::fill(lo, lo + 3, std::numeric_limits<float>::infinity());
            std::fill(hi, hi + 3, -std::numeric_limits<float>::infinity());
            for (int y = 0; y < h; ++y) {
                for (int x = 0; x < w; ++x) {
                    if (!known(y, x)) continue;
                    bool near = false;
                    for (int dy = -1; dy <= 1; ++dy) {
                        for (int dx = -1; dx <= 1; ++dx) near |= is_var(y + dy, x + dx, label);
                    }
                    if (!near) continue;
                    for (int c = 0; c < C; ++c) {
                        lo[c] = std::min(lo[c], image.ptr<float>(y)[x * C + c]);
                        hi[c] = std::max(hi[c], image.ptr<float>(y)[x * C + c]);
                    }
                }
            }
            for (int c = 0; c < C; ++c) {
                EXPECT_EQ(comp.lo[c], lo[c]) << "component " << label << " channel " << c;
                EXPECT_EQ(comp.hi[c], hi[c]) << "component " << label << " channel " << c;
            }
            // Stored pixels: where each lies, once, and what it holds.
            cv::Mat1i index(h, w, -1);
            for (int r = comp.row_begin; r < comp.row_end; ++r) {
                const dibr_internal::SpanRow& row = band.rows[r];
                for (int p = row.piece_begin; p < row.piece_end; ++p) {
                    const dibr_internal::RowPiece& pc = band.pieces[p];
                    for (int x = std::max(pc.x0, 0); x < std::min(pc.x1, w); ++x) {
                        if (row.y < 0 || row.y >= h) continue;
                        ASSERT_EQ(index(row.y, x), -1) << "stored twice";
                        const int i = pc.base + x;
                        index(row.y, x) = i;
                        const std::size_t si = static_cast<std::size_t>(i);
                        const bool v = lab(row.y, x) == label;
                        EXPECT_EQ(band.var[si] != 0, v);
                        const int edge = (x + 1 < w ? 1 : 0) | (row.y + 1 < h ? 2 : 0);
                        EXPECT_EQ(band.edge[si], edge);
                        const bool node =
                            v || is_var(row.y, x + 1, label) || is_var(row.y + 1, x, label);
                        EXPECT_EQ(band.radius[si], node ? g(row.y, x) : 0.f)
                            << "(" << x << ", " << row.y << ")";
                        for (int c = 0; c < C; ++c) {
                            const float t = band.tmp[si * C + c];
                            if (known(row.y, x)) {
                                EXPECT_EQ(band.f[si * C + c], image.ptr<float>(row.y)[x * C + c]);
                                EXPECT_EQ(t, image.ptr<float>(row.y)[x * C + c]);
                            } else if (v) {
                                EXPECT_GE(t, comp.lo[c]);  // the warm start, in the box
                                EXPECT_LE(t, comp.hi[c]);
                            }
                        }
                    }
                }
            }
            // Every pixel a variable's steps read: itself and its 4 neighbours in the image.
            for (int y = 0; y < h; ++y) {
                for (int x = 0; x < w; ++x) {
                    if (lab(y, x) != label) continue;
                    EXPECT_GE(index(y, x), 0);
                    EXPECT_TRUE(x == 0 || index(y, x - 1) >= 0) << "(" << x << ", " << y << ")";
                    EXPECT_TRUE(x + 1 == w || index(y, x + 1) >= 0) << "(" << x << ", " << y << ")";
                    EXPECT_TRUE(y == 0 || index(y - 1, x) >= 0) << "(" << x << ", " << y << ")";
                    EXPECT_TRUE(y + 1 == h || index(y + 1, x) >= 0) << "(" << x << ", " << y << ")";
                }
            }
        }
    }
}

TEST(TvInpaint, ImageWithoutHolesIsReturnedAsIs) {
    std::mt19937 rng(3);
    const cv::Mat1f f = RandomImage(32, 24, &rng);
    TvInpainter tv;
    const TvInpaintResult r = tv.Inpaint(f, cv::Mat1b(24, 32, 255));
    EXPECT_EQ(r.components, 0);
    EXPECT_EQ(r.iterations, 0);
    EXPECT_TRUE(r.converged);
    EXPECT_EQ(MaxAbsDiff(r.image, f), 0.0);
}

TEST(TvInpaint, ConstantImageUnchangedExactly) {
    cv::Mat1f f(30, 40, 2.5f);
    std::mt19937 rng(4);
    const cv::Mat1b hole = RandomHoles(40, 30, &rng, 5);
    cv::Mat1f in = f.clone();
    in.setTo(0.f, hole);
    for (float alpha : {0.f, 0.05f}) {
        TvInpainter tv(Tight(alpha));
        const TvInpaintResult r = tv.Inpaint(in, hole == 0);
        EXPECT_EQ(MaxAbsDiff(r.image, f), 0.0);
        EXPECT_EQ(r.energy, 0.0);
        EXPECT_TRUE(r.converged);
        EXPECT_EQ(r.exact_components, r.components);  // constant boundaries need no iteration
    }
}

TEST(TvInpaint, KnownPixelsUnchangedBitForBit) {
    std::mt19937 rng(5);
    const cv::Mat1f f = RandomImage(48, 36, &rng);
    const cv::Mat1b hole = RandomHoles(48, 36, &rng, 8);
    TvInpainter tv(Tight(0.02f));
    const TvInpaintResult r = tv.Inpaint(f, hole == 0);
    const cv::Mat1f out = r.image;
    for (int y = 0; y < f.rows; ++y) {
        for (int x = 0; x < f.cols; ++x) {
            if (!hole(y, x)) {
                ASSERT_EQ(out(y, x), f(y, x)) << x << "," << y;
            }
        }
    }
}

TEST(TvInpaint, AddingAConstantAddsIt) {
    std::mt19937 rng(6);
    const cv::Mat1f f = RandomImage(40, 30, &rng);
    const cv::Mat1b hole = RandomHoles(40, 30, &rng, 6);
    TvInpaintOptions o = Tight(0.02f);
    TvInpainter tv(o);
    const cv::Mat1f a = tv.Inpaint(f, hole == 0).image;
    const cv::Mat1f f2 = f + 3.f;
    const cv::Mat1f b = tv.Inpaint(f2, hole == 0).image;
    EXPECT_LT(MaxAbsDiff(b - 3.f, a), 1e-4);
}

// The band solver with both step rules against the full-image oracle on a random problem: one
// weight per pixel (ReferenceTvSolve) or per direction (ReferenceDirectionalTvSolve).
void ExpectBandEqualsOracle(unsigned seed, bool directional) {
    std::mt19937 rng(seed);
    const cv::Mat1f f = RandomImage(28, 20, &rng);
    const cv::Mat1b hole = RandomHoles(28, 20, &rng, 3);
    std::uniform_real_distribution<float> ug(0.2f, 1.f);
    testing::ReferenceTvProblem pr;
    pr.f = {f};
    pr.known = hole == 0;
    pr.alpha = 0.05f;
    cv::Mat g;
    cv::Mat1f ref;
    if (directional) {
        pr.g2.create(f.size());
        for (cv::Vec2f& v : pr.g2) v = cv::Vec2f(ug(rng), ug(rng));
        g = pr.g2;
        ref = testing::ReferenceDirectionalTvSolve(pr, 30000, 0.35f, 0.35f);
    } else {
        pr.g.create(f.size());
        for (float& v : pr.g) v = ug(rng);
        g = pr.g;
        ref = testing::ReferenceTvSolve(pr, 30000, 0.35f, 0.35f)[0];
    }
    for (TvStepRule rule : {TvStepRule::kPreconditioned, TvStepRule::kScalar}) {
        TvInpaintOptions o = Tight(pr.alpha);
        o.step_rule = rule;
        o.gap_tolerance = 3e-5f;  // float iterates level off at ~1e-5 with these weights
        o.max_iterations = 50000;
        TvInpainter tv(o);
        const TvInpaintResult r = tv.Inpaint(f, pr.known, g);
        EXPECT_TRUE(r.converged) << "relative gap " << r.relative_gap << " after " << r.iterations;
        EXPECT_GT(r.exact_components, 0);  // the one-pixel holes
        EXPECT_LT(MaxAbsDiff(r.image, ref), 1e-4) << "seed " << seed << " " << ToString(rule);
    }
}

TEST(TvInpaint, NarrowBandEqualsFullImageOracle) {
    for (unsigned seed = 100; seed < 103; ++seed) ExpectBandEqualsOracle(seed, false);
}

// A ring's rows through its inside are stored as two pieces (the inside is wider than
// kMergeGap), it iterates only its variables and the nodes that touch them (spans merged over
// at most kMergeGap others and rounded up to whole vectors), and it equals the oracle (the
// inside is known, with values far outside the ring's box, and must never be touched).
TEST(TvInpaint, RingIteratesOnlyItsBandAndEqualsFullImageOracle) {
    std::mt19937 rng(7);
    cv::Mat1f f = RandomImage(40, 36, &rng);
    cv::circle(f, {20, 18}, 6, 50.f, -1);  // the inside: far outside the ring's boundary box
    cv::Mat1b hole = cv::Mat1b::zeros(f.size());
    cv::circle(hole, {20, 18}, 12, 255, 2);
    const cv::Mat1b known = hole == 0;
    dibr_internal::Components comps;
    const dibr_internal::Band band = MakeBand(f, known, &comps);
    ASSERT_EQ(comps.boxes.size(), 1u);
    ASSERT_EQ(band.components.size(), 1u);  // not a constant boundary
    std::int64_t primal = 0, dual = 0, covered = 0;
    std::vector<int> visits(band.size, 0);
    for (const auto& sp : band.primal) {
        EXPECT_TRUE(band.var[sp.i0]) << "a span starts on a variable";
        int fixed_run = 0;
        for (int i = sp.i0; i < sp.i1; ++i) {
            ++visits[i];
            if (band.var[i]) {
                ++covered;
                fixed_run = 0;
                continue;
            }
            // A fixed pixel inside a span has no step: the primal update passes it by.
            EXPECT_EQ(band.tau[i], 0.f) << "fixed pixel " << i;
            EXPECT_LE(++fixed_run, dibr_internal::kMergeGap) << "at " << i;
        }
        EXPECT_EQ((sp.i1 - sp.i0) % dibr_internal::kLanes, 0) << "whole vectors";
        primal += sp.i1 - sp.i0;
    }
    EXPECT_EQ(covered, comps.areas[0]);  // every variable once
    EXPECT_EQ(*std::max_element(visits.begin(), visits.end()), 1);
    for (const auto& sp : band.dual) {
        for (int i = sp.i0; i < sp.i1; ++i) {
            if (band.radius[i] == 0.f) continue;
            ++dual;
        }
        EXPECT_GT(band.radius[sp.i0], 0.f) << "a span starts on an active node";
    }
    // The iterated pixels are a small multiple of the ring's, far fewer than the rows hold.
    EXPECT_LT(primal, 3 * comps.areas[0]);
    EXPECT_LT(dual, 3 * comps.areas[0]) << "stored " << band.size;
    // The storage holds the ring and its neighbours, not the inside: the middle row has two
    // pieces, far apart, and every variable is stored once.
    const auto& mid = band.rows[static_cast<std::size_t>(18 - comps.boxes[0].y + 1)];
    ASSERT_EQ(mid.y, 18);
    ASSERT_EQ(mid.piece_end - mid.piece_begin, 2);
    EXPECT_GT(band.pieces[mid.piece_begin + 1].x0 - band.pieces[mid.piece_begin].x1,
              dibr_internal::kMergeGap);
    std::int64_t stored = 0, extent = 0;
    for (const auto& r : band.rows) {
        for (int p = r.piece_begin; p < r.piece_end; ++p) {
            stored += band.pieces[p].x1 - band.pieces[p].x0;
        }
        extent += band.pieces[r.piece_end - 1].x1 - band.pieces[r.piece_begin].x0;
    }
    EXPECT_LT(stored, extent - 100) << "the middle rows without their inside";

    testing::ReferenceTvProblem pr;
    pr.f = {f};
    pr.known = known;
    pr.alpha = 0.05f;
    const cv::Mat1f ref = testing::ReferenceTvSolve(pr, 30000, 0.35f, 0.35f)[0];
    TvInpaintOptions o = Tight(pr.alpha);
    o.gap_tolerance = 3e-5f;
    o.max_iterations = 50000;
    TvInpainter tv(o);
    const TvInpaintResult r = tv.Inpaint(f, known);
    EXPECT_TRUE(r.converged) << "relative gap " << r.relative_gap << " after " << r.iterations;
    EXPECT_LT(MaxAbsDiff(r.image, ref), 1e-4);
    cv::Mat1f out = r.image;
    for (int y = 0; y < f.rows; ++y) {
        for (int x = 0; x < f.cols; ++x) {
            if (known(y, x)) {
                ASSERT_EQ(out(y, x), f(y, x)) << "(" << x << ", " << y << ")";
            }
        }
    }
}

// A comb: a bar along the top joins teeth far apart, so the rows below it hold one piece per
// tooth, and the bar's row spans hold nodes whose pixels below lie in different pieces (each
// span has its own offset to the row below). Weighted Huber result equals the oracle, every
// variable is iterated once, and the storage is a fraction of the rows' whole width.
TEST(TvInpaint, RowsOfFarApartHolesAreStoredAsPiecesAndEqualTheOracle) {
    std::mt19937 rng(31);
    const cv::Mat1f f = RandomImage(120, 26, &rng);
    cv::Mat1b hole = cv::Mat1b::zeros(f.size());
    hole(cv::Rect(3, 4, 112, 2)).setTo(255);  // the bar, touching no border
    for (int x : {4, 31, 60, 89, 113}) {
        hole(cv::Rect(x, 6, 2, 12)).setTo(255);     // a tooth
        cv::circle(hole, {x + 1, 19}, 2, 255, -1);  // a blob at its end
    }
    hole.col(119).rowRange(8, 16).setTo(255);  // a separate hole on the right border
    const cv::Mat1b known = hole == 0;
    cv::Mat1f g(f.size());
    std::uniform_real_distribution<float> ug(0.2f, 1.f);
    for (float& v : g) v = ug(rng);

    dibr_internal::Components comps;
    const dibr_internal::Band band = MakeBand(f, known, &comps);
    ASSERT_EQ(comps.boxes.size(), 2u);
    const std::size_t tooth_row = static_cast<std::size_t>(12 - comps.boxes[0].y + 1);
    ASSERT_EQ(band.rows[tooth_row].y, 12);
    EXPECT_EQ(band.rows[tooth_row].piece_end - band.rows[tooth_row].piece_begin, 5);
    std::vector<int> visits(band.size, 0);
    std::int64_t covered = 0;
    std::set<int> downs;
    for (const auto& sp : band.primal) {
        for (int i = sp.i0; i < sp.i1; ++i) covered += band.var[i] && ++visits[i] == 1;
    }
    for (const auto& sp : band.dual) downs.insert(sp.down);
    EXPECT_EQ(covered, comps.areas[0] + comps.areas[1]);
    EXPECT_EQ(*std::max_element(visits.begin(), visits.end()), 1);
    EXPECT_GT(downs.size(), 10u) << "spans with their own offsets to the row below";
    std::int64_t stored = 0;
    for (const auto& p : band.pieces) stored += p.x1 - p.x0;
    EXPECT_LT(stored, f.rows * f.cols / 3) << "stored, against the rows' width";

    testing::ReferenceTvProblem pr;
    pr.f = {f};
    pr.known = known;
    pr.g = g;
    pr.alpha = 0.05f;
    const cv::Mat1f ref = testing::ReferenceTvSolve(pr, 50000, 0.35f, 0.35f)[0];
    TvInpaintOptions o = Tight(pr.alpha);
    o.gap_tolerance = 3e-5f;
    o.max_iterations = 50000;
    o.parallel_min_pixels = 64;  // the row-chunked sweep too
    TvInpainter tv(o);
    const TvInpaintResult r = tv.Inpaint(f, known, g);
    EXPECT_TRUE(r.converged) << "relative gap " << r.relative_gap << " after " << r.iterations;
    EXPECT_LT(MaxAbsDiff(r.image, ref), 1e-4);
    EXPECT_EQ(r.band_pixels, band.size);
}

TEST(TvInpaint, ColourCoupledChannelsEqualFullImageOracle) {
    std::mt19937 rng(7);
    std::vector<cv::Mat1f> ch = {RandomImage(24, 18, &rng), RandomImage(24, 18, &rng),
                                 RandomImage(24, 18, &rng)};
    const cv::Mat1b hole = RandomHoles(24, 18, &rng, 3);
    cv::Mat3f img;
    cv::merge(ch, img);
    testing::ReferenceTvProblem pr;
    pr.f = ch;
    pr.known = hole == 0;
    pr.alpha = 0.05f;
    const std::vector<cv::Mat1f> ref = testing::ReferenceTvSolve(pr, 30000, 0.35f, 0.35f);
    TvInpaintOptions o = Tight(pr.alpha);
    o.gap_tolerance = 1e-6f;  // float iterates reach ~1e-7
    o.max_iterations = 50000;
    TvInpainter tv(o);
    const TvInpaintResult r = tv.Inpaint(img, pr.known);
    ASSERT_EQ(r.image.type(), CV_32FC3);
    std::vector<cv::Mat1f> out;
    cv::split(r.image, out);
    for (int c = 0; c < 3; ++c) EXPECT_LT(MaxAbsDiff(out[c], ref[c]), 1e-4) << "channel " << c;
}

// f with a data term (lambda 20 on a 2-pixel ring, Huber alpha 0.05) over the given holes: the
// oracle's solution and options that solve it to a 1e-6 gap (float iterates reach ~1e-7).
struct DataTermProblem {
    testing::ReferenceTvProblem pr;
    cv::Mat1f ref;
    TvInpaintOptions options;
    DataTermProblem(const cv::Mat1f& f, const cv::Mat1b& hole) {
        pr.f = {f};
        pr.known = hole == 0;
        pr.alpha = 0.05f;
        pr.lambda = 20.f;
        pr.ring = 2;
        ref = testing::ReferenceTvSolve(pr, 30000, 0.35f, 0.35f)[0];
        options = Tight(pr.alpha);
        options.lambda = pr.lambda;
        options.data_ring_px = pr.ring;
        options.gap_tolerance = 1e-6f;
        options.max_iterations = 50000;
    }
};

TEST(TvInpaint, DataTermEqualsFullImageOracle) {
    std::mt19937 rng(8);
    const cv::Mat1f f = RandomImage(24, 18, &rng);
    const DataTermProblem p(f, RandomHoles(24, 18, &rng, 2));
    const TvInpaintResult r = TvInpainter(p.options).Inpaint(f, p.pr.known);
    EXPECT_TRUE(r.converged);
    EXPECT_GT(r.variable_pixels, r.hole_pixels);  // the ring E is variable too
    EXPECT_LT(MaxAbsDiff(r.image, p.ref), 1e-4);
}

// Adaptive steps with the data term: a component grown to long primal steps keeps its data prox
// factors (1 / (1 + tau lambda), ...) consistent with tau, so it reaches the oracle's minimiser
// even when it never goes back to its first steps (step_adapt_min_gap = 0). Stale factors end
// 0.29 away; a Huber shrink left at the first steps fails this and eight other oracle tests.
TEST(TvInpaint, AdaptiveStepsKeepTheDataTermsProxAndReachTheOracle) {
    std::mt19937 rng(12);
    const cv::Mat1f f = RandomImage(40, 32, &rng);
    cv::Mat1b hole = cv::Mat1b::zeros(f.size());
    cv::ellipse(hole, {20, 16}, {12, 8}, 30.0, 0, 360, 255, -1);
    DataTermProblem p(f, hole);
    p.options.step_adapt_min_gap = 0.f;
    // The repaired dual certifies 1e-6 while u is still 1.8e-4 from the minimiser (the gap
    // bounds the energy, not u): a tighter tolerance for the distance asked below.
    p.options.gap_tolerance = 3e-7f;
    const TvInpaintResult r = TvInpainter(p.options).Inpaint(f, p.pr.known);
    std::printf(
        "data term, adaptive: growth %.2f, %d iterations, relative gap %.2e, max diff %.2e\n",
        r.step_growth, r.iterations, r.relative_gap, MaxAbsDiff(r.image, p.ref));
    EXPECT_TRUE(r.converged) << "relative gap " << r.relative_gap;
    EXPECT_GT(r.step_growth, 1.f);
    EXPECT_LT(MaxAbsDiff(r.image, p.ref), 1e-4);
}

TEST(TvInpaint, SinglePixelHoleSolvedDirectlyEqualsOracle) {
    std::mt19937 rng(9);
    const cv::Mat1f f = RandomImage(16, 12, &rng);
    cv::Mat1b hole = cv::Mat1b::zeros(12, 16);
    hole(5, 7) = hole(0, 0) = hole(11, 15) = hole(3, 12) = 255;
    testing::ReferenceTvProblem pr;
    pr.f = {f};
    pr.known = hole == 0;
    pr.alpha = 0.05f;
    const cv::Mat1f ref = testing::ReferenceTvSolve(pr, 20000, 0.35f, 0.35f)[0];
    TvInpainter tv(Tight(pr.alpha));
    const TvInpaintResult r = tv.Inpaint(f, pr.known);
    EXPECT_EQ(r.exact_components, 4);
    EXPECT_EQ(r.iterations, 0);
    EXPECT_LT(MaxAbsDiff(r.image, ref), 1e-4);
}

// Energy of the whole image, sum g h_alpha(|grad u|) with the channels coupled (Frobenius norm;
// forward differences, Neumann; g = 1 when empty), in double: the terms that do not touch the
// unknowns are the same for every u. Directional weights (CV_32FC2, (g_x, g_y)):
// h_{max(g_x, g_y) alpha}(|(g_x grad_x u, g_y grad_y u)|).
double ImageEnergy(const std::vector<cv::Mat1f>& u, const cv::Mat& g, double alpha) {
    double e = 0;
    const int W = u[0].cols, H = u[0].rows;
    const bool directional = !g.empty() && g.channels() == 2;
    for (int y = 0; y < H; ++y) {
        for (int x = 0; x < W; ++x) {
            double gx = 1, gy = 1;
            if (directional) {
                gx = g.at<cv::Vec2f>(y, x)[0];
                gy = g.at<cv::Vec2f>(y, x)[1];
            }
            double r2 = 0;
            for (const cv::Mat1f& c : u) {
                const double dx = gx * (x + 1 < W ? double(c(y, x + 1)) - c(y, x) : 0.0);
                const double dy = gy * (y + 1 < H ? double(c(y + 1, x)) - c(y, x) : 0.0);
                r2 += dx * dx + dy * dy;
            }
            const double r = std::sqrt(r2);
            if (directional) {
                const double beta = std::max(gx, gy) * alpha;
                e += beta > 0 && r <= beta ? r * r / (2 * beta) : r - beta / 2;
                continue;
            }
            const double h = alpha > 0 && r <= alpha ? r * r / (2 * alpha) : r - alpha / 2;
            e += (g.empty() ? 1.0 : g.at<float>(y, x)) * h;
        }
    }
    return e;
}

// One-pixel holes are solved directly (a one-dimensional convex minimisation). Against a
// golden-section search on the whole image's energy, with no, scalar and directional weights
// (some exactly 0), TV and Huber, at depths of 1 and 1e4: the energy is the oracle's to the
// float rounding of the pixel's value.
TEST(TvInpaint, SinglePixelHolesMinimiseTheirEnergyWithAnyWeights) {
    const int W = 23, H = 18;
    for (const float scale : {1.f, 1e4f}) {
        for (const float alpha : {0.f, 0.02f, 0.5f}) {
            for (int weights = 0; weights < 3; ++weights) {
                SCOPED_TRACE("scale " + std::to_string(scale) + " alpha " + std::to_string(alpha) +
                             " weights " + std::to_string(weights));
                std::mt19937 rng(1000 + weights + 7 * static_cast<int>(alpha * 100));
                const cv::Mat1f f = RandomImage(W, H, &rng, scale);
                cv::Mat g;
                std::uniform_real_distribution<float> ug(0.f, 1.f);
                if (weights == 1) {
                    cv::Mat1f g1(H, W);
                    for (float& v : g1) v = ug(rng) < 0.1f ? 0.f : ug(rng);
                    g = g1;
                } else if (weights == 2) {
                    cv::Mat2f g2(H, W);
                    for (cv::Vec2f& v : g2) v = {ug(rng) < 0.1f ? 0.f : ug(rng), ug(rng)};
                    g = g2;
                }
                cv::Mat1b hole = cv::Mat1b::zeros(H, W);
                for (int y = 0; y < H; y += 3) {
                    for (int x = (y / 3) % 2; x < W; x += 3) hole(y, x) = 255;
                }
                hole(H - 1, W - 1) = 255;
                TvInpaintOptions o = Tight(alpha);
                const TvInpaintResult r = TvInpainter(o).Inpaint(f, hole == 0, g);
                ASSERT_EQ(r.exact_components, cv::countNonZero(hole));
                ASSERT_EQ(r.iterations, 0);
                const cv::Mat1f out(r.image);
                // Each hole's energy depends on it alone (its neighbours are known).
                cv::Mat1f best = out.clone();
                for (int y = 0; y < H; ++y) {
                    for (int x = 0; x < W; ++x) {
                        if (!hole(y, x)) continue;
                        float lo = std::numeric_limits<float>::infinity(), hi = -lo;
                        for (int yy = std::max(y - 1, 0); yy <= std::min(y + 1, H - 1); ++yy) {
                            for (int xx = std::max(x - 1, 0); xx <= std::min(x + 1, W - 1); ++xx) {
                                if (hole(yy, xx)) continue;
                                lo = std::min(lo, f(yy, xx));
                                hi = std::max(hi, f(yy, xx));
                            }
                        }
                        EXPECT_GE(out(y, x), lo);
                        EXPECT_LE(out(y, x), hi);
                        const auto energy_at = [&](double t) {
                            cv::Mat1f u = best.clone();
                            u(y, x) = static_cast<float>(t);
                            return ImageEnergy({u}, g, alpha);
                        };
                        double a = lo, c = hi;
                        const double phi = (std::sqrt(5.0) - 1) / 2;
                        for (int it = 0; it < 120; ++it) {
                            const double m1 = c - phi * (c - a), m2 = a + phi * (c - a);
                            if (energy_at(m1) <= energy_at(m2)) {
                                c = m2;
                            } else {
                                a = m1;
                            }
                        }
                        const double e_oracle = energy_at(0.5 * (a + c));
                        const double e_out = energy_at(out(y, x));
                        // A float step of the pixel changes its three terms by at most 3.5 times
                        // its size (g <= 1): one step off is allowed.
                        const double ulp =
                            std::nextafter(std::abs(out(y, x)), 1e30f) - std::abs(out(y, x));
                        EXPECT_LE(e_out, e_oracle + 4 * ulp + 1e-12 * std::abs(e_oracle))
                            << "pixel (" << x << ", " << y << ") = " << out(y, x);
                    }
                }
            }
        }
    }
}

// A foreground block whose corner lies inside the hole: its depth and colour edges turn by 90
// degrees there. Unweighted TV joins the edge's two entry points by the shortest cut (it clips
// the corner); weighted by the colour edges, the cut follows the colour.
struct StepScene {
    cv::Mat1f depth_gt, depth_in;
    ColorImage color;
    cv::Mat1b hole;
};
StepScene MakeStep() {
    StepScene s;
    const int w = 40, h = 30;
    s.depth_gt.create(h, w);
    s.color.create(h, w);
    for (int y = 0; y < h; ++y) {
        for (int x = 0; x < w; ++x) {
            const bool fg = x < 20 && y < 15;
            s.depth_gt(y, x) = fg ? 1.f : 3.f;
            s.color(y, x) = fg ? cv::Vec3b(200, 60, 40) : cv::Vec3b(40, 90, 210);
        }
    }
    s.hole = cv::Mat1b::zeros(h, w);
    cv::rectangle(s.hole, cv::Rect(11, 7, 16, 15), 255, -1);
    s.depth_in = s.depth_gt.clone();
    s.depth_in.setTo(0.f, s.hole);
    return s;
}

// A 4x4 patch of its own colour C, inside the 1 m object (colour A) and touching the 3 m
// background (colour B) on one side, loses its depth. C is close to B, so without a floor the
// largest of the saturated weights (g(C, B) ~ 0.015 against g(C, A) ~ 0.0018) pulls the patch to
// the background across its one short side; with the default floor every cut around the patch
// costs the same per unit length and the patch follows its longer border (the geometry).
TEST(TvInpaint, PatchEnclosedByStrongEdgesFollowsTheShorterCutWithTheWeightFloor) {
    const int w = 24, h = 16;
    DepthImage gt(h, w, 3.f);
    ColorImage color(h, w, cv::Vec3b(255, 255, 255));  // B
    for (int y = 0; y < h; ++y) {
        for (int x = 0; x < 10; ++x) {
            gt(y, x) = 1.f;
            color(y, x) = cv::Vec3b(0, 0, 0);  // A
        }
    }
    cv::Mat1b hole = cv::Mat1b::zeros(h, w);
    for (int y = 6; y < 10; ++y) {
        for (int x = 6; x < 12; ++x) hole(y, x) = 255;
        for (int x = 6; x < 10; ++x) color(y, x) = cv::Vec3b(190, 190, 190);  // C
    }
    DepthImage in = gt.clone();
    in.setTo(0.f, hole);
    // The patch's corner pixel is weakly determined by the energy: at a relative gap of 1e-7
    // it may still be 1.2e-3 m off the minimiser's 1 m, so the test solves to 1e-9.
    TvInpaintOptions o = Tight(0.f);
    o.gap_tolerance = 1e-9f;
    o.max_iterations = 100000;
    TvInpainter tv(o);
    EdgeWeightOptions floor_on;
    ASSERT_GT(floor_on.min_weight, 0.01f);
    EdgeWeightOptions floor_off = floor_on;
    floor_off.min_weight = 0.f;
    const TvInpaintResult on = tv.RestoreDepth(in, ComputeEdgeWeights(color, floor_on));
    const TvInpaintResult off = tv.RestoreDepth(in, ComputeEdgeWeights(color, floor_off));
    ASSERT_TRUE(on.converged);
    ASSERT_TRUE(off.converged);
    const cv::Mat1f a = on.image, b = off.image;
    for (int y = 6; y < 10; ++y) {
        for (int x = 6; x < 10; ++x) {
            EXPECT_NEAR(a(y, x), 1.f, 1e-3f) << "floor, (u=" << x << ", v=" << y << ")";
            EXPECT_NEAR(b(y, x), 3.f, 1e-3f) << "no floor, (u=" << x << ", v=" << y << ")";
        }
        for (int x = 10; x < 12; ++x) {  // the background part of the hole stays background
            EXPECT_NEAR(a(y, x), 3.f, 1e-3f);
            EXPECT_NEAR(b(y, x), 3.f, 1e-3f);
        }
    }
}

TEST(TvInpaint, StepEdgeFollowsTheColourEdgeWhenWeighted) {
    const StepScene s = MakeStep();
    TvInpainter tv(Tight(0.f));
    const cv::Mat1f weighted = tv.RestoreDepth(s.depth_in, ComputeEdgeWeights(s.color)).image;
    const cv::Mat1f plain = tv.RestoreDepth(s.depth_in).image;
    int wrong_weighted = 0, wrong_plain = 0;
    for (int y = 0; y < s.hole.rows; ++y) {
        for (int x = 0; x < s.hole.cols; ++x) {
            if (!s.hole(y, x)) continue;
            if (x == 19 && y == 14) {
                // The corner pixel itself: both of its differences cross the colour edge and
                // the isotropic norm rounds the corner, so it lands between the two depths.
                EXPECT_GT(weighted(y, x), 1.f);
                EXPECT_LT(weighted(y, x), 3.f);
                continue;
            }
            wrong_weighted += std::abs(weighted(y, x) - s.depth_gt(y, x)) > 0.05f;
            wrong_plain += std::abs(plain(y, x) - s.depth_gt(y, x)) > 0.05f;
        }
    }
    EXPECT_EQ(wrong_weighted, 0);  // the edge sits on the colour edge
    EXPECT_GT(wrong_plain, 10);    // unweighted: the shortest cut clips the corner
}

// Staircasing on a noisy slanted plane: inside the hole and the data ring E, the fraction of
// pixels whose forward-difference gradient is (nearly) zero although the true slope is
// 0.022 m / px. TV denoising is known to produce such plateaus; Huber does not.
// Mean |second difference| (x and y) in the region: 0 for the plane, large at staircase kinks.
double Kinks(const cv::Mat1f& u, const cv::Mat1b& region) {
    double s = 0;
    int n = 0;
    for (int y = 1; y + 1 < u.rows; ++y) {
        for (int x = 1; x + 1 < u.cols; ++x) {
            if (!region(y, x)) continue;
            s += std::abs(u(y, x + 1) - 2 * u(y, x) + u(y, x - 1)) +
                 std::abs(u(y + 1, x) - 2 * u(y, x) + u(y - 1, x));
            ++n;
        }
    }
    return s / n;
}

double FlatFraction(const cv::Mat1f& u, const cv::Mat1b& region) {
    int flat = 0, n = 0;
    for (int y = 0; y + 1 < u.rows; ++y) {
        for (int x = 0; x + 1 < u.cols; ++x) {
            if (!region(y, x)) continue;
            const float gx = u(y, x + 1) - u(y, x), gy = u(y + 1, x) - u(y, x);
            flat += std::sqrt(gx * gx + gy * gy) < 2e-3f;
            ++n;
        }
    }
    return double(flat) / n;
}

TEST(TvInpaint, HuberReducesStaircasingAgainstTv) {
    std::mt19937 rng(14);
    std::normal_distribution<float> noise(0.f, 0.01f);
    cv::Mat1f ramp(48, 64), in(48, 64);
    for (int y = 0; y < 48; ++y) {
        for (int x = 0; x < 64; ++x) {
            ramp(y, x) = 1.f + 0.02f * x + 0.01f * y;
            in(y, x) = ramp(y, x) + noise(rng);
        }
    }
    cv::Mat1b hole = cv::Mat1b::zeros(48, 64);
    cv::circle(hole, {32, 24}, 8, 255, -1);
    in.setTo(0.f, hole);
    cv::Mat1b region;
    cv::dilate(hole, region, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(17, 17)));
    TvInpaintOptions o = Tight(0.f);
    o.lambda = 30.f;  // denoise the ring E (8 px) around the hole
    o.data_ring_px = 8;
    o.gap_tolerance = 1e-6f;
    const cv::Mat1f a = TvInpainter(o).RestoreDepth(in).image;
    o.huber_alpha = 0.05f;  // above the slope: quadratic there
    const cv::Mat1f b = TvInpainter(o).RestoreDepth(in).image;
    const double flat_tv = FlatFraction(a, region), flat_huber = FlatFraction(b, region);
    const double rmse_tv =
        cv::norm(a, ramp, cv::NORM_L2, region) / std::sqrt(cv::countNonZero(region));
    const double rmse_huber =
        cv::norm(b, ramp, cv::NORM_L2, region) / std::sqrt(cv::countNonZero(region));
    RecordProperty("flat_fraction_tv", std::to_string(flat_tv));
    RecordProperty("flat_fraction_huber", std::to_string(flat_huber));
    RecordProperty("rmse_tv_m", std::to_string(rmse_tv));
    RecordProperty("rmse_huber_m", std::to_string(rmse_huber));
    const double kinks_tv = Kinks(a, region), kinks_huber = Kinks(b, region);
    RecordProperty("kinks_tv_m", std::to_string(kinks_tv));
    RecordProperty("kinks_huber_m", std::to_string(kinks_huber));
    std::cout << "kinks TV " << kinks_tv << " Huber " << kinks_huber << "; ";
    std::cout << "flat fraction TV " << flat_tv << " Huber " << flat_huber << "; RMSE TV "
              << rmse_tv << " m, Huber " << rmse_huber << " m\n";
    // Measured here: kinks 13.5 mm (TV) vs 8.1 mm (Huber), RMSE 4.6 vs 3.4 mm.
    EXPECT_LT(kinks_huber, 0.8 * kinks_tv);
    EXPECT_LE(flat_huber, flat_tv);
    EXPECT_LT(rmse_huber, rmse_tv);
}

TEST(TvInpaint, AllUnknownIsADefinedResult) {
    TvInpainter tv;
    const cv::Mat1f f(10, 12, 0.f);
    const TvInpaintResult r = tv.Inpaint(f, cv::Mat1b::zeros(10, 12));
    EXPECT_EQ(r.unfilled_pixels, 120);
    EXPECT_FALSE(r.converged);
    EXPECT_EQ(MaxAbsDiff(r.image, f), 0.0);
    EXPECT_TRUE(cv::checkRange(r.image));
}

TEST(TvInpaint, SingleKnownPixelFillsEverything) {
    cv::Mat1f f(10, 12, 0.f);
    f(4, 5) = 1.75f;
    TvInpainter tv;
    const TvInpaintResult r = tv.RestoreDepth(f);
    EXPECT_EQ(MaxAbsDiff(r.image, cv::Mat1f(10, 12, 1.75f)), 0.0);
    EXPECT_TRUE(r.converged);
}

TEST(TvInpaint, FarDepthsStayAccurate) {
    std::mt19937 rng(10);
    const cv::Mat1f f = RandomImage(32, 24, &rng);
    const cv::Mat1b hole = RandomHoles(32, 24, &rng, 4);
    TvInpainter tv(Tight(0.02f));
    const cv::Mat1f near = tv.Inpaint(f, hole == 0).image;
    const cv::Mat1f far_in = f + 1e4f;  // 10 km: float spacing ~1 mm
    TvInpainter tv_far(Tight(0.02f));
    const TvInpaintResult r = tv_far.Inpaint(far_in, hole == 0);
    EXPECT_TRUE(cv::checkRange(r.image));
    EXPECT_LT(MaxAbsDiff(cv::Mat1f(r.image) - 1e4f, near), 5e-3);  // a few float ulps at 1e4
}

// Both step rules on (f, hole, g): a finite result inside the known values' range (the maximum
// principle), a finite energy and a non-negative gap.
void ExpectFiniteInsideTheRange(const cv::Mat1f& f, const cv::Mat1b& hole, const cv::Mat& g) {
    for (TvStepRule rule : {TvStepRule::kPreconditioned, TvStepRule::kScalar}) {
        TvInpaintOptions o = Tight(0.02f);
        o.step_rule = rule;
        o.max_iterations = 2000;
        TvInpainter tv(o);
        const TvInpaintResult r = tv.Inpaint(f, hole == 0, g);
        double lo, hi, flo, fhi;
        cv::minMaxLoc(r.image, &lo, &hi);
        cv::minMaxLoc(f, &flo, &fhi);
        EXPECT_TRUE(cv::checkRange(r.image)) << ToString(rule);
        EXPECT_GE(lo, flo);
        EXPECT_LE(hi, fhi);
        EXPECT_TRUE(std::isfinite(r.energy) && std::isfinite(r.gap));
        EXPECT_GE(r.gap, 0.0);
    }
}

TEST(TvInpaint, WeightsOfExactlyZeroAndOne) {
    std::mt19937 rng(11);
    const cv::Mat1f f = RandomImage(32, 24, &rng);
    const cv::Mat1b hole = RandomHoles(32, 24, &rng, 6);
    cv::Mat1f g(f.size());
    std::bernoulli_distribution b(0.5);
    for (float& v : g) v = b(rng) ? 1.f : 0.f;
    ExpectFiniteInsideTheRange(f, hole, g);
    // Per direction, each of g_x and g_y 0 or 1 on its own.
    cv::Mat2f g2(f.size());
    for (cv::Vec2f& v : g2) v = cv::Vec2f(b(rng) ? 1.f : 0.f, b(rng) ? 1.f : 0.f);
    ExpectFiniteInsideTheRange(f, hole, g2);
    TvInpainter tv;
    const TvInpaintResult z = tv.Inpaint(f, hole == 0, cv::Mat1f::zeros(f.size()));
    EXPECT_TRUE(cv::checkRange(z.image));
    EXPECT_EQ(z.energy, 0.0);
}

TEST(TvInpaint, UnstableStepsAndBadOptionsRejected) {
    TvInpaintOptions o;
    o.tau = 0.5f;
    o.sigma = 0.25f;  // tau sigma 8 = 1
    EXPECT_THROW(TvInpainter{o}, InvalidArgument);
    o.sigma = 0.3f;
    EXPECT_THROW(TvInpainter{o}, InvalidArgument);
    using Edit = void (*)(TvInpaintOptions&);
    for (Edit bad :
         std::initializer_list<Edit>{[](TvInpaintOptions& x) { x.huber_alpha = -1; },
                                     [](TvInpaintOptions& x) { x.lambda = NAN; },
                                     [](TvInpaintOptions& x) { x.max_iterations = 0; },
                                     [](TvInpaintOptions& x) { x.check_every = 0; },
                                     [](TvInpaintOptions& x) { x.data_ring_px = 0; },
                                     [](TvInpaintOptions& x) { x.gap_tolerance = -1; },
                                     [](TvInpaintOptions& x) { x.relaxation = 0; },
                                     [](TvInpaintOptions& x) { x.relaxation = 2; },
                                     [](TvInpaintOptions& x) { x.relaxation = NAN; },
                                     [](TvInpaintOptions& x) { x.step_adapt_ratio = -1; },
                                     [](TvInpaintOptions& x) { x.step_adapt_ratio = INFINITY; },
                                     [](TvInpaintOptions& x) { x.step_adapt_max_growth = 0.5f; },
                                     [](TvInpaintOptions& x) { x.step_adapt_min_gap = NAN; }}) {
        TvInpaintOptions b;
        bad(b);
        EXPECT_THROW(TvInpainter{b}, InvalidArgument);
    }
}

TEST(TvInpaint, NanAndInfRejectedWithClearMessage) {
    cv::Mat1f f(10, 12, 1.f);
    f(3, 4) = NAN;
    TvInpainter tv;
    try {
        tv.RestoreDepth(f);
        FAIL() << "NaN accepted";
    } catch (const InvalidArgument& e) {
        EXPECT_NE(std::string(e.what()).find("(u=4, v=3)"), std::string::npos) << e.what();
    }
    f(3, 4) = INFINITY;
    EXPECT_THROW(tv.Inpaint(f, cv::Mat1b(10, 12, 255)), InvalidArgument);
    f(3, 4) = 1.f;
    cv::Mat1f g(10, 12, 1.f);
    g(2, 2) = NAN;
    cv::Mat1b known(10, 12, 255);
    known(5, 5) = 0;
    EXPECT_THROW(tv.Inpaint(f, known, g), InvalidArgument);
    g(2, 2) = -0.5f;
    EXPECT_THROW(tv.Inpaint(f, known, g), InvalidArgument);
    EXPECT_THROW(tv.Inpaint(cv::Mat1d(10, 12, 1.0), known), InvalidArgument);
    EXPECT_THROW(tv.Inpaint(f, cv::Mat1b(5, 5, 255)), InvalidArgument);
    f(3, 4) = NAN;  // an unknown pixel's value is ignored
    known(3, 4) = 0;
    EXPECT_NO_THROW(tv.Inpaint(f, known));

    // The rows are checked in parallel; the message still names the first invalid value in
    // row order, whatever the thread that found which row.
    cv::Mat1f tall(400, 30, 2.f);
    tall(350, 1) = NAN;
    tall(37, 20) = -INFINITY;
    tall(37, 25) = NAN;
    cv::Mat1f weights(400, 30, 1.f);
    weights(36, 29) = -1.f;  // an earlier row than any invalid value
    for (int threads : {1, 2}) {
        tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
        for (const auto& [call, where] : std::vector<std::pair<int, std::string>>{
                 {0, "(u=20, v=37)"}, {1, "(u=20, v=37)"}, {2, "weight at (u=29, v=36)"}}) {
            try {
                if (call == 0) tv.RestoreDepth(tall);
                if (call == 1) tv.Inpaint(tall, cv::Mat1b(400, 30, 255));
                if (call == 2) tv.Inpaint(tall, cv::Mat1b(400, 30, 255), weights);
                FAIL() << "invalid input accepted";
            } catch (const InvalidArgument& e) {
                EXPECT_NE(std::string(e.what()).find(where), std::string::npos)
                    << threads << " threads: " << e.what();
            }
        }
    }
}

// A random image with random holes and random weights in [0, 1].
struct RandomProblem {
    cv::Mat1f f, g;
    cv::Mat1b known;
    RandomProblem(int w, int h, int holes, unsigned seed) {
        std::mt19937 rng(seed);
        f = RandomImage(w, h, &rng);
        known = RandomHoles(w, h, &rng, holes) == 0;
        g.create(f.size());
        std::uniform_real_distribution<float> ug(0.f, 1.f);
        for (float& v : g) v = ug(rng);
    }
};

// Inpaint on at most `threads` threads.
TvInpaintResult InpaintOn(int threads,
                          const TvInpaintOptions& o,
                          const cv::Mat& f,
                          const cv::Mat1b& known,
                          const cv::Mat& g) {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, threads);
    return TvInpainter(o).Inpaint(f, known, g);
}

// The same solve, bit for bit (image, energy, gap and the work counted).
void ExpectSameSolve(const TvInpaintResult& a, const TvInpaintResult& b) {
    EXPECT_EQ(MaxAbsDiff(a.image, b.image), 0.0);
    EXPECT_EQ(a.energy, b.energy);
    EXPECT_EQ(a.gap, b.gap);
    EXPECT_EQ(a.iterations, b.iterations);
    EXPECT_EQ(a.pixel_iterations, b.pixel_iterations);
}

TEST(TvInpaint, OneAndTwoThreadsIdentical) {
    const RandomProblem p(160, 120, 40, 12);
    TvInpaintOptions o;
    o.huber_alpha = 0.02f;
    o.parallel_min_pixels = 64;  // exercise the span-parallel loops as well
    o.batch_variables = 64;
    ExpectSameSolve(InpaintOn(1, o, p.f, p.known, p.g), InpaintOn(2, o, p.f, p.known, p.g));
}

// A large band iterates over its rows split into as many chunks as the arena has threads (more
// for a band of more than kSweepChunkPixels stored pixels), each chunk running several
// iterations between joins and the rows around the seams finished after them: any split, or
// none, gives the sequential sweep's result bit for bit, also with the change test, the data
// term and stopping tests that cut the blocks of iterations short.
TEST(TvInpaint, RowChunksOfTheSweepDoNotChangeTheResult) {
    // Many components in batches, and one component of 24 rows: 7 chunks of it hold 3 or 4
    // rows, fewer than a block of iterations needs, so its blocks shrink to fit them. And one
    // of 30 800 variables, whose band has 3 chunks even on one thread.
    RandomProblem many(96, 80, 25, 21), tall(120, 26, 0, 5), wide(300, 120, 0, 8);
    tall.known(cv::Rect(20, 1, 80, 24)) = 0;
    wide.known(cv::Rect(10, 5, 280, 110)) = 0;
    for (const RandomProblem* pp : {&many, &tall, &wide}) {
        const RandomProblem& p = *pp;
        for (const float lambda : {0.f, 5.f}) {
            for (const int check_every : {20, 7}) {
                TvInpaintOptions o;
                o.huber_alpha = 0.02f;
                o.lambda = lambda;
                o.max_iterations = 60;
                o.check_every = check_every;
                o.change_tolerance = 1e-7f;
                o.parallel_min_pixels = 1 << 30;  // one sweep of all rows
                const TvInpaintResult ref = TvInpainter(o).Inpaint(p.f, p.known, p.g);
                ASSERT_GT(ref.iterations, 10);
                o.parallel_min_pixels = 64;
                for (const int threads : {1, 2, 3, 7}) {
                    SCOPED_TRACE("lambda " + std::to_string(lambda) + ", check every " +
                                 std::to_string(check_every) + ", " + std::to_string(threads) +
                                 " chunks");
                    tbb::task_arena arena(threads);
                    TvInpaintResult r;
                    arena.execute([&] { r = TvInpainter(o).Inpaint(p.f, p.known, p.g); });
                    EXPECT_EQ(MaxAbsDiff(ref.image, r.image), 0.0);
                    EXPECT_EQ(ref.iterations, r.iterations);
                    EXPECT_EQ(ref.energy, r.energy);
                    EXPECT_EQ(ref.gap, r.gap);
                }
            }
        }
    }
}

// A 40x32 random image with one large elliptic hole (and optionally two single pixels), random
// weights in [0.2, 1], Huber alpha 0.05, and the full-image oracle's solution.
struct EllipseHoleProblem {
    cv::Mat1f f, g, ref;
    testing::ReferenceTvProblem pr;
    EllipseHoleProblem(std::mt19937* rng, double angle_deg, bool single_pixels = false) {
        f = RandomImage(40, 32, rng);
        cv::Mat1b hole = cv::Mat1b::zeros(f.size());
        cv::ellipse(hole, {20, 16}, {12, 8}, angle_deg, 0, 360, 255, -1);
        if (single_pixels) hole(3, 3) = hole(28, 36) = 255;
        g.create(f.size());
        std::uniform_real_distribution<float> ug(0.2f, 1.f);
        for (float& v : g) v = ug(*rng);
        pr.f = {f};
        pr.known = hole == 0;
        pr.g = g;
        pr.alpha = 0.05f;
        ref = testing::ReferenceTvSolve(pr, 30000, 0.35f, 0.35f)[0];
    }
    // Tight options reaching the oracle (with the iterate's own dual the gap levels off at
    // ~1e-5 in float; the repaired dual certifies 3e-5 up to 1.2e-4 from the minimiser).
    TvInpaintOptions Options() const {
        TvInpaintOptions o = Tight(pr.alpha);
        o.gap_tolerance = 1e-5f;
        o.max_iterations = 50000;
        return o;
    }
};

// The coarse-to-fine warm start changes only where the iteration starts: the fine level still
// reaches the oracle's minimiser, and the coarse levels really ran (their work is counted).
TEST(TvInpaint, CoarseToFineEqualsFullImageOracle) {
    for (int seed = 0; seed < 2; ++seed) {
        std::mt19937 rng(320 + seed);
        const EllipseHoleProblem p(&rng, 30.0 * seed);
        const cv::Mat1f &f = p.f, &g = p.g, &ref = p.ref;
        const testing::ReferenceTvProblem& pr = p.pr;
        TvInpaintOptions o = p.Options();
        o.warm_start = TvWarmStart::kCoarseToFine;
        o.coarse_min_variables = 16;
        o.coarse_min_size_px = 4;
        const TvInpaintResult r = TvInpainter(o).Inpaint(f, pr.known, g);
        ASSERT_EQ(r.components, 1);
        EXPECT_TRUE(r.converged) << "relative gap " << r.relative_gap;
        EXPECT_GT(r.pixel_iterations, std::int64_t{r.iterations} * r.variable_pixels)
            << "no coarse level was solved";
        EXPECT_LT(MaxAbsDiff(r.image, ref), 1e-4) << "seed " << seed;
        // Known pixels stay bit for bit.
        const cv::Mat1f out = r.image;
        for (int y = 0; y < f.rows; ++y) {
            for (int x = 0; x < f.cols; ++x) {
                if (pr.known(y, x)) {
                    ASSERT_EQ(out(y, x), f(y, x));
                }
            }
        }
    }
}

// The input warm start: NaN unknowns start from push-pull, exactly as kPushPull does; finite
// ones start from the caller's guess (clamped to the boundary range) and still reach the
// oracle's minimizer, in fewer iterations when the guess is good.
TEST(TvInpaint, InputWarmStartNanIsPushPullAndAGuessReachesTheOracle) {
    std::mt19937 rng(340);
    const EllipseHoleProblem p(&rng, 20.0, /*single_pixels=*/true);
    const cv::Mat1f &f = p.f, &g = p.g, &ref = p.ref;
    const cv::Mat1b hole = p.pr.known == 0;
    const testing::ReferenceTvProblem& pr = p.pr;
    TvInpaintOptions o = p.Options();
    o.check_every = 5;  // iteration counts compared to 5, not to the default 20
    const TvInpaintResult pushed = TvInpainter(o).Inpaint(f, pr.known, g);

    o.warm_start = TvWarmStart::kInput;
    cv::Mat1f nan_start = f.clone();
    nan_start.setTo(std::numeric_limits<float>::quiet_NaN(), hole);
    const TvInpaintResult from_nan = TvInpainter(o).Inpaint(nan_start, pr.known, g);
    EXPECT_EQ(MaxAbsDiff(from_nan.image, pushed.image), 0.0);
    EXPECT_EQ(from_nan.iterations, pushed.iterations);

    // A good guess (the oracle itself) converges sooner; a wild one (far outside the boundary
    // range: clamped) still reaches the same minimizer.
    cv::Mat1f good = f.clone(), wild = f.clone();
    ref.copyTo(good, hole);
    wild.setTo(1e6f, hole);
    const TvInpaintResult from_good = TvInpainter(o).Inpaint(good, pr.known, g);
    const TvInpaintResult from_wild = TvInpainter(o).Inpaint(wild, pr.known, g);
    EXPECT_TRUE(from_good.converged && from_wild.converged);
    EXPECT_LT(from_good.iterations, pushed.iterations);
    EXPECT_LT(MaxAbsDiff(from_good.image, ref), 1e-4);
    EXPECT_LT(MaxAbsDiff(from_wild.image, ref), 1e-4);
    for (int y = 0; y < f.rows; ++y) {
        for (int x = 0; x < f.cols; ++x) {
            if (pr.known(y, x)) {
                ASSERT_EQ(from_wild.image.at<float>(y, x), f(y, x));
            }
        }
    }
}

// Over-relaxation changes only the path: plain (rho = 1) and relaxed steps reach the oracle's
// minimiser whatever the cadence of the stopping test (whose neighbouring steps are plain), and
// the default relaxation needs fewer iterations than the plain steps for the same gap.
TEST(TvInpaint, RelaxedStepsReachTheOracleInFewerIterations) {
    std::mt19937 rng(350);
    const EllipseHoleProblem p(&rng, 15.0);
    const testing::ReferenceTvProblem& pr = p.pr;
    TvInpaintOptions o = p.Options();
    ASSERT_GT(o.relaxation, 1.5f);
    int relaxed_iterations = 0;
    for (const int every : {1, 2, 3, 10}) {
        o.check_every = every;
        const TvInpaintResult r = TvInpainter(o).Inpaint(p.f, pr.known, p.g);
        EXPECT_TRUE(r.converged) << "check every " << every << ", gap " << r.relative_gap;
        EXPECT_LT(MaxAbsDiff(r.image, p.ref), 1e-4) << "check every " << every;
        if (every == 10) relaxed_iterations = r.iterations;
    }
    o.relaxation = 1.f;
    const TvInpaintResult plain = TvInpainter(o).Inpaint(p.f, pr.known, p.g);
    EXPECT_TRUE(plain.converged);
    EXPECT_LT(MaxAbsDiff(plain.image, p.ref), 1e-4);
    EXPECT_LT(relaxed_iterations, 0.8 * plain.iterations)
        << relaxed_iterations << " relaxed against " << plain.iterations << " plain";
}

// The relative gap is the call's: a component of little energy (a blob in a gentle ramp) is
// a hard problem on its own relative gap with fixed steps, but it stops once the gap summed over
// the call meets the tolerance against the call's energy, so the call needs fewer iterations
// than that component alone would (here it does not reach it in float within 20000 fixed
// steps), and the reported relative gap still meets the tolerance. (Adaptive steps and the
// repaired dual each solve that component alone: AdaptiveStepsSolveTheGentleComponentAlone,
// TheRepairedDualCertifiesTheGentleComponent.)
TEST(TvInpaint, TheCallsRelativeGapStopsALowEnergyComponent) {
    std::mt19937 rng(360);
    const int w = 96, h = 48;
    cv::Mat1f f = RandomImage(w, h, &rng);
    for (int y = 0; y < h; ++y) {
        for (int x = w / 2; x < w; ++x) f(y, x) = 2.f + 0.002f * x + 0.001f * y;
    }
    cv::Mat1b textured = cv::Mat1b::zeros(h, w), gentle = cv::Mat1b::zeros(h, w);
    cv::circle(textured, {24, 24}, 12, 255, -1);
    cv::circle(gentle, {72, 24}, 15, 255, -1);
    TvInpaintOptions o;
    o.huber_alpha = 0.02f;
    o.gap_tolerance = 1e-3f;
    o.max_iterations = 20000;
    o.batch_variables = 1;        // each component its own batch
    o.step_adapt_ratio = 0.f;     // fixed steps and the iterate's own dual: the gentle
    o.dual_repair_trigger = 0.f;  // component levels off alone
    const TvInpaintResult both = TvInpainter(o).Inpaint(f, (textured | gentle) == 0);
    const TvInpaintResult alone = TvInpainter(o).Inpaint(f, gentle == 0);
    ASSERT_EQ(both.components, 2);
    EXPECT_TRUE(both.converged);
    EXPECT_LE(both.relative_gap, 1e-3);
    EXPECT_LT(both.iterations, alone.iterations);
    EXPECT_LT(both.iterations, 1000);
    // The decision is taken on sums in component order: threads do not change it.
    const TvInpaintResult one = InpaintOn(1, o, f, (textured | gentle) == 0, cv::Mat());
    EXPECT_EQ(one.iterations, both.iterations);
    EXPECT_EQ(MaxAbsDiff(one.image, both.image), 0.0);
}

// The gentle component of the test above, alone: a disc hole in a plane of slope 0.002 / px
// (below Huber's alpha, so the energy is quadratic there and the plane through the boundary is
// the exact solution: its discrete Laplacian is 0), with the random image to its left.
struct GentleProblem {
    static constexpr int w = 96, h = 48;
    cv::Mat1f f;
    cv::Mat1b gentle;  // the hole
    static float Plane(int x, int y) { return 2.f + 0.002f * x + 0.001f * y; }
    GentleProblem() {
        std::mt19937 rng(360);
        f = RandomImage(w, h, &rng);
        for (int y = 0; y < h; ++y) {
            for (int x = w / 2; x < w; ++x) f(y, x) = Plane(x, y);
        }
        gentle = cv::Mat1b::zeros(h, w);
        cv::circle(gentle, {72, 24}, 15, 255, -1);
    }
    // max |u - plane| over the hole.
    double PlaneError(const cv::Mat1f& u) const {
        double e = 0;
        for (int y = 0; y < h; ++y) {
            for (int x = 0; x < w; ++x) {
                if (gentle(y, x)) e = std::max(e, std::abs(double(u(y, x)) - Plane(x, y)));
            }
        }
        return e;
    }
    static TvInpaintOptions Options() {
        TvInpaintOptions o;
        o.huber_alpha = 0.02f;
        o.gap_tolerance = 1e-3f;
        return o;
    }
};

// Adaptive steps (the default): the gentle component alone levels off with fixed steps and the
// iterate's own dual but meets the gap with its step ratio raised, and lands on its minimiser,
// the plane. One and two threads give the same result.
TEST(TvInpaint, AdaptiveStepsSolveTheGentleComponentAlone) {
    const GentleProblem p;
    const cv::Mat1f& f = p.f;
    const cv::Mat1b& gentle = p.gentle;
    TvInpaintOptions o = GentleProblem::Options();
    o.max_iterations = 20000;
    o.dual_repair_trigger = 0.f;  // the iterate's own dual (the repaired one: the test below)
    ASSERT_GT(o.step_adapt_ratio, 0.f);
    const auto plane_error = [&](const cv::Mat1f& u) { return p.PlaneError(u); };
    const TvInpaintResult adaptive = TvInpainter(o).Inpaint(f, gentle == 0);
    TvInpaintOptions fixed_o = o;
    fixed_o.step_adapt_ratio = 0.f;
    fixed_o.max_iterations = 2000;
    const TvInpaintResult fixed = TvInpainter(fixed_o).Inpaint(f, gentle == 0);
    EXPECT_TRUE(adaptive.converged) << "relative gap " << adaptive.relative_gap;
    EXPECT_LT(adaptive.iterations, 500);
    EXPECT_GT(adaptive.step_growth, 2.f);
    EXPECT_FALSE(fixed.converged) << fixed.iterations << " fixed steps";
    EXPECT_EQ(fixed.step_growth, 1.f);
    // Fixed steps are on the plane too (to 2e-7: push-pull starts close), but the gap of so
    // small an energy stays at 3e-3 in float: they cannot certify it.
    EXPECT_LT(plane_error(adaptive.image), 1e-4) << "adaptive";
    const TvInpaintResult one = InpaintOn(1, o, f, gentle == 0, cv::Mat());
    EXPECT_EQ(one.iterations, adaptive.iterations);
    EXPECT_EQ(MaxAbsDiff(one.image, adaptive.image), 0.0);
    std::printf(
        "adaptive: %d iterations, growth %.2f, plane error %.2e; fixed: %d iterations, "
        "relative gap %.2e, plane error %.2e\n",
        adaptive.iterations, adaptive.step_growth, plane_error(adaptive.image), fixed.iterations,
        fixed.relative_gap, plane_error(fixed.image));
}

// The repaired dual (dual_repair.h) on the gentle component: with fixed steps the iterate's own
// dual cannot certify it within 2000 iterations (the test above), the repaired one can, on the
// plane (the exact minimiser: the slope is below alpha, the energy quadratic there).
TEST(TvInpaint, TheRepairedDualCertifiesTheGentleComponent) {
    const GentleProblem p;
    TvInpaintOptions o = GentleProblem::Options();
    o.max_iterations = 2000;
    o.step_adapt_ratio = 0.f;
    ASSERT_GT(o.dual_repair_trigger, 0.f);
    const TvInpaintResult r = TvInpainter(o).Inpaint(p.f, p.gentle == 0);
    EXPECT_TRUE(r.converged) << "relative gap " << r.relative_gap;
    EXPECT_LT(r.iterations, 500);
    EXPECT_LT(p.PlaneError(r.image), 1e-4);
    std::printf("repaired dual, fixed steps: %d iterations, relative gap %.3e\n", r.iterations,
                r.relative_gap);
}

// The repair only certifies: it never changes an iterate (its dual is put back), its gap is
// below the iterate's own, and it bounds the energy error against the oracle's minimiser.
// Repairing at every stopping test (trigger 1e15) of 1- and 3-channel problems, with and
// without the data term, stopped by the iteration cap.
TEST(TvInpaint, TheRepairedDualChangesNoIterateAndBoundsTheEnergyError) {
    std::mt19937 rng(370);
    const EllipseHoleProblem p(&rng, 40.0);
    cv::Mat1b ring;  // the data term's ring E: known pixels within 2 of the hole
    cv::dilate(p.pr.known == 0, ring, cv::getStructuringElement(cv::MORPH_RECT, {5, 5}));
    ring &= p.pr.known;
    for (const bool data : {false, true}) {
        for (const int channels : {1, 3}) {
            SCOPED_TRACE(::testing::Message() << "data " << data << ", channels " << channels);
            std::vector<cv::Mat1f> ch(channels);
            for (int c = 0; c < channels; ++c) ch[c] = p.f + 0.3f * c * p.g;
            cv::Mat img;
            cv::merge(ch, img);
            testing::ReferenceTvProblem pr = p.pr;
            pr.f = ch;
            if (data) pr.lambda = 20.f;
            const std::vector<cv::Mat1f> ref = testing::ReferenceTvSolve(pr, 10000, 0.35f, 0.35f);
            // The energy: Huber TV plus lambda / 2 |u - f|^2 on the ring.
            const auto energy = [&](const std::vector<cv::Mat1f>& u) {
                double e = ImageEnergy(u, p.g, pr.alpha);
                for (int c = 0; c < channels; ++c) {
                    for (int y = 0; y < ring.rows; ++y) {
                        for (int x = 0; x < ring.cols; ++x) {
                            const double d = double(u[c](y, x)) - ch[c](y, x);
                            if (ring(y, x)) e += 0.5 * pr.lambda * d * d;
                        }
                    }
                }
                return e;
            };
            TvInpaintOptions o = Tight(pr.alpha);
            o.lambda = pr.lambda;
            o.gap_tolerance = 1e-9f;
            o.hot_row_iterations = 0;  // its trigger reads the certificate
            for (const int iterations : {40, 120}) {
                o.max_iterations = iterations;
                o.dual_repair_trigger = 0.f;
                const TvInpaintResult own = TvInpainter(o).Inpaint(img, pr.known, p.g);
                o.dual_repair_trigger = 1e15f;
                const TvInpaintResult repaired = TvInpainter(o).Inpaint(img, pr.known, p.g);
                EXPECT_EQ(MaxAbsDiff(own.image, repaired.image), 0.0) << iterations;
                EXPECT_EQ(own.energy, repaired.energy);
                std::vector<cv::Mat1f> out;
                cv::split(repaired.image, out);
                // E(ref) >= min E: the error against it is at most the error against min E.
                const double error = energy(out) - energy(ref);
                std::printf("%s, %d ch, %d iterations: gap own %.3e repaired %.3e, error %.3e\n",
                            data ? "data" : "hard", channels, iterations, own.gap, repaired.gap,
                            error);
                EXPECT_LE(error, repaired.gap) << iterations;
                EXPECT_LT(repaired.gap, (channels == 1 ? 0.5 : 1.0) * own.gap) << iterations;
            }
        }
    }
}

// Local refinement (hot_row_iterations): one component made of thin dropouts across the whole
// image, which converge within a few dozen iterations, and a blob across a weak vertical colour
// edge, where the cut converges slowly. Late in the solve the gap sits in the blob's rows; with
// the refinement those rows iterate on their own, and the band meets the gap sooner. Either way
// the certificate bounds the energy error against the oracle, and the thread count changes
// nothing. With an edge weight of 0.01 the third pass refines rows the second refined (a pass
// twice as long).
struct WeakEdgeProblem {
    cv::Mat1f f, g;
    cv::Mat1b known;
    testing::ReferenceTvProblem pr;
    explicit WeakEdgeProblem(float edge_weight = 0.05f) {
        const int W = 96, H = 100;
        f.create(H, W);
        for (int y = 0; y < H; ++y) {
            for (int x = 0; x < W; ++x) f(y, x) = (x < W / 2 ? 1.f : 3.f) + 0.004f * y + 0.002f * x;
        }
        g = cv::Mat1f(H, W, 1.f);
        g.col(W / 2 - 1) = edge_weight;  // the weak edge: differences from column 47 to 48
        cv::Mat1b hole = cv::Mat1b::zeros(H, W);
        for (int y = 4; y <= 60; y += 8) hole(cv::Rect(3, y, W - 6, 2)) = 255;
        hole(cv::Rect(3, 4, 2, 80)) = 255;
        hole(cv::Rect(3, 80, W / 2, 2)) = 255;
        cv::ellipse(hole, {W / 2, 82}, {12, 9}, 0, 0, 360, 255, -1);
        known = hole == 0;
        pr.f = {f};
        pr.known = known;
        pr.g = g;
        pr.alpha = 0.02f;
    }
};

// The third certificate, the dual the primal iterate defines (repaired): where a batch stops on
// it, the reported gap still bounds the energy error against the oracle's minimiser. (Found by
// scanning seeds: in these two random problems a batch meets the tolerance on it.)
TEST(TvInpaint, ThePrimalIteratesDualBoundsTheEnergyErrorWhereItCertifies) {
    for (const auto& [seed, tol] : {std::pair<unsigned, float>{24, 1e-3f}, {23, 3e-4f}}) {
        SCOPED_TRACE("seed " + std::to_string(seed));
        std::mt19937 rng(seed);
        const cv::Mat1f f = RandomImage(120, 90, &rng);
        const cv::Mat1b hole = RandomHoles(120, 90, &rng, 30);
        cv::Mat1f g(f.size());
        std::uniform_real_distribution<float> ug(0.f, 1.f);
        for (float& v : g) v = ug(rng);
        TvInpaintOptions o;
        o.huber_alpha = 0.02f;
        o.gap_tolerance = tol;
        o.max_iterations = 5000;
        const TvInpaintResult r = TvInpainter(o).Inpaint(f, hole == 0, g);
        ASSERT_TRUE(r.converged);
        EXPECT_GT(r.primal_certified, 0);
        testing::ReferenceTvProblem pr;
        pr.f = {f};
        pr.known = hole == 0;
        pr.g = g;
        pr.alpha = o.huber_alpha;
        // E(ref) >= min E (the errors agree to four digits with a 20 000-iteration oracle).
        const std::vector<cv::Mat1f> ref = testing::ReferenceTvSolve(pr, 4000, 0.35f, 0.35f);
        const double min_energy = ImageEnergy(ref, g, pr.alpha);
        const double error = ImageEnergy({cv::Mat1f(r.image)}, g, pr.alpha) - min_energy;
        std::printf("seed %u: %d iterations, gap %.3e, energy error %.3e\n", seed, r.iterations,
                    r.gap, error);
        EXPECT_LE(error, r.gap + 1e-8 * min_energy);  // (float rounding of the gap's sums)
    }
}

TEST(TvInpaint, HotRowRefinementMeetsTheGapSoonerAndStaysCertified) {
    for (const float edge_weight : {0.05f, 0.01f}) {
        SCOPED_TRACE("edge weight " + std::to_string(edge_weight));
        const WeakEdgeProblem p(edge_weight);
        // (Its energy errors below agree to four digits with a 20 000-iteration oracle's.)
        const std::vector<cv::Mat1f> ref = testing::ReferenceTvSolve(p.pr, 8000, 0.35f, 0.35f);
        const double min_energy = ImageEnergy(ref, p.g, p.pr.alpha);
        TvInpaintOptions o;
        o.huber_alpha = p.pr.alpha;
        o.max_iterations = 20000;
        o.gap_tolerance = 1e-4f;
        o.parallel_min_pixels = 64;  // span-parallel loops, chunked refinement
        TvInpaintResult on, off;
        {
            o.hot_row_iterations = 0;
            off = TvInpainter(o).Inpaint(p.f, p.known, p.g);
            o.hot_row_iterations = TvInpaintOptions().hot_row_iterations;
            on = TvInpainter(o).Inpaint(p.f, p.known, p.g);
        }
        std::printf(
            "off: %d iterations, gap %.3e, passes %d; on: %d iterations, gap %.3e, passes %d\n",
            off.iterations, off.gap, off.hot_row_passes, on.iterations, on.gap, on.hot_row_passes);
        for (const TvInpaintResult* r : {&off, &on}) {
            ASSERT_TRUE(r->converged);
            std::vector<cv::Mat1f> out = {cv::Mat1f(r->image)};
            const double error = ImageEnergy(out, p.g, p.pr.alpha) - min_energy;
            std::printf("energy error %.3e, gap %.3e, energy %.4e, max |u - u*| %.3e\n", error,
                        r->gap, min_energy, MaxAbsDiff(out[0], ref[0]));
            EXPECT_LE(error, r->gap + 1e-8 * min_energy);  // (float rounding of the gap's sums)
        }
        EXPECT_EQ(off.hot_row_passes, 0);
        EXPECT_GT(on.hot_row_passes, 0);
        EXPECT_LT(on.iterations, off.iterations);
        ExpectSameSolve(InpaintOn(1, o, p.f, p.known, p.g), on);
    }
}

// The coarse-to-fine warm start keeps results independent of the thread count.
TEST(TvInpaint, CoarseToFineOneAndTwoThreadsIdentical) {
    std::mt19937 rng(330);
    const cv::Mat1f f = RandomImage(160, 120, &rng);
    const cv::Mat1b hole = RandomHoles(160, 120, &rng, 40);
    cv::Mat1f g(f.size());
    std::uniform_real_distribution<float> ug(0.f, 1.f);
    for (float& v : g) v = ug(rng);
    for (int variant = 0; variant < 2; ++variant) {
        TvInpaintOptions o;
        o.huber_alpha = 0.02f;
        o.parallel_min_pixels = variant == 0 ? 64 : 16384;  // span-parallel loops or not
        o.batch_variables = 64;
        o.warm_start = TvWarmStart::kCoarseToFine;
        o.coarse_min_variables = 16;
        SCOPED_TRACE("variant " + std::to_string(variant));
        ExpectSameSolve(InpaintOn(1, o, f, hole == 0, g), InpaintOn(2, o, f, hole == 0, g));
    }
}

TEST(TvInpaint, CoarseToFineOptionsValidated) {
    TvInpaintOptions o;
    o.coarse_min_variables = 0;
    EXPECT_THROW(TvInpainter{o}, InvalidArgument);
    o = TvInpaintOptions();
    o.coarse_min_size_px = 1;
    EXPECT_THROW(TvInpainter{o}, InvalidArgument);
    EXPECT_EQ(ToString(TvWarmStart::kCoarseToFine), "coarse-to-fine");
}

TEST(TvInpaint, ReportsTheGapAndStopsAtTheTolerance) {
    std::mt19937 rng(13);
    const cv::Mat1f f = RandomImage(64, 48, &rng);
    const cv::Mat1b hole = RandomHoles(64, 48, &rng, 8);
    TvInpaintOptions o;
    o.huber_alpha = 0.02f;
    o.gap_tolerance = 1e-3f;
    o.max_iterations = 5000;
    const TvInpaintResult r = TvInpainter(o).Inpaint(f, hole == 0);
    EXPECT_TRUE(r.converged);
    EXPECT_LE(r.relative_gap, 1e-3);
    EXPECT_GE(r.gap, 0.0);
    o.gap_tolerance = 0.f;
    o.max_iterations = 3;
    const TvInpaintResult s = TvInpainter(o).Inpaint(f, hole == 0);
    EXPECT_EQ(s.iterations, 3);
    EXPECT_FALSE(s.converged);
    // Continuing lowers the energy towards the converged one (the gap bounds the distance).
    EXPECT_GE(s.energy + 1e-9, r.energy - r.gap);
    // A stopping test that never comes before max_iterations: the last iteration is one.
    o.check_every = std::numeric_limits<int>::max();
    o.max_iterations = 7;
    const TvInpaintResult once = TvInpainter(o).Inpaint(f, hole == 0);
    EXPECT_EQ(once.iterations, 7);
    EXPECT_GT(once.gap, 0.0);
}

// Directional weights (g_x, g_y per pixel, CV_32FC2): the band solver, its one-pixel solves
// and both step rules reach the q-form oracle's minimiser, which shares no code with the p = g q
// form and its ellipse.
TEST(TvInpaintDirectional, NarrowBandEqualsFullImageOracle) {
    for (unsigned seed = 300; seed < 303; ++seed) ExpectBandEqualsOracle(seed, true);
}

// g_x = g_y = g as two channels is the one-weight model: the same minimiser, one channel and
// three coupled channels, with the data term too.
TEST(TvInpaintDirectional, EqualDirectionsAreTheOneWeightModel) {
    const RandomProblem p(60, 40, 10, 21);
    cv::Mat2f g2;
    cv::merge(std::vector<cv::Mat1f>{p.g, p.g}, g2);
    std::mt19937 rng(5);
    std::vector<cv::Mat1f> ch = {p.f, RandomImage(60, 40, &rng), RandomImage(60, 40, &rng)};
    cv::Mat3f f3;
    cv::merge(ch, f3);
    for (const float lambda : {0.f, 5.f}) {
        TvInpaintOptions o = Tight(0.05f);
        o.lambda = lambda;
        o.gap_tolerance = 1e-6f;
        o.max_iterations = 50000;
        for (const cv::Mat& f : {cv::Mat(p.f), cv::Mat(f3)}) {
            TvInpainter a(o), b(o);
            const TvInpaintResult one = a.Inpaint(f, p.known, p.g);
            const TvInpaintResult two = b.Inpaint(f, p.known, g2);
            EXPECT_TRUE(one.converged && two.converged);
            EXPECT_LT(MaxAbsDiff(one.image, two.image), 1e-4)
                << f.channels() << " channels, lambda " << lambda;
            EXPECT_NEAR(one.energy, two.energy, 1e-4 * one.energy);
        }
    }
}

// Horizontal stripes make every vertical colour difference large, so one weight per pixel is
// at its floor everywhere and the fill is the unweighted one (it clips the block's corner);
// with a weight per direction only the x differences across the block's vertical colour edge
// are cheap, and the cut follows the block's edges.
TEST(TvInpaintDirectional, StripesLeaveTheVerticalEdgeToTheXWeights) {
    StepScene s = MakeStep();
    for (int y = 0; y < s.color.rows; ++y) {
        for (int x = 0; x < s.color.cols; ++x) {
            const int d = y % 2 ? 50 : -50;
            const cv::Vec3b c = s.color(y, x);
            s.color(y, x) =
                cv::Vec3b(cv::saturate_cast<uchar>(c[0] + d), cv::saturate_cast<uchar>(c[1] + d),
                          cv::saturate_cast<uchar>(c[2] + d));
        }
    }
    TvInpainter tv(Tight(0.f));
    const cv::Mat1f dir = tv.RestoreDepth(s.depth_in, ComputeDirectionalEdgeWeights(s.color)).image;
    const cv::Mat1f pix = tv.RestoreDepth(s.depth_in, ComputeEdgeWeights(s.color)).image;
    int wrong_dir = 0, wrong_pix = 0;
    for (int y = 0; y < s.hole.rows; ++y) {
        for (int x = 0; x < s.hole.cols; ++x) {
            if (!s.hole(y, x) || (x == 19 && y == 14)) continue;  // the corner pixel: between
            wrong_dir += std::abs(dir(y, x) - s.depth_gt(y, x)) > 0.05f;
            wrong_pix += std::abs(pix(y, x) - s.depth_gt(y, x)) > 0.05f;
        }
    }
    EXPECT_EQ(wrong_dir, 0);
    EXPECT_GT(wrong_pix, 10);
}

// (g_x, g_y) uniform in [lo, 1).
cv::Mat2f RandomDirectionalWeights(cv::Size size, unsigned seed, float lo) {
    cv::Mat2f g(size);
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> ug(lo, 1.f);
    for (cv::Vec2f& v : g) v = cv::Vec2f(ug(rng), ug(rng));
    return g;
}

TEST(TvInpaintDirectional, OneAndTwoThreadsIdentical) {
    const RandomProblem p(160, 120, 40, 13);
    const cv::Mat2f g2 = RandomDirectionalWeights(p.g.size(), 3, 0.f);
    TvInpaintOptions o;
    o.huber_alpha = 0.1f;
    o.parallel_min_pixels = 64;
    o.batch_variables = 64;
    ExpectSameSolve(InpaintOn(1, o, p.f, p.known, g2), InpaintOn(2, o, p.f, p.known, g2));
}

TEST(TvInpaintDirectional, BadWeightsRejectedWithClearMessage) {
    std::mt19937 rng(2);
    const cv::Mat1f f = RandomImage(12, 8, &rng);
    const cv::Mat1b known = RandomHoles(12, 8, &rng, 2) == 0;
    TvInpainter tv;
    try {
        tv.Inpaint(f, known, cv::Mat3f(f.size(), cv::Vec3f(1, 1, 1)));
        ADD_FAILURE() << "three-channel weights accepted";
    } catch (const InvalidArgument& e) {
        EXPECT_NE(std::string(e.what()).find("CV_32FC2"), std::string::npos) << e.what();
    }
    cv::Mat2f g(f.size(), cv::Vec2f(1, 1));
    g(3, 5)[1] = -0.5f;
    try {
        tv.Inpaint(f, known, g);
        ADD_FAILURE() << "negative weight accepted";
    } catch (const InvalidArgument& e) {
        EXPECT_NE(std::string(e.what()).find("(u=5, v=3) (y) is -0.5"), std::string::npos)
            << e.what();
    }
    g(3, 5)[1] = std::numeric_limits<float>::quiet_NaN();
    EXPECT_THROW(tv.Inpaint(f, known, g), InvalidArgument);
}

// The coarse-to-fine start with directional weights (downsampled per direction) reaches the
// same minimiser.
TEST(TvInpaintDirectional, CoarseToFineReachesTheSameMinimiser) {
    const RandomProblem p(96, 64, 8, 31);
    const cv::Mat2f g2 = RandomDirectionalWeights(p.g.size(), 8, 0.2f);
    TvInpaintOptions o = Tight(0.05f);
    o.gap_tolerance = 1e-6f;
    o.max_iterations = 50000;
    TvInpainter plain(o);
    o.warm_start = TvWarmStart::kCoarseToFine;
    o.coarse_min_variables = 16;
    o.coarse_min_size_px = 8;
    TvInpainter coarse(o);
    const TvInpaintResult a = plain.Inpaint(p.f, p.known, g2);
    const TvInpaintResult b = coarse.Inpaint(p.f, p.known, g2);
    EXPECT_TRUE(a.converged && b.converged);
    EXPECT_LT(MaxAbsDiff(a.image, b.image), 1e-3);
}

}  // namespace
}  // namespace vantage
