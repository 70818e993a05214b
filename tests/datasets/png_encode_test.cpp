#include "datasets/internal/png_encode.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "datasets/error.h"
#include "datasets/image_io.h"
#include "datasets/internal/png_decode.h"
#include "tests/support/temp_dir.h"

namespace vantage {
namespace {

using Bytes = std::vector<std::uint8_t>;

/// Noise in one half, smooth ramps in the other (as depth maps and views have), so that both
/// the literal and the matching paths of the deflater are taken.
cv::Mat TestImage(int type, int rows, int cols, unsigned seed) {
    cv::Mat m(rows, cols, type);
    cv::RNG rng(seed);
    rng.fill(m, cv::RNG::UNIFORM, 0, m.depth() == CV_16U ? 65536 : 256);
    for (int y = rows / 2; y < rows; ++y) {
        for (int x = 0; x < cols; ++x) {
            if (m.depth() == CV_16U) {
                m.at<std::uint16_t>(y, x) = static_cast<std::uint16_t>(900 + 3 * x + 7 * y);
            } else if (m.channels() == 3) {
                m.at<cv::Vec3b>(y, x) = cv::Vec3b(static_cast<uchar>(x), static_cast<uchar>(2 * y),
                                                  static_cast<uchar>(x + y));
            } else {
                m.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(x / 3 + y);
            }
        }
    }
    return m;
}

bool Same(const cv::Mat& a, const cv::Mat& b) {
    return a.size() == b.size() && a.type() == b.type() && cv::norm(a, b, cv::NORM_INF) == 0;
}

const int kTypes[] = {CV_8UC1, CV_16UC1, CV_8UC3};

TEST(PngEncode, RoundTripsThroughOpenCvAndTheDecoder) {
    const cv::Size sizes[] = {{1, 1}, {7, 1}, {1, 5}, {17, 5}, {320, 180}};
    unsigned seed = 1;
    for (const int type : kTypes) {
        for (const cv::Size sz : sizes) {
            const cv::Mat img = TestImage(type, sz.height, sz.width, seed++);
            Bytes png;
            ASSERT_TRUE(internal::EncodePng(img, &png)) << cv::typeToString(type) << " " << sz;
            const cv::Mat cv_read = cv::imdecode(png, cv::IMREAD_UNCHANGED);
            EXPECT_TRUE(Same(cv_read, img)) << cv::typeToString(type) << " " << sz;
            // vantage's decoder checks every chunk's CRC and the Adler-32 of the data.
            const auto ours = internal::DecodePng(png.data(), png.size(), cv::IMREAD_UNCHANGED);
            ASSERT_TRUE(ours.has_value()) << cv::typeToString(type) << " " << sz;
            EXPECT_TRUE(Same(*ours, img)) << cv::typeToString(type) << " " << sz;
        }
    }
    // A view into a larger image (rows not contiguous).
    for (const int type : kTypes) {
        const cv::Mat big = TestImage(type, 40, 50, 99);
        const cv::Mat roi = big(cv::Rect(3, 5, 31, 20));
        Bytes png;
        ASSERT_TRUE(internal::EncodePng(roi, &png));
        EXPECT_TRUE(Same(cv::imdecode(png, cv::IMREAD_UNCHANGED), roi)) << cv::typeToString(type);
    }
}

TEST(PngEncode, FilesAreAboutOpenCvsSize) {
    // A depth-like map (planes and a step) and a colour view: the level is not "store".
    cv::Mat1w depth(180, 320);
    for (int y = 0; y < depth.rows; ++y) {
        for (int x = 0; x < depth.cols; ++x) {
            depth(y, x) = static_cast<std::uint16_t>(x < 200 ? 1500 + 2 * y : 3000 + x);
        }
    }
    cv::Mat3b color(180, 320);
    for (int y = 0; y < color.rows; ++y) {
        for (int x = 0; x < color.cols; ++x) {
            color(y, x) = cv::Vec3b(static_cast<uchar>(x), static_cast<uchar>(y),
                                    static_cast<uchar>((x * y) >> 6));
        }
    }
    for (const cv::Mat& img : {cv::Mat(depth), cv::Mat(color)}) {
        Bytes ours, theirs;
        ASSERT_TRUE(internal::EncodePng(img, &ours));
        ASSERT_TRUE(cv::imencode(".png", img, theirs));
        EXPECT_LE(ours.size(), theirs.size() * 5 / 4) << cv::typeToString(img.type());
        EXPECT_LT(ours.size(), img.total() * img.elemSize() / 4) << cv::typeToString(img.type());
    }
}

TEST(PngEncode, OtherTypesAreLeftToOpenCv) {
    Bytes png;
    for (const int type : {CV_32FC1, CV_8UC4, CV_16UC3, CV_8UC2, CV_8SC1, CV_16SC1}) {
        EXPECT_FALSE(internal::EncodePng(cv::Mat(4, 5, type, cv::Scalar::all(1)), &png))
            << cv::typeToString(type);
    }
    EXPECT_FALSE(internal::EncodePng(cv::Mat(), &png));
    // WriteImage writes those through cv::imwrite, and any other format too.
    testing::TempDir dir;
    const cv::Mat4b bgra(6, 4, cv::Vec4b(1, 2, 3, 200));
    WriteImage(dir.file("bgra.png"), bgra);
    EXPECT_TRUE(Same(cv::imread(dir.file("bgra.png"), cv::IMREAD_UNCHANGED), bgra));
    const cv::Mat1b grey = TestImage(CV_8UC1, 9, 11, 3);
    WriteImage(dir.file("grey.bmp"), grey);
    EXPECT_TRUE(Same(cv::imread(dir.file("grey.bmp"), cv::IMREAD_UNCHANGED), grey));
}

TEST(PngEncode, WriteImageAndWriteDepthPngUseItAndRoundTrip) {
    testing::TempDir dir;
    for (const int type : kTypes) {
        const cv::Mat img = TestImage(type, 30, 41, 7 + type);
        const std::string path = dir.file("img" + std::to_string(type) + ".PNG");
        WriteImage(path, img);
        Bytes expected;
        ASSERT_TRUE(internal::EncodePng(img, &expected));
        EXPECT_EQ(std::filesystem::file_size(path), expected.size()) << cv::typeToString(type);
        EXPECT_TRUE(Same(cv::imread(path, cv::IMREAD_UNCHANGED), img)) << cv::typeToString(type);
    }
    DepthImage depth(12, 16, 0.f);
    depth(3, 4) = 1.2344f;
    depth(5, 6) = 65.6f;  // beyond 16-bit millimetres: invalid
    depth(7, 8) = 0.0005f;
    WriteDepthPng(dir.file("d.png"), depth, 1000.0);
    const DepthImage back = ReadDepthImage(dir.file("d.png"), DepthEncoding{});
    EXPECT_FLOAT_EQ(back(3, 4), 1.234f);
    EXPECT_EQ(back(5, 6), 0.f);
    EXPECT_FLOAT_EQ(back(7, 8), 0.001f);
    EXPECT_EQ(cv::countNonZero(back), 2);
    // A folder that does not exist: an IoError naming the file, nothing left behind.
    EXPECT_THROW(WriteImage(dir.file("missing/x.png"), depth), IoError);
    EXPECT_FALSE(std::filesystem::exists(dir.file("missing")));
}

}  // namespace
}  // namespace vantage
