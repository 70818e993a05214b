#include "datasets/types.h"

#include <gtest/gtest.h>

namespace vantage {
namespace {

TEST(PinholeIntrinsics, ProjectUnprojectRoundTrip) {
    const PinholeIntrinsics K{525.f, 520.f, 319.5f, 239.5f, 640, 480};
    const Eigen::Vector3f p = K.Unproject(100.25f, 37.5f, 2.5f);
    EXPECT_FLOAT_EQ(p.z(), 2.5f);
    const Eigen::Vector2f uv = K.Project(p);
    EXPECT_NEAR(uv.x(), 100.25f, 1e-4f);
    EXPECT_NEAR(uv.y(), 37.5f, 1e-4f);
    // The principal point looks straight ahead.
    const Eigen::Vector3f c = K.Unproject(319.5f, 239.5f, 1.f);
    EXPECT_FLOAT_EQ(c.x(), 0.f);
    EXPECT_FLOAT_EQ(c.y(), 0.f);
}

TEST(PinholeIntrinsics, PixelCentreConventionAndScaling) {
    const PinholeIntrinsics K{500.f, 500.f, 319.5f, 239.5f, 640, 480};
    EXPECT_TRUE(K.Contains(-0.5f, -0.5f));
    EXPECT_FALSE(K.Contains(639.5f, 0.f));
    const PinholeIntrinsics H = K.Scaled(0.5);
    EXPECT_EQ(H.width, 320);
    EXPECT_EQ(H.height, 240);
    EXPECT_FLOAT_EQ(H.fx, 250.f);
    // The image centre stays the image centre: (319.5 + 0.5) / 2 - 0.5 = 159.5.
    EXPECT_FLOAT_EQ(H.cx, 159.5f);
    EXPECT_FLOAT_EQ(H.cy, 119.5f);
}

TEST(PinholeIntrinsics, ValidateRejectsBadCameras) {
    EXPECT_NO_THROW((PinholeIntrinsics{1.f, 1.f, 0.f, 0.f, 1, 1}.Validate()));
    EXPECT_THROW((PinholeIntrinsics{0.f, 1.f, 0.f, 0.f, 1, 1}.Validate()), InvalidArgument);
    EXPECT_THROW((PinholeIntrinsics{1.f, -1.f, 0.f, 0.f, 1, 1}.Validate()), InvalidArgument);
    EXPECT_THROW((PinholeIntrinsics{NAN, 1.f, 0.f, 0.f, 1, 1}.Validate()), InvalidArgument);
    EXPECT_THROW((PinholeIntrinsics{1.f, 1.f, INFINITY, 0.f, 1, 1}.Validate()), InvalidArgument);
    EXPECT_THROW((PinholeIntrinsics{1.f, 1.f, 0.f, 0.f, 0, 1}.Validate()), InvalidArgument);
}

TEST(ValidDepth, ZeroNegativeNanInfAreInvalid) {
    EXPECT_TRUE(IsValidDepth(0.5f));
    EXPECT_FALSE(IsValidDepth(0.f));
    EXPECT_FALSE(IsValidDepth(-1.f));
    EXPECT_FALSE(IsValidDepth(NAN));
    EXPECT_FALSE(IsValidDepth(INFINITY));
}

TEST(ValidatePose, RejectsNonRigid) {
    Pose p = Pose::Identity();
    EXPECT_NO_THROW(ValidatePose(p, "p"));
    p.linear() *= 1.1;
    EXPECT_THROW(ValidatePose(p, "p"), InvalidArgument);
    Pose r = Pose::Identity();
    r.linear()(0, 0) = -1;  // a reflection
    EXPECT_THROW(ValidatePose(r, "r"), InvalidArgument);
    Pose n = Pose::Identity();
    n.translation().x() = NAN;
    EXPECT_THROW(ValidatePose(n, "n"), InvalidArgument);
}

TEST(IoError, MessageNamesFileAndLine) {
    const IoError e("a/b.txt", 12, "bad");
    EXPECT_STREQ(e.what(), "a/b.txt:12: bad");
    EXPECT_EQ(e.line(), 12);
    EXPECT_STREQ(IoError("c.png", "gone").what(), "c.png: gone");
}

}  // namespace
}  // namespace vantage
