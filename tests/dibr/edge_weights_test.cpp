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

}  // namespace
}  // namespace vantage
