// Bugs the libFuzzer targets (tests/fuzz) found in the readers, each pinned by a unit test: bad
// input must be a typed error, never undefined behaviour, an escaped foreign exception or a
// multi-gigabyte allocation.
#include <limits>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "datasets/image_io.h"
#include "datasets/internal/image_decode.h"
#include "datasets/internal/parse.h"
#include "datasets/internal/readers_impl.h"
#include "tests/support/temp_dir.h"

namespace vantage::internal {
namespace {

TEST(ParserHardening, TimestampsBeyondTheRangeAreRejectedNotOverflowed) {
    Timestamp t = 0;
    // 9305031102 s * 10^9 overflowed int64 (signed overflow, found by fuzz_tum_list).
    EXPECT_FALSE(ParseSecondsToNanos("9305031102.226738", &t));
    EXPECT_FALSE(ParseSecondsToNanos("4000000000.000000001", &t));
    ASSERT_TRUE(ParseSecondsToNanos("4000000000", &t));
    EXPECT_EQ(t, 4'000'000'000'000'000'000LL);
    ASSERT_TRUE(ParseSecondsToNanos("-4000000000", &t));
    EXPECT_EQ(t, -4'000'000'000'000'000'000LL);

    std::istringstream list("1.0 a.png\n9305031102.2 b.png\n");
    LineReader reader(list, "depth.txt");
    try {
        ParseTumList(reader, "root", false);
        FAIL() << "expected an IoError";
    } catch (const IoError& e) {
        EXPECT_EQ(e.line(), 2);
        EXPECT_EQ(e.file(), "depth.txt");
    }
}

TEST(ParserHardening, CameraJsonSizesMustBePixelCounts) {
    const auto json = [](const std::string& w) {
        return "{\"width\": " + w + ", \"height\": 480, \"intrinsic_matrix\": "
               "[525, 0, 0, 0, 525, 0, 319.5, 239.5, 1]}";
    };
    EXPECT_EQ(ParseOpen3dCameraJson(json("640"), "c.json").width, 640);
    // 6.8e103 -> int was undefined behaviour inside nlohmann's get<int> (fuzz_camera_json).
    for (const char* bad : {"6.80556e+103", "0", "-640", "640.5", "\"640\"", "true", "1e7"}) {
        EXPECT_THROW(ParseOpen3dCameraJson(json(bad), "c.json"), IoError) << bad;
    }
    // A focal length beyond float's range is an error, not an infinite (or undefined) float.
    EXPECT_THROW(ParseOpen3dCameraJson("{\"width\": 4, \"height\": 3, \"intrinsic_matrix\": "
                                       "[1e300, 0, 0, 0, 525, 0, 1, 1, 1]}",
                                       "c.json"),
                 IoError);
}

TEST(ParserHardening, ReplicaCamParamsAndIntrinsicsMatrixStayInFloatRange) {
    PinholeIntrinsics K;
    double scale = 0;
    ParseReplicaCamParams("{\"camera\": {\"w\": 12, \"h\": 6, \"fx\": 6, \"fy\": 6, \"cx\": 5.5,"
                          " \"cy\": 2.5, \"scale\": 6553.5}}",
                          "cam_params.json", &K, &scale);
    EXPECT_EQ(K.width, 12);
    EXPECT_DOUBLE_EQ(scale, 6553.5);
    EXPECT_THROW(ParseReplicaCamParams("{\"camera\": {\"w\": 12, \"h\": 6, \"fx\": 1e39, \"fy\": "
                                       "6, \"cx\": 5.5, \"cy\": 2.5, \"scale\": 1}}",
                                       "cam_params.json", &K, &scale),
                 IoError);
    EXPECT_THROW(ParseReplicaCamParams("{\"camera\": {\"w\": 1e12, \"h\": 6, \"fx\": 6, \"fy\": "
                                       "6, \"cx\": 5.5, \"cy\": 2.5, \"scale\": 1}}",
                                       "cam_params.json", &K, &scale),
                 IoError);
    std::istringstream k("1e300 0 320\n0 585 240\n0 0 1\n");
    EXPECT_THROW(ParseIntrinsicsMatrix(k, "camera-intrinsics.txt", 640, 480), IoError);
}

TEST(ParserHardening, RedwoodFrameIdsAndNominalTimestampsStayInRange) {
    const std::string pose = "1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n";
    std::istringstream huge("1e19 1e19 1\n" + pose);
    LineReader reader(huge, "trajectory.log");
    EXPECT_THROW(ParseRedwoodLog(reader), IoError);  // was a float-to-int64 overflow
    std::istringstream ok("7 7 8\n" + pose);
    LineReader ok_reader(ok, "trajectory.log");
    const auto log = ParseRedwoodLog(ok_reader);
    ASSERT_EQ(log.size(), 1u);
    EXPECT_EQ(log[0].first, 7);
    EXPECT_EQ(NominalTimestamp(3, 0.5), 1'500'000'000LL);
    EXPECT_THROW(NominalTimestamp(2'000'000'000LL, 1e9), InvalidArgument);
}

TEST(ParserHardening, HugeFrameNumbersInFileNamesAreIoErrors) {
    // std::stoll threw std::out_of_range (not a vantage::Error) for 20-digit frame numbers.
    testing::TempDir dir;
    testing::WriteFile(dir.file("f/frame-99999999999999999999.depth.png"), "x");
    ReaderOptions frames;
    frames.format = DatasetFormat::kFrames;
    EXPECT_THROW(OpenSequence(dir.file("f"), frames), IoError);
    testing::WriteFile(dir.file("m/disp99999999999999999999.pgm"), "x");
    ReaderOptions middlebury;
    middlebury.format = DatasetFormat::kMiddlebury;
    EXPECT_THROW(OpenSequence(dir.file("m"), middlebury), IoError);
    EXPECT_EQ(ParseFrameNumber("000042", "f"), 42);
}

class ImageHeaders : public ::testing::Test {
  protected:
    std::string Write(const std::string& name, const std::string& bytes) {
        const std::string path = dir_.file(name);
        testing::WriteFile(path, bytes);
        return path;
    }
    testing::TempDir dir_;
};

TEST_F(ImageHeaders, HugeClaimedSizesAreIoErrorsBeforeAnyAllocation) {
    DepthEncoding disparity;
    disparity.kind = DepthEncoding::Kind::kDisparity;
    disparity.focal_baseline_px_m = 45;
    // OpenCV threw cv::Exception out of imread for a side > 2^20 (fuzz_middlebury_disparity) and
    // allocated gigabytes for headers under its own limit of 2^30 pixels.
    const std::string wide = Write("wide.pgm", "P5\n1555555 1\n255\n\x7f\x93");
    EXPECT_THROW(ReadDepthImage(wide, disparity), IoError);
    EXPECT_THROW(ImageSize(wide), IoError);
    const std::string big = Write("big.pgm", "P5 30000 30000 65535\n\x01\x02");
    EXPECT_THROW(ReadDepthImage(big, disparity), IoError);
    EXPECT_THROW(ReadColorImage(big), IoError);
    std::string png("\x89PNG\r\n\x1a\n\0\0\0\x0dIHDR\0\x01\x00\x00\0\x01\x00\x00\x10\0\0\0\0", 29);
    EXPECT_THROW(ReadImageHeaderSize(Write("big.png", png)), IoError);  // 65536 x 65536
    try {
        ReadImageHeaderSize(big);
        FAIL() << "expected an IoError";
    } catch (const IoError& e) {
        EXPECT_NE(std::string(e.what()).find("30000x30000"), std::string::npos) << e.what();
    }
}

TEST_F(ImageHeaders, APngChunkClaimingMoreThanTheFileIsAnIoErrorBeforeDecoding) {
    // Found by fuzz_middlebury_disparity: a 71-byte 4x3 PNG whose second chunk (iTXt) claims
    // 0x40000017 bytes. Our decoder declines it; libpng, behind OpenCV, allocated the claimed
    // 1 GiB before reading the chunk.
    const std::string bytes(
        "\x89\x50\x4e\x47\x0d\x0a\x1a\x0a\x00\x00\x00\x0d\x49\x48\x44\x52\x00\x00\x00\x04"
        "\x00\x00\x00\x03\x08\x00\x00\x00\x00\x91\x9f\xf1\x1a\x40\x00\x00\x17\x69\x54\x58"
        "\x74\x70\x48\x59\x73\x08\x1d\x63\xac\x60\x60\x6c\x60\x60\x74\x45\x58\x74\xab\x01"
        "\x84\x76\x74\x83\x4e\x00\x44\xae\x42\x60\x82",
        71);
    for (const char* name : {"claims.png", "claims.pgm"}) {
        const std::string path = Write(name, bytes);
        EXPECT_EQ(ReadImageHeaderSize(path), cv::Size(4, 3));  // the header itself is fine
        EXPECT_THROW(ReadColorImage(path), IoError);
        try {
            ReadDepthImage(path, DepthEncoding{});
            FAIL() << "expected an IoError";
        } catch (const IoError& e) {
            const std::string what = e.what();
            EXPECT_NE(what.find("'iTXt'"), std::string::npos) << what;
            EXPECT_NE(what.find("1073741847 bytes"), std::string::npos) << what;
        }
    }
}

TEST_F(ImageHeaders, SizesComeFromEachFormatsHeader) {
    EXPECT_EQ(ReadImageHeaderSize(Write("a.pgm", "P2\n# c\n4 3\n255\n0 1 2 3\n")), cv::Size(4, 3));
    std::string png("\x89PNG\r\n\x1a\n\0\0\0\x0dIHDR\0\0\x02\x80\0\0\x01\xe0\x10\0\0\0\0", 29);
    EXPECT_EQ(ReadImageHeaderSize(Write("a.png", png)), cv::Size(640, 480));
    std::string bmp(26, '\0');
    bmp[0] = 'B', bmp[1] = 'M', bmp[14] = 40, bmp[18] = 7, bmp[22] = static_cast<char>(-5);
    bmp[23] = bmp[24] = bmp[25] = static_cast<char>(0xff);  // height -5: top-down rows
    EXPECT_EQ(ReadImageHeaderSize(Write("a.bmp", bmp)), cv::Size(7, 5));
    std::string tiff("II*\0\x08\0\0\0\x02\0"
                     "\x00\x01\x03\0\x01\0\0\0\x21\0\0\0"
                     "\x01\x01\x04\0\x01\0\0\0\x11\0\0\0", 34);
    EXPECT_EQ(ReadImageHeaderSize(Write("a.tiff", tiff)), cv::Size(33, 17));
    std::string jpeg("\xff\xd8\xff\xe0\0\x04\0\0\xff\xc0\0\x0b\x08\0\x30\0\x40\x01\x01\x11\0", 21);
    EXPECT_EQ(ReadImageHeaderSize(Write("a.jpg", jpeg)), cv::Size(64, 48));
}

TEST_F(ImageHeaders, UnknownTruncatedOrEmptyImagesAreIoErrors) {
    for (const std::string& bytes :
         {std::string("GIF89a\x01\0\x01\0", 10), std::string("\0\0\0\x0cjP  \r\n\x87\n", 12),
          std::string("\x89PNG\r\n\x1a\n", 8), std::string("P5 0 3 255\n"),
          std::string("P6\n#\n"), std::string("\xff\xd8\xff\xd9", 4), std::string("MM\0+"),
          std::string("II*\0\xff\xff\xff\x7f", 8), std::string("BM")}) {
        const std::string path = Write("x.img", bytes);
        EXPECT_THROW(ReadImageHeaderSize(path), IoError) << bytes;
        EXPECT_THROW(ReadColorImage(path), IoError) << bytes;
    }
    // Under the limit but truncated: the decoder fails, cleanly.
    EXPECT_THROW(ReadColorImage(Write("t.ppm", "P6 5000 5000 255\n\x01\x02\x03")), IoError);
}

}  // namespace
}  // namespace vantage::internal
