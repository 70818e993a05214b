// Connected components of the inpainting variables against OpenCV's labelling (the oracle).

#include "dibr/internal/components.h"

#include <gtest/gtest.h>
#include <tbb/task_arena.h>

#include <map>
#include <opencv2/imgproc.hpp>
#include <random>

namespace vantage {
namespace {

// Expects comps to partition the variables (unknown pixels, or within ring_px of one) as
// OpenCV's 8-connected labelling does, numbered in raster order of each component's first
// pixel, with OpenCV's boxes and areas; and the runs to cover exactly the variables.
void ExpectSameAsOpenCv(const cv::Mat1b& known, int ring_px, const dibr_internal::Components& c) {
    cv::Mat1b vars = known == 0;
    if (ring_px > 0) {
        cv::dilate(
            vars, vars,
            cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * ring_px + 1, 2 * ring_px + 1)));
    }
    cv::Mat1i ref;
    cv::Mat stats, centroids;
    const int n = cv::connectedComponentsWithStats(vars, ref, stats, centroids, 8, CV_32S) - 1;
    ASSERT_EQ(static_cast<int>(c.boxes.size()), n);
    ASSERT_EQ(static_cast<int>(c.areas.size()), n);
    ASSERT_EQ(c.labels.size(), known.size());
    // The bijection between OpenCV's labels and ours, and the raster order of first pixels.
    std::map<int, int> ours_of_ref;
    int next = 1;
    for (int y = 0; y < known.rows; ++y) {
        for (int x = 0; x < known.cols; ++x) {
            const int r = ref(y, x), o = c.labels(y, x);
            ASSERT_EQ(r == 0, o == 0) << "(" << x << ", " << y << ")";
            if (r == 0) continue;
            const auto [it, inserted] = ours_of_ref.emplace(r, o);
            if (inserted) {
                ASSERT_EQ(o, next) << "first pixel of a component at (" << x << ", " << y << ")";
                ++next;
            }
            ASSERT_EQ(it->second, o) << "(" << x << ", " << y << ")";
        }
    }
    for (const auto& [r, o] : ours_of_ref) {
        const int* s = stats.ptr<int>(r);
        EXPECT_EQ(c.boxes[o - 1], cv::Rect(s[cv::CC_STAT_LEFT], s[cv::CC_STAT_TOP],
                                           s[cv::CC_STAT_WIDTH], s[cv::CC_STAT_HEIGHT]));
        EXPECT_EQ(c.areas[o - 1], s[cv::CC_STAT_AREA]);
    }
    // Runs: in raster order, maximal, each with its component's label.
    cv::Mat1i from_runs = cv::Mat1i::zeros(known.size());
    ASSERT_EQ(c.run_label.size(), c.runs.size());
    for (std::size_t k = 0; k < c.runs.size(); ++k) {
        const dibr_internal::Run& q = c.runs[k];
        ASSERT_LE(q.x0, q.x1);
        if (k > 0) {
            const dibr_internal::Run& p = c.runs[k - 1];
            EXPECT_TRUE(p.y < q.y || (p.y == q.y && p.x1 + 1 < q.x0)) << "run " << k;
        }
        for (int x = q.x0; x <= q.x1; ++x) from_runs(q.y, x) = c.run_label[k] + 1;
    }
    EXPECT_EQ(cv::countNonZero(from_runs != c.labels), 0);
    for (int y = 0; y < known.rows; ++y) {
        for (int k = c.row_runs[y]; k < c.row_runs[y + 1]; ++k) EXPECT_EQ(c.runs[k].y, y);
    }
}

TEST(Components, RandomMasksMatchOpenCvsLabelling) {
    std::mt19937 rng(7);
    for (int trial = 0; trial < 44; ++trial) {
        SCOPED_TRACE(trial);
        // Widths around the 8- and 16-pixel words the row scan skips, odd sizes, densities from
        // sparse to mostly unknown (diagonal contacts, U shapes, long runs); the last trials
        // large enough for the rows to be scanned and labelled in parallel.
        std::uniform_int_distribution<int> wd(1, 70), hd(1, 40);
        const bool large = trial >= 40;
        const int W = large ? 301 + trial : wd(rng), H = large ? 233 : hd(rng);
        const double p = std::uniform_real_distribution<double>(0.02, 0.9)(rng);
        std::bernoulli_distribution unknown(p);
        cv::Mat1b known(H, W);
        for (auto& v : known) v = unknown(rng) ? 0 : (trial % 2 ? 255 : 1);
        dibr_internal::Components c;
        dibr_internal::FindComponents(known, 0, &c);
        ExpectSameAsOpenCv(known, 0, c);
        dibr_internal::FindComponents(known, 2, &c);  // reused output, with a data ring
        ExpectSameAsOpenCv(known, 2, c);
        dibr_internal::FindComponents(known, 0, &c);  // fewer variables: the ring's are cleared
        ExpectSameAsOpenCv(known, 0, c);
    }
}

