#include "datasets/internal/png_decode.h"

#include <libdeflate.h>

#include <cstdlib>
#include <cstring>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <vector>

#include "datasets/internal/image_decode.h"

namespace vantage::internal {
namespace {

constexpr std::uint8_t kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};

std::uint32_t Be32(const std::uint8_t* p) {
    return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) |
           p[3];
}

bool IsType(const std::uint8_t* type, const char* name) { return std::memcmp(type, name, 4) == 0; }

/// Ancillary chunks that cannot change the decoded pixels (text, time, physical pixel size):
/// skipped. Every other ancillary chunk sends the file to OpenCV.
bool IsHarmlessAncillary(const std::uint8_t* type) {
    return IsType(type, "tEXt") || IsType(type, "zTXt") || IsType(type, "iTXt") ||
           IsType(type, "tIME") || IsType(type, "pHYs");
}

struct DecompressorDeleter {
    void operator()(libdeflate_decompressor* d) const { libdeflate_free_decompressor(d); }
};

/// Per-thread state: the decompressor and the buffers, kept between calls so that a sequence's
/// frames do not fault in fresh pages each time.
struct Scratch {
    std::unique_ptr<libdeflate_decompressor, DecompressorDeleter> inflater{
        libdeflate_alloc_decompressor()};
    std::vector<std::uint8_t> idat;      // the concatenated image data
    std::vector<std::uint8_t> filtered;  // the inflated rows, each led by its filter type
    std::vector<std::uint8_t> zero_row;  // the row above the first
};

Scratch& ThreadScratch() {
    thread_local Scratch scratch;
    return scratch;
}

/// Undoes the filter of one row in place (PNG spec section 9) for kBpp bytes per pixel: prev
/// is the row above, already unfiltered (all zero for the first row), n a multiple of kBpp.
/// The left pixel's bytes (a) and the upper-left ones (c) are carried in registers, not read
/// back from the row just written: that store-to-load round trip would be on the critical path
/// of the Sub, Average and Paeth recurrences. False for an unknown filter type.
template <int kBpp>
bool Unfilter(std::uint8_t type, std::uint8_t* row, const std::uint8_t* prev, std::size_t n) {
    int a[kBpp], c[kBpp];
    switch (type) {
        case 0:
            return true;
        case 1:
            for (int k = 0; k < kBpp; ++k) a[k] = row[k];
            for (std::size_t i = kBpp; i < n; i += kBpp) {
#pragma GCC unroll 4
                for (int k = 0; k < kBpp; ++k) {
                    a[k] = (row[i + k] + a[k]) & 0xff;
                    row[i + k] = static_cast<std::uint8_t>(a[k]);
                }
            }
            return true;
        case 2:
            for (std::size_t i = 0; i < n; ++i)
                row[i] = static_cast<std::uint8_t>(row[i] + prev[i]);
            return true;
        case 3:
            for (int k = 0; k < kBpp; ++k) {
                a[k] = (row[k] + (prev[k] >> 1)) & 0xff;
                row[k] = static_cast<std::uint8_t>(a[k]);
            }
            for (std::size_t i = kBpp; i < n; i += kBpp) {
#pragma GCC unroll 4
                for (int k = 0; k < kBpp; ++k) {
                    a[k] = (row[i + k] + ((a[k] + prev[i + k]) >> 1)) & 0xff;
                    row[i + k] = static_cast<std::uint8_t>(a[k]);
                }
            }
            return true;
        case 4:
            // The first pixel has a = c = 0: the predictor is b.
            for (int k = 0; k < kBpp; ++k) {
                a[k] = (row[k] + prev[k]) & 0xff;
                row[k] = static_cast<std::uint8_t>(a[k]);
                c[k] = prev[k];
            }
            for (std::size_t i = kBpp; i < n; i += kBpp) {
#pragma GCC unroll 4
                for (int k = 0; k < kBpp; ++k) {
                    const int b = prev[i + k];
                    const int pa = std::abs(b - c[k]), pb = std::abs(a[k] - c[k]),
                              pc = std::abs(a[k] + b - 2 * c[k]);
                    const int pred = (pa <= pb && pa <= pc) ? a[k] : (pb <= pc ? b : c[k]);
                    a[k] = (row[i + k] + pred) & 0xff;
                    row[i + k] = static_cast<std::uint8_t>(a[k]);
                    c[k] = b;
                }
            }
            return true;
        default:
            return false;
    }
}

bool Unfilter(std::uint8_t type,
              std::uint8_t* row,
              const std::uint8_t* prev,
              std::size_t n,
              std::size_t bpp) {
    switch (bpp) {
        case 1:
            return Unfilter<1>(type, row, prev, n);
        case 2:
            return Unfilter<2>(type, row, prev, n);
        case 3:
            return Unfilter<3>(type, row, prev, n);
        default:
            return false;  // not a decoded layout
    }
}

}  // namespace

std::optional<cv::Mat> DecodePng(const std::uint8_t* bytes, std::size_t size, int flags) {
    cv::Mat out;
    if (!DecodePng(bytes, size, flags, &out)) return std::nullopt;
    return out;
}

