#include "dibr/tgv_inpaint.h"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

namespace vantage {
namespace {

// A slanted plane (linear ramp in depth) with holes, one touching the image border.
struct Ramp {
    cv::Mat1f gt, in;
    cv::Mat1b hole;
};
Ramp MakeRamp() {
    Ramp r;
    r.gt.create(48, 64);
    for (int y = 0; y < 48; ++y) {
        for (int x = 0; x < 64; ++x) r.gt(y, x) = 1.5f + 0.015f * x + 0.008f * y;
    }
    r.hole = cv::Mat1b::zeros(48, 64);
    cv::circle(r.hole, {24, 22}, 8, 255, -1);
    cv::rectangle(r.hole, cv::Rect(56, 10, 8, 12), 255, -1);  // reaches the right border
    r.in = r.gt.clone();
    r.in.setTo(0.f, r.hole);
    return r;
}

double MaxErr(const cv::Mat& a, const cv::Mat1f& b, const cv::Mat1b& mask) {
    cv::Mat1f d = cv::abs(cv::Mat1f(a) - b);
    double m = 0;
    cv::minMaxLoc(d, nullptr, &m, nullptr, nullptr, mask);
    return m;
}

TEST(TgvInpaint, RampRecoveredWhereTvStaircases) {
    const Ramp r = MakeRamp();
    TgvInpaintOptions o;
    o.max_iterations = 20000;
    o.change_tolerance = 1e-8f;
    TgvInpainter tgv(o);
    const TgvInpaintResult res = tgv.RestoreDepth(r.in);
    const double tgv_err = MaxErr(res.image, r.gt, r.hole);
    TvInpaintOptions t;
    t.max_iterations = 20000;
    t.gap_tolerance = 1e-7f;
    const double tv_err = MaxErr(TvInpainter(t).RestoreDepth(r.in).image, r.gt, r.hole);
    RecordProperty("tgv_max_error_m", std::to_string(tgv_err));
    RecordProperty("tv_max_error_m", std::to_string(tv_err));
    EXPECT_LT(tgv_err, 1e-3);
    EXPECT_GT(tv_err, 10 * tgv_err);  // TV continues the border hole flat (a staircase)
    EXPECT_GT(res.components, 0);
}

TEST(TgvInpaint, KnownPixelsUnchangedAndOptionsChecked) {
    const Ramp r = MakeRamp();
    TgvInpaintOptions o;
    o.max_iterations = 200;
    const TgvInpaintResult res = TgvInpainter(o).RestoreDepth(r.in);
    const cv::Mat1f out = res.image;
    for (int y = 0; y < 48; ++y) {
        for (int x = 0; x < 64; ++x) {
            if (!r.hole(y, x)) {
                ASSERT_EQ(out(y, x), r.in(y, x));
            }
        }
    }
    TgvInpaintOptions bad;
    bad.tau = 0.3f;
    bad.sigma = 0.3f;  // tau sigma 12 = 1.08
    EXPECT_THROW(TgvInpainter{bad}, InvalidArgument);
    bad = TgvInpaintOptions();
    bad.alpha0 = 0;
    EXPECT_THROW(TgvInpainter{bad}, InvalidArgument);
    cv::Mat1f nan = r.in.clone();
    nan(1, 1) = NAN;
    EXPECT_THROW(TgvInpainter().RestoreDepth(nan), InvalidArgument);
}

}  // namespace
}  // namespace vantage
