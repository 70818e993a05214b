#include "datasets/internal/png_encode.h"

#include <libdeflate.h>

#include <cstring>
#include <memory>

#include "datasets/internal/png_decode.h"

namespace vantage::internal {
namespace {

/// libdeflate's fastest level: about OpenCV's file size (its zlib level 1 with Z_RLE) for
/// depth maps and colour views, at about two thirds of its time.
constexpr int kLevel = 1;

void PutBe32(std::uint8_t* p, std::uint32_t v) {
    p[0] = static_cast<std::uint8_t>(v >> 24);
    p[1] = static_cast<std::uint8_t>(v >> 16);
    p[2] = static_cast<std::uint8_t>(v >> 8);
    p[3] = static_cast<std::uint8_t>(v);
}

struct CompressorDeleter {
    void operator()(libdeflate_compressor* c) const { libdeflate_free_compressor(c); }
};

/// Per-thread state, kept between calls: the compressor and the filtered rows.
struct Scratch {
    std::unique_ptr<libdeflate_compressor, CompressorDeleter> deflater{
        libdeflate_alloc_compressor(kLevel)};
    std::vector<std::uint8_t> filtered;  // each row led by its filter type
    std::vector<std::uint8_t> row;       // the row in PNG byte order
};

Scratch& ThreadScratch() {
    thread_local Scratch scratch;
    return scratch;
}

/// Appends a chunk: length, type, data, CRC of type and data.
void AppendChunk(const char* type,
                 const std::uint8_t* data,
                 std::size_t n,
                 std::vector<std::uint8_t>* out) {
    const std::size_t at = out->size();
    out->resize(at + 12 + n);
    std::uint8_t* p = out->data() + at;
    PutBe32(p, static_cast<std::uint32_t>(n));
    std::memcpy(p + 4, type, 4);
    if (n > 0) std::memcpy(p + 8, data, n);
    PutBe32(p + 8 + n, static_cast<std::uint32_t>(libdeflate_crc32(0, p + 4, n + 4)));
}

}  // namespace

bool EncodePng(const cv::Mat& image, std::vector<std::uint8_t>* out) {
    const int type = image.type();
    if (image.empty() || image.dims != 2 ||
        (type != CV_8UC1 && type != CV_16UC1 && type != CV_8UC3)) {
        return false;
    }
    const int bit_depth = type == CV_16UC1 ? 16 : 8;
    const int color_type = type == CV_8UC3 ? 2 : 0;  // RGB / greyscale
    const std::size_t bpp = image.elemSize();
    const std::size_t n = static_cast<std::size_t>(image.cols) * bpp;  // bytes of a row
    const auto rows = static_cast<std::size_t>(image.rows);
    Scratch& s = ThreadScratch();
    if (!s.deflater) return false;
    s.filtered.resize(rows * (n + 1));
    if (type != CV_8UC1) s.row.resize(n);
    for (std::size_t y = 0; y < rows; ++y) {
        const std::uint8_t* src = image.ptr<std::uint8_t>(static_cast<int>(y));
        const std::uint8_t* row = src;  // 8-bit grey is already in PNG byte order
        if (type == CV_16UC1) {         // the machine's order to big-endian samples
            const auto* s16 = reinterpret_cast<const std::uint16_t*>(src);
            for (std::size_t i = 0; i < n / 2; ++i) {
                s.row[2 * i] = static_cast<std::uint8_t>(s16[i] >> 8);
                s.row[2 * i + 1] = static_cast<std::uint8_t>(s16[i] & 0xff);
            }
            row = s.row.data();
        } else if (type == CV_8UC3) {  // OpenCV's BGR to RGB
            SwapRedBlue(src, s.row.data(), n);
            row = s.row.data();
        }
        // The Sub filter (type 1), as cv::imwrite's default: each byte minus the byte of the
        // pixel to its left.
        std::uint8_t* f = s.filtered.data() + y * (n + 1);
        f[0] = 1;
        for (std::size_t i = 0; i < n && i < bpp; ++i) f[1 + i] = row[i];
        for (std::size_t i = bpp; i < n; ++i) {
            f[1 + i] = static_cast<std::uint8_t>(row[i] - row[i - bpp]);
        }
    }

    static constexpr std::uint8_t kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    const std::size_t bound = libdeflate_zlib_compress_bound(s.deflater.get(), s.filtered.size());
    out->clear();
    out->reserve(8 + 25 + 12 + bound + 12);
    out->insert(out->end(), kSignature, kSignature + 8);
    std::uint8_t ihdr[13];
    PutBe32(ihdr, static_cast<std::uint32_t>(image.cols));
    PutBe32(ihdr + 4, static_cast<std::uint32_t>(image.rows));
    ihdr[8] = static_cast<std::uint8_t>(bit_depth);
    ihdr[9] = static_cast<std::uint8_t>(color_type);
    ihdr[10] = 0;  // deflate
    ihdr[11] = 0;  // adaptive filtering
    ihdr[12] = 0;  // not interlaced
    AppendChunk("IHDR", ihdr, sizeof ihdr, out);
    // IDAT: compressed straight into its place in *out, then framed.
    const std::size_t at = out->size();
    out->resize(at + 8 + bound + 4);
    const std::size_t z = libdeflate_zlib_compress(s.deflater.get(), s.filtered.data(),
                                                   s.filtered.size(), out->data() + at + 8, bound);
    if (z == 0 || z > 0x7fffffffu) return false;
    std::uint8_t* p = out->data() + at;
    PutBe32(p, static_cast<std::uint32_t>(z));
    std::memcpy(p + 4, "IDAT", 4);
    PutBe32(p + 8 + z, static_cast<std::uint32_t>(libdeflate_crc32(0, p + 4, z + 4)));
    out->resize(at + 12 + z);
    AppendChunk("IEND", nullptr, 0, out);
    if (s.filtered.capacity() > kKeptScratchBytes) {  // a huge image: do not keep its buffers
        std::vector<std::uint8_t>().swap(s.filtered);
        std::vector<std::uint8_t>().swap(s.row);
    }
    return true;
}

}  // namespace vantage::internal