TEST(Components, ShapesThatJoinLateAndTouchDiagonally) {
    // A U whose arms join at the bottom (the right arm's first run comes later than the left's
    // but must take its label), a diagonal chain (8-connected), a spiral, and pixels at the
    // image corners.
    cv::Mat1b known(24, 33, std::uint8_t{255});
    for (int y = 1; y < 10; ++y) known(y, 2) = known(y, 9) = 0;
    for (int x = 2; x <= 9; ++x) known(10, x) = 0;
    for (int k = 0; k < 8; ++k) known(2 + k, 14 + k) = 0;
    cv::Mat1b spiral = cv::Mat1b::zeros(known.size());
    const std::vector<cv::Point> pts = {{24, 12}, {31, 12}, {31, 22}, {16, 22}, {16, 14},
                                        {28, 14}, {28, 20}, {19, 20}, {19, 16}, {25, 16}};
    for (std::size_t k = 0; k + 1 < pts.size(); ++k) cv::line(spiral, pts[k], pts[k + 1], 255);
    known.setTo(0, spiral);
    known(0, 0) = known(0, 32) = known(23, 0) = known(23, 32) = 0;
    dibr_internal::Components c;
    dibr_internal::FindComponents(known, 0, &c);
    ExpectSameAsOpenCv(known, 0, c);
    // Corners (0, 0) and (32, 0), the U, the chain, the spiral with corner (32, 23) (diagonal to
    // the spiral's (31, 22)), corner (0, 23).
    EXPECT_EQ(c.boxes.size(), 6u);
    dibr_internal::FindComponents(cv::Mat1b(5, 9, std::uint8_t{255}), 0, &c);
    EXPECT_TRUE(c.boxes.empty());
    EXPECT_EQ(cv::countNonZero(c.labels), 0);
    dibr_internal::FindComponents(cv::Mat1b::zeros(5, 9), 0, &c);
    ASSERT_EQ(c.boxes.size(), 1u);
    EXPECT_EQ(c.areas[0], 45);
}

TEST(Components, ShapesThatJoinAcrossTheHalvesOfALargeImage) {
    // Large enough for the two halves of the rows to be joined in parallel (rows 0-119 and
    // 120-239, then the seam): a U whose arms lie in both halves and join only in the lower one,
    // an inverted U whose arms join only in the upper one, a diagonal chain that crosses the seam
    // between rows 119 and 120, and a run of the seam's lower row that touches two upper
    // components through its ends alone.
    cv::Mat1b known(240, 320, std::uint8_t{255});
    for (int y = 10; y <= 200; ++y) known(y, 20) = known(y, 60) = 0;
    for (int x = 20; x <= 60; ++x) known(200, x) = 0;
    for (int y = 30; y <= 230; ++y) known(y, 100) = known(y, 140) = 0;
    for (int x = 100; x <= 140; ++x) known(30, x) = 0;
    for (int k = 0; k < 40; ++k) known(100 + k, 180 + k) = 0;
    known(119, 240) = known(119, 250) = 0;
    for (int x = 241; x <= 249; ++x) known(120, x) = 0;
    dibr_internal::Components c;
    dibr_internal::FindComponents(known, 0, &c);
    ExpectSameAsOpenCv(known, 0, c);
    EXPECT_EQ(c.boxes.size(), 4u);
    // The same with one thread.
    tbb::task_arena one(1);
    dibr_internal::Components serial;
    one.execute([&] { dibr_internal::FindComponents(known, 0, &serial); });
    EXPECT_EQ(serial.run_label, c.run_label);
    EXPECT_EQ(cv::countNonZero(serial.labels != c.labels), 0);
}

}  // namespace
}  // namespace vantage
