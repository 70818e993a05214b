#include "dibr/edge_weights.h"

#include <gtest/gtest.h>

namespace vantage {
namespace {

TEST(EdgeWeights, OneOnUniformColourLowAcrossAnEdge) {
    ColorImage c(10, 12, cv::Vec3b(90, 120, 30));
    for (int y = 0; y < 10; ++y) {
        for (int x = 6; x < 12; ++x) c(y, x) = cv::Vec3b(20, 200, 160);
    }
    for (EdgeWeightKind kind : {EdgeWeightKind::kRational, EdgeWeightKind::kExponential}) {
        EdgeWeightOptions o;
        o.kind = kind;
        o.min_weight = 0.f;  // the law itself, without the default floor
        const cv::Mat1f g = ComputeEdgeWeights(c, o);
        EXPECT_FLOAT_EQ(g(4, 2), 1.f);
        EXPECT_FLOAT_EQ(g(4, 9), 1.f);
        EXPECT_LT(g(4, 5), 0.01f);  // the forward difference at x = 5 crosses the edge
        EXPECT_FLOAT_EQ(g(4, 6), 1.f);
    }
    // Rational law value: one channel jumps by 24 levels -> |grad I|^2 = 24^2 / 3.
    ColorImage d(4, 4, cv::Vec3b(0, 0, 0));
    d(1, 2) = cv::Vec3b(24, 0, 0);
    EdgeWeightOptions o;
    o.s = 8.f;
    EXPECT_NEAR(ComputeEdgeWeights(d, o)(1, 1), 1.0 / (1.0 + 192.0 / 64.0), 1e-6);
    o.min_weight = 0.5f;
    EXPECT_FLOAT_EQ(ComputeEdgeWeights(d, o)(1, 1), 0.5f);
}

TEST(EdgeWeights, DefaultFloorHoldsAcrossStrongEdgesOnly) {
    // Black | white: the rational law gives 1 / (1 + 255^2 / 64) ~ 9.7e-4 at the edge node.
    ColorImage c(6, 8, cv::Vec3b(0, 0, 0));
    for (int y = 0; y < 6; ++y) {
        for (int x = 4; x < 8; ++x) c(y, x) = cv::Vec3b(255, 255, 255);
    }
    c(2, 1) = cv::Vec3b(8, 8, 8);  // a weak edge: 1 / (1 + 64 / 64) = 0.5, above the floor
    const EdgeWeightOptions o;
    ASSERT_GT(o.min_weight, 0.f);
    const cv::Mat1f g = ComputeEdgeWeights(c, o);
    EXPECT_FLOAT_EQ(g(3, 3), o.min_weight);
    EXPECT_NEAR(g(2, 0), 0.5f, 1e-6f);
    EXPECT_FLOAT_EQ(g(4, 5), 1.f);
    EdgeWeightOptions none = o;
    none.min_weight = 0.f;
    EXPECT_NEAR(ComputeEdgeWeights(c, none)(3, 3), 1.0 / (1.0 + 255.0 * 255.0 / 64.0), 1e-7);
}

TEST(EdgeWeights, OptionsValidated) {
    EdgeWeightOptions o;
    o.s = 0;
    EXPECT_THROW(ComputeEdgeWeights(ColorImage(2, 2), o), InvalidArgument);
    o = EdgeWeightOptions();
    o.min_weight = 2;
    EXPECT_THROW(o.Validate(), InvalidArgument);
    EXPECT_THROW(ComputeEdgeWeights(ColorImage()), InvalidArgument);
    EXPECT_EQ(ParseEdgeWeightKind(ToString(EdgeWeightKind::kExponential)),
              EdgeWeightKind::kExponential);
    EXPECT_THROW(ParseEdgeWeightKind("gauss"), InvalidArgument);
}

// g_x from the colour difference to the right only, g_y from the one below only, with the law
// and floor of ComputeEdgeWeights; 1 where the difference leaves the image.
TEST(EdgeWeights, DirectionalWeightsTakeEachDifferenceAlone) {
    ColorImage c(6, 8, cv::Vec3b(0, 0, 0));
    c(2, 4) = cv::Vec3b(24, 0, 0);  // |difference|^2 / 3 = 192 to its left and upper neighbours
    EdgeWeightOptions o;
    o.s = 8.f;
    o.min_weight = 0.f;
    const cv::Mat2f g = ComputeDirectionalEdgeWeights(c, o);
    const float w = 1.f / (1.f + 192.f / 64.f);
    EXPECT_FLOAT_EQ(g(2, 3)[0], w);    // x difference (2,3) -> (2,4)
    EXPECT_FLOAT_EQ(g(2, 3)[1], 1.f);  // y difference (2,3) -> (3,3): uniform
    EXPECT_FLOAT_EQ(g(1, 4)[1], w);    // y difference (1,4) -> (2,4)
    EXPECT_FLOAT_EQ(g(1, 4)[0], 1.f);
    EXPECT_FLOAT_EQ(g(2, 4)[0], w);  // (2,4) -> (2,5)
    EXPECT_FLOAT_EQ(g(2, 4)[1], w);  // (2,4) -> (3,4)
    // One weight per pixel at (2,3) takes both differences: the x one is large.
    EXPECT_FLOAT_EQ(ComputeEdgeWeights(c, o)(2, 3), w);
    for (int y = 0; y < 6; ++y) EXPECT_FLOAT_EQ(g(y, 7)[0], 1.f);  // last column
    for (int x = 0; x < 8; ++x) EXPECT_FLOAT_EQ(g(5, x)[1], 1.f);  // last row
    o.min_weight = 0.5f;
    EXPECT_FLOAT_EQ(ComputeDirectionalEdgeWeights(c, o)(2, 3)[0], 0.5f);
    o.per_direction = true;
    EXPECT_EQ(ComputeTvWeights(c, o).type(), CV_32FC2);
    o.per_direction = false;
    EXPECT_EQ(ComputeTvWeights(c, o).type(), CV_32FC1);
    EXPECT_THROW(ComputeDirectionalEdgeWeights(ColorImage(), o), InvalidArgument);
}

}  // namespace
}  // namespace vantage
