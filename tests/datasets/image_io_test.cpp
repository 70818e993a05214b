#include "datasets/image_io.h"

#include <filesystem>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "tests/support/temp_dir.h"

namespace vantage {
namespace {

TEST(DepthIo, PngRoundTripWithinQuantization) {
    testing::TempDir dir;
    DepthImage d(4, 5, 0.f);
    d(0, 0) = 1.23456f;
    d(1, 2) = 0.0001f;  // rounds to 0 units: invalid
    d(2, 3) = NAN;
    d(3, 4) = 20.f;  // 100000 units > 65535: invalid, not wrapped
    d(3, 0) = -1.f;
    WriteDepthPng(dir.file("d.png"), d, 5000.0);
    DepthEncoding enc;
    enc.units_per_m = 5000.0;
    const DepthImage back = ReadDepthImage(dir.file("d.png"), enc);
    EXPECT_NEAR(back(0, 0), 1.23456f, 0.5f / 5000.f);
    EXPECT_EQ(back(1, 2), 0.f);
    EXPECT_EQ(back(2, 3), 0.f);
    EXPECT_EQ(back(3, 4), 0.f);
    EXPECT_EQ(back(3, 0), 0.f);
    EXPECT_EQ(back(1, 1), 0.f);
}

TEST(DepthIo, SecondInvalidCodeAndDisparity) {
    testing::TempDir dir;
    cv::Mat_<std::uint16_t> raw(1, 3);
    raw(0, 0) = 1500;
    raw(0, 1) = 65535;
    raw(0, 2) = 0;
    cv::imwrite(dir.file("r.png"), raw);
    DepthEncoding mm;
    mm.units_per_m = 1000;
    mm.invalid_value = 65535;
    const DepthImage d = ReadDepthImage(dir.file("r.png"), mm);
    EXPECT_FLOAT_EQ(d(0, 0), 1.5f);
    EXPECT_EQ(d(0, 1), 0.f);
    DepthEncoding disp;
    disp.kind = DepthEncoding::Kind::kDisparity;
    disp.disparity_scale = 4;
    disp.focal_baseline_px_m = 45;  // 450 px x 0.1 m
    const DepthImage z = ReadDepthImage(dir.file("r.png"), disp);
    EXPECT_FLOAT_EQ(z(0, 0), static_cast<float>(45.0 / (1500 / 4.0)));
    EXPECT_EQ(z(0, 2), 0.f);
}

TEST(DepthIo, FloatTiffIsExact) {
    testing::TempDir dir;
    DepthImage d(2, 2, 0.f);
    d(0, 0) = 1.234567891f;
    d(1, 1) = 3.9999999f;
    WriteDepthTiff(dir.file("d.tiff"), d);
    DepthEncoding enc;
    enc.kind = DepthEncoding::Kind::kFloatMeters;
    const DepthImage back = ReadDepthImage(dir.file("d.tiff"), enc);
    EXPECT_EQ(back(0, 0), d(0, 0));
    EXPECT_EQ(back(1, 1), d(1, 1));
}

TEST(DepthIo, ErrorsNameTheFile) {
    testing::TempDir dir;
    DepthEncoding enc;
    EXPECT_THROW(ReadDepthImage(dir.file("missing.png"), enc), IoError);
    testing::WriteFile(dir.file("trunc.png"), "\x89PNG\r\n\x1a\n garbage");
    try {
        ReadDepthImage(dir.file("trunc.png"), enc);
        FAIL();
    } catch (const IoError& e) {
        EXPECT_EQ(e.file(), dir.file("trunc.png"));
    }
    // A colour image where depth is expected.
    cv::imwrite(dir.file("rgb.png"), cv::Mat3b(2, 2, cv::Vec3b(1, 2, 3)));
    DepthEncoding f;
    f.kind = DepthEncoding::Kind::kFloatMeters;
    EXPECT_THROW(ReadDepthImage(dir.file("rgb.png"), f), IoError);
    EXPECT_THROW(ReadColorImage(dir.file("missing.jpg")), IoError);
    DepthEncoding bad;
    bad.units_per_m = 0;
    EXPECT_THROW(ReadDepthImage(dir.file("rgb.png"), bad), InvalidArgument);
}

TEST(ColorIo, GreyIsExpandedToBgr) {
    testing::TempDir dir;
    cv::imwrite(dir.file("g.png"), cv::Mat1b(2, 3, 77));
    const ColorImage c = ReadColorImage(dir.file("g.png"));
    EXPECT_EQ(c(1, 2), cv::Vec3b(77, 77, 77));
}

TEST(AtomicWrite, NoTemporaryLeftBehind) {
    testing::TempDir dir;
    WriteTextFileAtomic(dir.file("a.txt"), "one");
    WriteTextFileAtomic(dir.file("a.txt"), "two");
    int files = 0;
    for (const auto& e : std::filesystem::directory_iterator(dir.path())) {
        (void)e;
        ++files;
    }
    EXPECT_EQ(files, 1);
    EXPECT_THROW(WriteTextFileAtomic(dir.file("no/such/dir/a.txt"), "x"), IoError);
}

}  // namespace
}  // namespace vantage
