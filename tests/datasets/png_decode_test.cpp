#include "datasets/internal/png_decode.h"

#include <gtest/gtest.h>
#include <libdeflate.h>

#include <cstring>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <string>
#include <vector>

#include "datasets/error.h"
#include "datasets/image_io.h"
#include "tests/support/temp_dir.h"

namespace vantage {
namespace {

using Bytes = std::vector<std::uint8_t>;

void PutBe32(Bytes* b, std::uint32_t v) {
    for (int s = 24; s >= 0; s -= 8) b->push_back(static_cast<std::uint8_t>(v >> s));
}

void PutChunk(Bytes* b, const char* type, const Bytes& data) {
    PutBe32(b, static_cast<std::uint32_t>(data.size()));
    Bytes td(type, type + 4);
    td.insert(td.end(), data.begin(), data.end());
    b->insert(b->end(), td.begin(), td.end());
    PutBe32(b, static_cast<std::uint32_t>(libdeflate_crc32(0, td.data(), td.size())));
}

/// The raw PNG sample bytes of an OpenCV image (BGR becomes RGB, 16-bit big-endian).
Bytes SampleBytes(const cv::Mat& img, int y) {
    Bytes row;
    for (int x = 0; x < img.cols; ++x) {
        if (img.depth() == CV_16U) {
            const std::uint16_t v = img.at<std::uint16_t>(y, x);
            row.push_back(static_cast<std::uint8_t>(v >> 8));
            row.push_back(static_cast<std::uint8_t>(v & 0xff));
        } else if (img.channels() == 3) {
            const cv::Vec3b p = img.at<cv::Vec3b>(y, x);
            row.insert(row.end(), {p[2], p[1], p[0]});
        } else {
            row.push_back(img.at<std::uint8_t>(y, x));
        }
    }
    return row;
}

/// The PNG filter of type t (spec section 9.2), written out from the definitions: the encoder
/// side, independent of the decoder under test.
Bytes Filter(int t, const Bytes& raw, const Bytes& prior, std::size_t bpp) {
    Bytes out(raw.size());
    for (std::size_t i = 0; i < raw.size(); ++i) {
        const int a = i >= bpp ? raw[i - bpp] : 0, b = prior[i], c = i >= bpp ? prior[i - bpp] : 0;
        int pred = 0;
        if (t == 1) pred = a;
        if (t == 2) pred = b;
        if (t == 3) pred = (a + b) / 2;
        if (t == 4) {
            const int p = a + b - c, pa = std::abs(p - a), pb = std::abs(p - b),
                      pc = std::abs(p - c);
            pred = (pa <= pb && pa <= pc) ? a : (pb <= pc ? b : c);
        }
        out[i] = static_cast<std::uint8_t>(raw[i] - pred);
    }
    return out;
}

struct PngSpec {
    int filter_cycle = 5;  // row y uses filter (y % filter_cycle) + first_filter
    int first_filter = 0;
    std::size_t idat_chunk = 0;  // split the data into chunks of this size (0: one)
    std::vector<std::pair<std::string, Bytes>> before_idat;  // extra chunks
    int color_type = -1;  // override IHDR's colour type (-1: from the image)
    int interlace = 0;
    int extra_rows = 0;  // rows of data beyond the height IHDR states (< 0: fewer)
    bool end = true;     // write IEND
};

/// A PNG of img (CV_8UC1, CV_16UC1 or CV_8UC3) written chunk by chunk.
Bytes EncodePng(const cv::Mat& img, const PngSpec& spec = {}) {
    const int depth = img.depth() == CV_16U ? 16 : 8;
    const std::size_t bpp = static_cast<std::size_t>(img.channels()) * (depth / 8);
    Bytes b = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    Bytes ihdr;
    PutBe32(&ihdr, static_cast<std::uint32_t>(img.cols));
    PutBe32(&ihdr, static_cast<std::uint32_t>(img.rows - spec.extra_rows));
    const int ct = spec.color_type >= 0 ? spec.color_type : (img.channels() == 3 ? 2 : 0);
    ihdr.insert(ihdr.end(), {static_cast<std::uint8_t>(depth), static_cast<std::uint8_t>(ct), 0, 0,
                             static_cast<std::uint8_t>(spec.interlace)});
    PutChunk(&b, "IHDR", ihdr);
    for (const auto& [type, data] : spec.before_idat) PutChunk(&b, type.c_str(), data);
    Bytes filtered, prior(bpp * img.cols, 0);
    for (int y = 0; y < img.rows; ++y) {
        const Bytes raw = SampleBytes(img, y);
        const int t = spec.first_filter + y % spec.filter_cycle;
        filtered.push_back(static_cast<std::uint8_t>(t));
        const Bytes f = Filter(t, raw, prior, bpp);
        filtered.insert(filtered.end(), f.begin(), f.end());
        prior = raw;
    }
    libdeflate_compressor* c = libdeflate_alloc_compressor(6);
    Bytes z(libdeflate_zlib_compress_bound(c, filtered.size()));
    z.resize(libdeflate_zlib_compress(c, filtered.data(), filtered.size(), z.data(), z.size()));
    libdeflate_free_compressor(c);
    const std::size_t step = spec.idat_chunk > 0 ? spec.idat_chunk : z.size();
    for (std::size_t at = 0; at < z.size(); at += step)
        PutChunk(&b, "IDAT", Bytes(z.begin() + at, z.begin() + std::min(z.size(), at + step)));
    if (spec.end) PutChunk(&b, "IEND", {});
    return b;
}

cv::Mat RandomImage(int type, int rows, int cols, unsigned seed) {
    cv::Mat m(rows, cols, type);
    cv::RNG rng(seed);
    rng.fill(m, cv::RNG::UNIFORM, 0, m.depth() == CV_16U ? 65536 : 256);
    // Smooth parts too, as depth maps have, so that the predictors see small residuals.
    for (int y = 0; y < rows / 2; ++y) {
        for (int x = 0; x < cols; ++x) {
            if (m.depth() == CV_16U)
                m.at<std::uint16_t>(y, x) = static_cast<std::uint16_t>(1000 + 3 * x + 5 * y);
        }
    }
    return m;
}

bool Same(const cv::Mat& a, const cv::Mat& b) {
    return a.size() == b.size() && a.type() == b.type() &&
           (a.empty() || cv::norm(a, b, cv::NORM_INF) == 0);
}

std::optional<cv::Mat> Fast(const Bytes& b, int flags) {
    return internal::DecodePng(b.data(), b.size(), flags);
}

/// The flags the readers pass for each kind of image, and IMREAD_UNCHANGED.
std::vector<int> FlagsFor(const cv::Mat& img) {
    if (img.channels() == 3) return {cv::IMREAD_COLOR, cv::IMREAD_UNCHANGED};
    return {cv::IMREAD_ANYDEPTH | cv::IMREAD_GRAYSCALE, cv::IMREAD_UNCHANGED};
}

const int kTypes[] = {CV_8UC1, CV_16UC1, CV_8UC3};

TEST(PngDecode, EveryFilterTypeGivesTheImageAndOpenCvsResult) {
    for (const int type : kTypes) {
        const cv::Mat img = RandomImage(type, 23, 37, 7);
        // Rows cycling through the five filters, then every row with one filter.
        std::vector<PngSpec> specs(1);
        for (int t = 0; t < 5; ++t) {
            PngSpec s;
            s.filter_cycle = 1;
            s.first_filter = t;
            specs.push_back(s);
        }
        for (const PngSpec& spec : specs) {
            const Bytes png = EncodePng(img, spec);
            for (const int flags : FlagsFor(img)) {
                const std::optional<cv::Mat> fast = Fast(png, flags);
                ASSERT_TRUE(fast.has_value()) << "type " << type << " filter " << spec.first_filter;
                EXPECT_TRUE(Same(*fast, img)) << "type " << type << " filter " << spec.first_filter;
                EXPECT_TRUE(Same(*fast, cv::imdecode(png, flags)));
            }
        }
    }
}

TEST(PngDecode, OpenCvsOwnEncodingsDecodeAlike) {
    const std::vector<int> strategies = {
        cv::IMWRITE_PNG_STRATEGY_DEFAULT, cv::IMWRITE_PNG_STRATEGY_FILTERED,
        cv::IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY, cv::IMWRITE_PNG_STRATEGY_RLE,
        cv::IMWRITE_PNG_STRATEGY_FIXED};
    for (const int type : kTypes) {
        const cv::Mat img = RandomImage(type, 61, 83, 11);
        std::vector<std::vector<int>> params = {{}};  // OpenCV's default: level 1, sub filter
        for (const int level : {0, 1, 6, 9})
            for (const int strategy : strategies)
                params.push_back(
                    {cv::IMWRITE_PNG_COMPRESSION, level, cv::IMWRITE_PNG_STRATEGY, strategy});
        for (const std::vector<int>& p : params) {
            Bytes png;
            ASSERT_TRUE(cv::imencode(".png", img, png, p));
            for (const int flags : FlagsFor(img)) {
                const std::optional<cv::Mat> fast = Fast(png, flags);
                ASSERT_TRUE(fast.has_value());
                EXPECT_TRUE(Same(*fast, img));
                EXPECT_TRUE(Same(*fast, cv::imdecode(png, flags)));
            }
        }
    }
}

TEST(PngDecode, SplitDataAndHarmlessChunksDecode) {
    const cv::Mat img = RandomImage(CV_16UC1, 20, 30, 3);
    for (const std::size_t split : {1, 7, 100}) {
        PngSpec s;
        s.idat_chunk = split;
        s.before_idat = {{"tEXt", Bytes{'k', 0, 'v'}}, {"tIME", Bytes(7, 1)}};
        const std::optional<cv::Mat> fast = Fast(EncodePng(img, s), cv::IMREAD_ANYDEPTH);
        ASSERT_TRUE(fast.has_value()) << split;
        EXPECT_TRUE(Same(*fast, img));
    }
}

TEST(PngDecode, OtherEncodingsAndFlagsAreLeftToOpenCv) {
    const cv::Mat gray8 = RandomImage(CV_8UC1, 9, 11, 1), gray16 = RandomImage(CV_16UC1, 9, 11, 2),
                  rgb8 = RandomImage(CV_8UC3, 9, 11, 3);
    // Flags whose result differs from the file's samples (conversions OpenCV makes).
    EXPECT_FALSE(Fast(EncodePng(gray16), cv::IMREAD_GRAYSCALE));  // stripped to 8 bits
    EXPECT_FALSE(Fast(EncodePng(gray8), cv::IMREAD_COLOR));       // expanded to BGR
    EXPECT_FALSE(Fast(EncodePng(rgb8), cv::IMREAD_GRAYSCALE));    // converted to grey
    EXPECT_FALSE(Fast(EncodePng(rgb8), cv::IMREAD_ANYDEPTH));
    EXPECT_FALSE(Fast(EncodePng(rgb8), cv::IMREAD_COLOR | cv::IMREAD_IGNORE_ORIENTATION));
    EXPECT_FALSE(Fast(EncodePng(gray8), cv::IMREAD_ANYCOLOR));
    EXPECT_TRUE(Fast(EncodePng(gray8), cv::IMREAD_GRAYSCALE));  // 8-bit grey as it is
    // Other colour types, depths and interlacing.
    PngSpec s;
    s.interlace = 1;
    EXPECT_FALSE(Fast(EncodePng(gray8, s), cv::IMREAD_UNCHANGED));
    s = {};
    s.color_type = 4;  // grey + alpha (gray16's two bytes read as 8-bit grey and alpha)
    EXPECT_FALSE(Fast(EncodePng(gray16, s), cv::IMREAD_UNCHANGED));
    s.color_type = 3;  // palette
    EXPECT_FALSE(Fast(EncodePng(gray8, s), cv::IMREAD_UNCHANGED));
    cv::Mat rgb16(4, 4, CV_16UC3, cv::Scalar(1, 2, 3)), rgba(4, 4, CV_8UC4, cv::Scalar(1, 2, 3, 4));
    Bytes png;
    ASSERT_TRUE(cv::imencode(".png", rgb16, png));
    EXPECT_FALSE(Fast(png, cv::IMREAD_UNCHANGED));
    ASSERT_TRUE(cv::imencode(".png", rgba, png));
    EXPECT_FALSE(Fast(png, cv::IMREAD_UNCHANGED));
    EXPECT_FALSE(Fast(png, cv::IMREAD_COLOR));
    // Ancillary chunks that may change the pixels as libpng reads them.
    for (const char* type : {"gAMA", "sRGB", "iCCP", "sBIT", "tRNS", "eXIf", "bKGD", "cHRM"}) {
        s = {};
        s.before_idat = {{type, Bytes(4, 0)}};
        EXPECT_FALSE(Fast(EncodePng(rgb8, s), cv::IMREAD_COLOR)) << type;
    }
    // The readers still decode what is left to OpenCV.
    testing::TempDir dir;
    ASSERT_TRUE(cv::imwrite(dir.file("rgba.png"), rgba));
    EXPECT_TRUE(Same(ReadColorImage(dir.file("rgba.png")), cv::imread(dir.file("rgba.png"))));
}

TEST(PngDecode, CorruptOrTruncatedStreamsAreNotDecoded) {
    const cv::Mat img = RandomImage(CV_8UC3, 16, 16, 5);
    const Bytes good = EncodePng(img);
    ASSERT_TRUE(Fast(good, cv::IMREAD_COLOR));
    // Locate the IDAT data: signature (8) + IHDR (25), then length, "IDAT", data.
    const std::size_t idat = 8 + 25;
    ASSERT_EQ(std::memcmp(good.data() + idat + 4, "IDAT", 4), 0);
    Bytes flipped = good;
    flipped[idat + 8 + 10] ^= 0x40;  // a data byte: the chunk's CRC no longer matches
    EXPECT_FALSE(Fast(flipped, cv::IMREAD_COLOR));
    // The same flip with the CRC made to match: the zlib stream itself is damaged (Adler-32 or
    // a bad code) and is caught there.
    const std::uint32_t len =
        (good[idat] << 24) | (good[idat + 1] << 16) | (good[idat + 2] << 8) | good[idat + 3];
    const std::uint32_t crc =
        static_cast<std::uint32_t>(libdeflate_crc32(0, flipped.data() + idat + 4, len + 4));
    for (int k = 0; k < 4; ++k)
        flipped[idat + 8 + len + k] = static_cast<std::uint8_t>(crc >> (24 - 8 * k));
    EXPECT_FALSE(Fast(flipped, cv::IMREAD_COLOR));
    // A damaged CRC alone (the data intact): libpng rejects a critical chunk's, and so does this.
    for (const std::size_t crc_at : {std::size_t{8 + 8 + 13}, idat + 8 + len}) {
        Bytes bad_crc = good;
        bad_crc[crc_at] ^= 0x01;
        EXPECT_FALSE(Fast(bad_crc, cv::IMREAD_COLOR)) << crc_at;
    }
    for (std::size_t cut : {std::size_t{10}, idat + 20, good.size() - 12, good.size() - 1})
        EXPECT_FALSE(Fast(Bytes(good.begin(), good.begin() + cut), cv::IMREAD_COLOR)) << cut;
    PngSpec s;
    s.end = false;
    EXPECT_FALSE(Fast(EncodePng(img, s), cv::IMREAD_COLOR));
    s = {};
    s.extra_rows = 1;  // more data than the header's height
    EXPECT_FALSE(Fast(EncodePng(img, s), cv::IMREAD_COLOR));
    s.extra_rows = -1;  // less
    EXPECT_FALSE(Fast(EncodePng(img, s), cv::IMREAD_COLOR));
    s = {};
    s.filter_cycle = 1;
    s.first_filter = 5;  // no such filter
    EXPECT_FALSE(Fast(EncodePng(img, s), cv::IMREAD_COLOR));
    s = {};
    s.idat_chunk = 50;  // image data split by another chunk: IDATs must be consecutive
    Bytes split = EncodePng(img, s);
    Bytes text;
    PutChunk(&text, "tEXt", Bytes{'k', 0, 'v'});
    const std::size_t second = idat + 12 + 50;
    ASSERT_EQ(std::memcmp(split.data() + second + 4, "IDAT", 4), 0);
    split.insert(split.begin() + static_cast<std::ptrdiff_t>(second), text.begin(), text.end());
    EXPECT_FALSE(Fast(split, cv::IMREAD_COLOR));
    EXPECT_FALSE(Fast(Bytes(), cv::IMREAD_COLOR));
    EXPECT_FALSE(internal::DecodePng(nullptr, 100, cv::IMREAD_COLOR));
    // The readers still fail with an IoError on the damaged file, through OpenCV.
    testing::TempDir dir;
    const std::string path = dir.file("cut.png");
    {
        const Bytes cut(good.begin(), good.begin() + idat + 20);
        std::FILE* f = std::fopen(path.c_str(), "wb");
        ASSERT_NE(f, nullptr);
        std::fwrite(cut.data(), 1, cut.size(), f);
        std::fclose(f);
    }
    EXPECT_THROW(ReadColorImage(path), IoError);
}

TEST(PngDecode, ReadersDecodeThroughItWithTheirFlags) {
    // ReadDepthImage and ReadColorImage see the fast decoder's result: equal to OpenCV's.
    testing::TempDir dir;
    const cv::Mat depth = RandomImage(CV_16UC1, 30, 40, 9),
                  color = RandomImage(CV_8UC3, 30, 40, 10);
    ASSERT_TRUE(cv::imwrite(dir.file("d.png"), depth));
    ASSERT_TRUE(cv::imwrite(dir.file("c.png"), color));
    DepthEncoding mm;
    mm.units_per_m = 1000.0;
    const DepthImage d = ReadDepthImage(dir.file("d.png"), mm);
    for (int v = 0; v < depth.rows; ++v)
        for (int u = 0; u < depth.cols; ++u) {
            const std::uint16_t s = depth.at<std::uint16_t>(v, u);
            ASSERT_EQ(d(v, u), s == 0 ? 0.f : static_cast<float>(s * (1.0 / 1000.0)));
        }
    EXPECT_TRUE(Same(ReadColorImage(dir.file("c.png")), color));
}

TEST(PngDecode, IntoAMatReusesItsBufferAndLeavesNothingBehind) {
    const cv::Mat a = RandomImage(CV_16UC1, 12, 17, 21), b = RandomImage(CV_16UC1, 12, 17, 22);
    const cv::Mat small = RandomImage(CV_16UC1, 5, 6, 23);
    cv::Mat out;
    const Bytes pa = EncodePng(a);
    ASSERT_TRUE(internal::DecodePng(pa.data(), pa.size(), cv::IMREAD_ANYDEPTH, &out));
    const std::uint8_t* buffer = out.data;
    const Bytes pb = EncodePng(b);
    ASSERT_TRUE(internal::DecodePng(pb.data(), pb.size(), cv::IMREAD_ANYDEPTH, &out));
    EXPECT_EQ(out.data, buffer);  // same size and type: the same pages
    EXPECT_TRUE(Same(out, b));
    const Bytes ps = EncodePng(small);
    ASSERT_TRUE(internal::DecodePng(ps.data(), ps.size(), cv::IMREAD_ANYDEPTH, &out));
    EXPECT_TRUE(Same(out, small));
    // ReadDepthImage decodes into such a scratch: frame after frame, each its own values.
    testing::TempDir dir;
    DepthEncoding units;
    units.units_per_m = 1.0;
    for (const cv::Mat* m : {&a, &b, &small, &a}) {
        ASSERT_TRUE(cv::imwrite(dir.file("f.png"), *m));
        const DepthImage d = ReadDepthImage(dir.file("f.png"), units);
        ASSERT_EQ(d.size(), m->size());
        for (int v = 0; v < m->rows; ++v)
            for (int u = 0; u < m->cols; ++u)
                ASSERT_EQ(d(v, u), static_cast<float>(m->at<std::uint16_t>(v, u)));
    }
}

TEST(PngDecode, AFileLargerThanItsPixelsCouldNeedStillDecodes) {
    // 2 MiB after IEND: more than a 6x4 image could need, so the file is not read whole but
    // streamed by OpenCV, which stops at IEND.
    const cv::Mat img = RandomImage(CV_16UC1, 4, 6, 31);
    Bytes png = EncodePng(img);
    png.resize(png.size() + (std::size_t{2} << 20), 0xAB);
    testing::TempDir dir;
    const std::string path = dir.file("padded.png");
    std::FILE* f = std::fopen(path.c_str(), "wb");
    ASSERT_NE(f, nullptr);
    std::fwrite(png.data(), 1, png.size(), f);
    std::fclose(f);
    DepthEncoding units;
    units.units_per_m = 1.0;
    const DepthImage d = ReadDepthImage(path, units);
    for (int v = 0; v < img.rows; ++v)
        for (int u = 0; u < img.cols; ++u)
            ASSERT_EQ(d(v, u), static_cast<float>(img.at<std::uint16_t>(v, u)));
}

}  // namespace
}  // namespace vantage