bool DecodePng(const std::uint8_t* bytes, std::size_t size, int flags, cv::Mat* out_mat) {
    // Signature, then IHDR first (13 bytes of data).
    if (bytes == nullptr || size < 8 + 25 || std::memcmp(bytes, kSignature, 8) != 0) return false;
    Scratch& s = ThreadScratch();
    if (!s.inflater) return false;
    s.idat.clear();
    std::uint32_t width = 0, height = 0;
    int bit_depth = 0, color_type = 0;
    bool have_header = false, have_end = false, idat_done = false;
    std::size_t pos = 8;
    while (pos + 12 <= size) {
        const std::uint32_t len = Be32(bytes + pos);
        if (len > 0x7fffffffu || len > size - pos - 12) return false;
        const std::uint8_t* type = bytes + pos + 4;
        const std::uint8_t* data = bytes + pos + 8;
        const bool critical = (type[0] & 0x20) == 0;
        if (critical) {  // a critical chunk's CRC is checked, as libpng does
            if (libdeflate_crc32(0, type, len + 4) != Be32(data + len)) return false;
        }
        if (!have_header) {
            if (!IsType(type, "IHDR") || len != 13) return false;
            width = Be32(data);
            height = Be32(data + 4);
            bit_depth = data[8];
            color_type = data[9];
            // Compression and filter method 0, no interlacing: the only ones handled.
            if (data[10] != 0 || data[11] != 0 || data[12] != 0) return false;
            have_header = true;
        } else if (IsType(type, "IDAT")) {
            if (idat_done) return false;  // image data must be consecutive
            s.idat.insert(s.idat.end(), data, data + len);
        } else if (IsType(type, "IEND")) {
            have_end = true;
            break;
        } else if (critical || !IsHarmlessAncillary(type)) {
            return false;  // PLTE, an unknown critical chunk, or one that may change pixels
        } else if (!s.idat.empty()) {
            idat_done = true;
        }
        pos += 12 + static_cast<std::size_t>(len);
    }
    if (!have_header || !have_end || s.idat.empty()) return false;
    if (width == 0 || height == 0 || width > static_cast<std::uint32_t>(kMaxImagePixels) ||
        height > static_cast<std::uint32_t>(kMaxImagePixels) ||
        static_cast<long long>(width) * height > kMaxImagePixels)
        return false;

    int channels = 0;
    if (color_type == 0 && (bit_depth == 8 || bit_depth == 16)) {
        const bool any_depth = flags == cv::IMREAD_UNCHANGED || flags == cv::IMREAD_ANYDEPTH;
        if (!any_depth && !(flags == cv::IMREAD_GRAYSCALE && bit_depth == 8)) return false;
        channels = 1;
    } else if (color_type == 2 && bit_depth == 8) {
        if (flags != cv::IMREAD_COLOR && flags != cv::IMREAD_UNCHANGED) return false;
        channels = 3;
    } else {
        return false;
    }
    const std::size_t bpp = static_cast<std::size_t>(channels) * (bit_depth / 8);
    const std::size_t row_bytes = bpp * width;
    const std::size_t stride = row_bytes + 1;
    s.filtered.resize(stride * height);
    std::size_t produced = 0;
    if (libdeflate_zlib_decompress(s.inflater.get(), s.idat.data(), s.idat.size(),
                                   s.filtered.data(), s.filtered.size(),
                                   &produced) != LIBDEFLATE_SUCCESS ||
        produced != s.filtered.size())
        return false;

    out_mat->create(static_cast<int>(height), static_cast<int>(width),
                    CV_MAKETYPE(bit_depth == 8 ? CV_8U : CV_16U, channels));
    cv::Mat& out = *out_mat;
    // The row above the first is all zero.
    s.zero_row.assign(row_bytes, 0);
    const std::uint8_t* prev = s.zero_row.data();
    for (std::uint32_t y = 0; y < height; ++y) {
        std::uint8_t* line = s.filtered.data() + stride * y;
        std::uint8_t* row = line + 1;
        if (!Unfilter(line[0], row, prev, row_bytes, bpp)) return false;
        std::uint8_t* o = out.ptr<std::uint8_t>(static_cast<int>(y));
        if (bit_depth == 16) {  // big-endian samples to the machine's order
            auto* o16 = reinterpret_cast<std::uint16_t*>(o);
            for (std::size_t i = 0; i < width; ++i)
                o16[i] = static_cast<std::uint16_t>((row[2 * i] << 8) | row[2 * i + 1]);
        } else if (channels == 3) {  // RGB to OpenCV's BGR
            SwapRedBlue(row, o, row_bytes);
        } else {
            std::memcpy(o, row, row_bytes);
        }
        prev = row;
    }
    if (s.filtered.capacity() > kKeptScratchBytes) std::vector<std::uint8_t>().swap(s.filtered);
    if (s.idat.capacity() > kKeptScratchBytes) std::vector<std::uint8_t>().swap(s.idat);
    return true;
}

}  // namespace vantage::internal
