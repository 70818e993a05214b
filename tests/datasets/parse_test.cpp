#include "datasets/internal/parse.h"

#include <gtest/gtest.h>

#include "tests/support/temp_dir.h"

namespace vantage::internal {
namespace {

TEST(ParseSeconds, ExactNanoseconds) {
    Timestamp t = 0;
    ASSERT_TRUE(ParseSecondsToNanos("1305031102.175304", &t));
    EXPECT_EQ(t, 1305031102175304000LL);
    ASSERT_TRUE(ParseSecondsToNanos("0.000000001", &t));
    EXPECT_EQ(t, 1);
    ASSERT_TRUE(ParseSecondsToNanos("12", &t));
    EXPECT_EQ(t, 12'000'000'000LL);
    ASSERT_TRUE(ParseSecondsToNanos(".5", &t));
    EXPECT_EQ(t, 500'000'000LL);
    ASSERT_TRUE(ParseSecondsToNanos("-1.5", &t));
    EXPECT_EQ(t, -1'500'000'000LL);
    ASSERT_TRUE(ParseSecondsToNanos("1.1234567890", &t));  // trailing zero below 1 ns is fine
    EXPECT_EQ(t, 1'123'456'789LL);
}

TEST(ParseSeconds, RejectsMalformed) {
    Timestamp t = 0;
    for (const char* bad : {"", ".", "abc", "1.2.3", "1e9", "12s", "1.0000000001", "nan",
                            "99999999999"}) {
        EXPECT_FALSE(ParseSecondsToNanos(bad, &t)) << bad;
    }
}

TEST(ParseSeconds, FormatRoundTrips) {
    for (Timestamp t : {0LL, 1LL, 999'999'999LL, 1'305'031'102'175'304'123LL, -42LL}) {
        Timestamp back = 0;
        ASSERT_TRUE(ParseSecondsToNanos(FormatNanosAsSeconds(t), &back));
        EXPECT_EQ(back, t);
    }
    EXPECT_EQ(FormatNanosAsSeconds(1'500'000'000LL), "1.500000000");
}

TEST(ParseDouble, FiniteOnly) {
    double x = 0;
    EXPECT_TRUE(ParseFiniteDouble("-1.5e-3", &x));
    EXPECT_DOUBLE_EQ(x, -1.5e-3);
    EXPECT_FALSE(ParseFiniteDouble("inf", &x));
    EXPECT_FALSE(ParseFiniteDouble("nan", &x));
    EXPECT_FALSE(ParseFiniteDouble("1e999", &x));
    EXPECT_FALSE(ParseFiniteDouble("1.0x", &x));
    EXPECT_FALSE(ParseFiniteDouble("", &x));
}

TEST(PoseParsing, RowMajorIsCameraToWorldAsWritten) {
    const double m[16] = {0, -1, 0, 1, 1, 0, 0, 2, 0, 0, 1, 3, 0, 0, 0, 1};
    const Pose p = PoseFromRowMajor4x4(m, "f", 1);
    EXPECT_TRUE(p.translation().isApprox(Eigen::Vector3d(1, 2, 3)));
    EXPECT_TRUE((p * Eigen::Vector3d(1, 0, 0)).isApprox(Eigen::Vector3d(1, 3, 3)));
}

TEST(PoseParsing, RejectsBadMatrices) {
    const double scaled[16] = {2, 0, 0, 0, 0, 2, 0, 0, 0, 0, 2, 0, 0, 0, 0, 1};
    EXPECT_THROW(PoseFromRowMajor4x4(scaled, "f", 3), IoError);
    const double reflect[16] = {-1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
    EXPECT_THROW(PoseFromRowMajor4x4(reflect, "f", 3), IoError);
    const double last_row[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 1, 1};
    EXPECT_THROW(PoseFromRowMajor4x4(last_row, "f", 3), IoError);
    try {
        PoseFromRowMajor4x4(scaled, "poses.log", 7);
        FAIL();
    } catch (const IoError& e) {
        EXPECT_EQ(e.file(), "poses.log");
        EXPECT_EQ(e.line(), 7);
        EXPECT_NE(std::string(e.what()).find("orthonormal"), std::string::npos);
    }
}

TEST(PoseParsing, TumQuaternionOrderAndNormalization) {
    // 90 degrees about z: qz = qw = sqrt(1/2); TUM order is tx ty tz qx qy qz qw.
    const double s = std::sqrt(0.5);
    const double v[7] = {1, 2, 3, 0, 0, s * 1.001, s * 1.001};
    const Pose p = PoseFromTum(v, "gt", 1);
    EXPECT_TRUE((p.linear() * Eigen::Vector3d::UnitX()).isApprox(Eigen::Vector3d::UnitY(), 1e-9));
    const double far[7] = {0, 0, 0, 0, 0, 0, 2};
    EXPECT_THROW(PoseFromTum(far, "gt", 1), IoError);
}

TEST(IntrinsicsFiles, MatrixTextAndOpen3dJson) {
    testing::TempDir dir;
    testing::WriteFile(dir.file("k.txt"), "585 0 320\n0 585 240\n0 0 1\n");
    const auto K = ReadIntrinsicsMatrixFile(dir.file("k.txt"), 640, 480);
    EXPECT_EQ(K, (PinholeIntrinsics{585, 585, 320, 240, 640, 480}));
    testing::WriteFile(dir.file("c.json"),
                       R"({"width": 64, "height": 48, "intrinsic_matrix": [50, 0, 0, 0, 51, 0,
                           31.5, 23.5, 1]})");
    EXPECT_TRUE(IsOpen3dCameraJson(dir.file("c.json")));
    EXPECT_EQ(ReadOpen3dCameraJson(dir.file("c.json")),
              (PinholeIntrinsics{50, 51, 31.5f, 23.5f, 64, 48}));
    testing::WriteFile(dir.file("short.txt"), "585 0 320\n0 585\n");
    EXPECT_THROW(ReadIntrinsicsMatrixFile(dir.file("short.txt"), 640, 480), IoError);
    testing::WriteFile(dir.file("bad.json"), R"({"width": 64, "intrinsic_matrix": [1, 2]})");
    EXPECT_THROW(ReadOpen3dCameraJson(dir.file("bad.json")), IoError);
    testing::WriteFile(dir.file("skew.txt"), "585 1 320\n0 585 240\n0 0 1\n");
    EXPECT_THROW(ReadIntrinsicsMatrixFile(dir.file("skew.txt"), 640, 480), IoError);
}

}  // namespace
}  // namespace vantage::internal
