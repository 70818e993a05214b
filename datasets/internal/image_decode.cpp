#include "datasets/internal/image_decode.h"

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "datasets/error.h"
#include "datasets/internal/png_decode.h"

namespace vantage::internal {
namespace {

/// The first bytes of the file: every header field read below lies within them, except a
/// TIFF's first directory and a JPEG's frame header, which are read from the file on demand.
class HeaderBytes {
  public:
    explicit HeaderBytes(const std::string& path) : path_(path), in_(path, std::ios::binary) {
        if (!in_) throw IoError(path, "cannot open the image file");
        in_.seekg(0, std::ios::end);
        size_ = static_cast<std::uint64_t>(in_.tellg());
    }
    std::uint64_t size() const { return size_; }
    /// n bytes at offset; false past the end of the file.
    bool Read(std::uint64_t offset, std::size_t n, std::uint8_t* out) {
        if (offset > size_ || n > size_ - offset) return false;
        in_.clear();
        in_.seekg(static_cast<std::streamoff>(offset));
        in_.read(reinterpret_cast<char*>(out), static_cast<std::streamsize>(n));
        return static_cast<std::size_t>(in_.gcount()) == n;
    }
    [[noreturn]] void Fail(const std::string& message) const { throw IoError(path_, message); }

  private:
    std::string path_;
    std::ifstream in_;
    std::uint64_t size_ = 0;
};

std::uint32_t Be16(const std::uint8_t* p) { return (p[0] << 8) | p[1]; }
std::uint32_t Be32(const std::uint8_t* p) {
    return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (p[2] << 8) | p[3];
}
std::uint32_t Le16(const std::uint8_t* p) { return (p[1] << 8) | p[0]; }
std::uint32_t Le32(const std::uint8_t* p) {
    return (std::uint32_t{p[3]} << 24) | (std::uint32_t{p[2]} << 16) | (p[1] << 8) | p[0];
}

struct Dims {
    long long width = 0, height = 0;
};

Dims PngSize(HeaderBytes& f) {
    std::uint8_t h[24];
    if (!f.Read(0, sizeof h, h) || std::string(reinterpret_cast<char*>(h + 12), 4) != "IHDR") {
        f.Fail("truncated PNG header (no IHDR)");
    }
    return {Be32(h + 16), Be32(h + 20)};
}

Dims JpegSize(HeaderBytes& f) {
    // Markers after SOI (FFD8) until the first start-of-frame (SOF0-3, 5-7, 9-11, 13-15):
    // libjpeg decodes the frame that header describes.
    std::uint64_t pos = 2;
    std::uint8_t b[9];
    for (int markers = 0; markers < 4096; ++markers) {
        if (!f.Read(pos, 2, b)) break;
        if (b[0] != 0xFF) f.Fail("corrupt JPEG (no marker where one must be)");
        const std::uint8_t m = b[1];
        if (m == 0xFF) {  // fill byte
            pos += 1;
            continue;
        }
        if (m == 0xD8 || m == 0x01 || (m >= 0xD0 && m <= 0xD7)) {  // no length field
            pos += 2;
            continue;
        }
        if (m == 0xD9 || m == 0xDA) break;  // end of image or scan data before any frame
        if (!f.Read(pos + 2, 2, b + 2)) break;
        const std::uint32_t len = Be16(b + 2);
        if (len < 2) f.Fail("corrupt JPEG (marker segment length < 2)");
        const bool sof = m >= 0xC0 && m <= 0xCF && m != 0xC4 && m != 0xC8 && m != 0xCC;
        if (sof) {
            if (len < 8 || !f.Read(pos + 4, 5, b + 4)) f.Fail("truncated JPEG frame header");
            return {Be16(b + 7), Be16(b + 5)};  // precision, height, width
        }
        pos += 2 + len;
    }
    f.Fail("JPEG without a frame header (truncated?)");
}

Dims PnmSize(HeaderBytes& f) {
    // "P<n>" then width and height as decimal tokens separated by white space and '#' comments.
    std::vector<std::uint8_t> h(std::min<std::uint64_t>(f.size(), 4096));
    if (!f.Read(0, h.size(), h.data())) f.Fail("truncated PNM header");
    std::size_t i = 2;
    long long v[2] = {0, 0};
    for (long long& value : v) {
        while (i < h.size()) {
            if (h[i] == '#') {
                while (i < h.size() && h[i] != '\n' && h[i] != '\r') ++i;
            } else if (h[i] == ' ' || h[i] == '\t' || h[i] == '\n' || h[i] == '\r' ||
                       h[i] == '\v' || h[i] == '\f') {
                ++i;
            } else {
                break;
            }
        }
        int digits = 0;
        for (; i < h.size() && h[i] >= '0' && h[i] <= '9'; ++i) {
            if (++digits > 9) f.Fail("PNM header: image size has too many digits");
            value = value * 10 + (h[i] - '0');
        }
        if (digits == 0) f.Fail("malformed PNM header (no image size)");
    }
    return {v[0], v[1]};
}

Dims TiffSize(HeaderBytes& f) {
    std::uint8_t h[8];
    if (!f.Read(0, sizeof h, h)) f.Fail("truncated TIFF header");
    const bool le = h[0] == 'I';
    const auto u16 = [le](const std::uint8_t* p) { return le ? Le16(p) : Be16(p); };
    const auto u32 = [le](const std::uint8_t* p) { return le ? Le32(p) : Be32(p); };
    if (u16(h + 2) != 42) f.Fail("not a classic TIFF (BigTIFF is not supported)");
    const std::uint64_t ifd = u32(h + 4);
    std::uint8_t n[2];
    if (!f.Read(ifd, 2, n)) f.Fail("truncated TIFF (first directory past the end)");
    const std::uint32_t entries = u16(n);
    Dims d{-1, -1};
    for (std::uint32_t k = 0; k < entries; ++k) {
        std::uint8_t e[12];
        if (!f.Read(ifd + 2 + 12ull * k, 12, e)) f.Fail("truncated TIFF directory");
        const std::uint32_t tag = u16(e), type = u16(e + 2);
        if (tag != 256 && tag != 257) continue;
        // ImageWidth / ImageLength: SHORT (3) or LONG (4), one value, held in the entry.
        long long value = -1;
        if (type == 3) value = u16(e + 8);
        else if (type == 4) value = u32(e + 8);
        else f.Fail("TIFF image size has an unexpected type");
        (tag == 256 ? d.width : d.height) = value;
    }
    if (d.width < 0 || d.height < 0) f.Fail("TIFF without an image size");
    return d;
}

Dims BmpSize(HeaderBytes& f) {
    std::uint8_t h[26];
    if (!f.Read(0, sizeof h, h)) f.Fail("truncated BMP header");
    if (Le32(h + 14) == 12) return {Le16(h + 18), Le16(h + 20)};  // OS/2 BITMAPCOREHEADER
    const long long height = static_cast<std::int32_t>(Le32(h + 22));  // < 0: top-down rows
    return {static_cast<std::int32_t>(Le32(h + 18)), height < 0 ? -height : height};
}

/// The whole file into *out (its capacity reused); false if it cannot be read.
bool ReadWholeFile(const std::string& path, std::vector<std::uint8_t>* out) {
    std::ifstream in(path, std::ios::binary | std::ios::ate);
    if (!in) return false;
    const std::streamoff n = in.tellg();
    if (n < 0) return false;
    out->resize(static_cast<std::size_t>(n));
    in.seekg(0);
    in.read(reinterpret_cast<char*>(out->data()), n);
    return in.gcount() == n;
}

/// What the header says, and what DecodeImageFile needs besides: the format and the file size.
struct Header {
    cv::Size size;
    bool png = false;
    std::uint64_t file_bytes = 0;
};

Header ReadHeader(const std::string& path) {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec)) throw IoError(path, "file does not exist");
    HeaderBytes f(path);
    std::uint8_t m[8] = {0};
    if (!f.Read(0, std::min<std::uint64_t>(f.size(), 8), m) || f.size() < 4) {
        f.Fail("not an image (too short)");
    }
    Dims d;
    const bool png = m[0] == 0x89 && m[1] == 'P' && m[2] == 'N' && m[3] == 'G';
    if (png) {
        d = PngSize(f);
    } else if (m[0] == 0xFF && m[1] == 0xD8) {
        d = JpegSize(f);
    } else if (m[0] == 'P' && m[1] >= '1' && m[1] <= '6') {
        d = PnmSize(f);
    } else if ((m[0] == 'I' && m[1] == 'I') || (m[0] == 'M' && m[1] == 'M')) {
        d = TiffSize(f);
    } else if (m[0] == 'B' && m[1] == 'M') {
        d = BmpSize(f);
    } else {
        f.Fail("unsupported image format (vantage reads PNG, JPEG, PGM/PPM, TIFF and BMP)");
    }
    if (d.width <= 0 || d.height <= 0) f.Fail("image header claims an empty image");
    if (d.width > kMaxImagePixels || d.height > kMaxImagePixels ||
        d.width * d.height > kMaxImagePixels) {
        f.Fail("image header claims " + std::to_string(d.width) + "x" + std::to_string(d.height) +
               " pixels, more than vantage's limit of " + std::to_string(kMaxImagePixels) +
               " (corrupt file?)");
    }
    return {{static_cast<int>(d.width), static_cast<int>(d.height)}, png, f.size()};
}

/// Fails unless every chunk of the PNG of `size` bytes that read(offset, n, out) gives lies
/// within it, up to IEND (a file that ends before IEND is left to the decoder). libpng allocates
/// a chunk's claimed length before reading it: a 71-byte file claiming a 1 GiB text chunk
/// made it allocate 1 GiB.
template <typename Read>
void CheckPngChunks(const std::string& path, std::uint64_t size, Read&& read) {
    std::uint64_t offset = 8;
    std::uint8_t h[8];
    while (offset + 8 <= size && read(offset, sizeof h, h)) {
        const std::uint64_t length = Be32(h);
        const std::string type(reinterpret_cast<const char*>(h + 4), 4);
        if (length > 0x7fffffffu || offset + 12 + length > size) {
            throw IoError(path, "corrupt or truncated PNG: chunk '" + type + "' at byte " +
                                    std::to_string(offset) + " claims " + std::to_string(length) +
                                    " bytes, past the end of the file (" + std::to_string(size) +
                                    " bytes)");
        }
        if (type == "IEND") return;
        offset += 12 + length;
    }
}

}  // namespace

cv::Size ReadImageHeaderSize(const std::string& path) { return ReadHeader(path).size; }

cv::Mat DecodeImageFile(const std::string& path, int flags) {
    cv::Mat img;
    DecodeImageFile(path, flags, &img);
    return img;
}

void DecodeImageFile(const std::string& path, int flags, cv::Mat* out) {
    const Header header = ReadHeader(path);
    try {
        // A PNG in memory: DecodePng's encodings decode fast, the rest through OpenCV. Not a
        // file larger than its pixels could need (8 bytes each, plus 1 MiB of other chunks):
        // that one OpenCV streams from disk, as before, instead of it being read whole.
        const std::uint64_t plausible =
            8ull * static_cast<std::uint64_t>(header.size.area()) + (1ull << 20);
        if (header.png && header.file_bytes <= plausible) {
            thread_local std::vector<std::uint8_t> bytes;
            if (!ReadWholeFile(path, &bytes)) throw IoError(path, "cannot read the image file");
            if (!DecodePng(bytes.data(), bytes.size(), flags, out)) {
                // OpenCV's libpng, which believes chunk lengths: check them first.
                CheckPngChunks(path, bytes.size(),
                               [&](std::uint64_t offset, std::size_t n, std::uint8_t* o) {
                                   if (offset > bytes.size() || n > bytes.size() - offset)
                                       return false;
                                   std::copy_n(bytes.data() + offset, n, o);
                                   return true;
                               });
                *out = cv::imdecode(bytes, flags);
            }
            if (bytes.capacity() > kKeptScratchBytes) std::vector<std::uint8_t>().swap(bytes);
        } else {
            if (header.png) {
                HeaderBytes f(path);
                CheckPngChunks(path, f.size(),
                               [&](std::uint64_t offset, std::size_t n, std::uint8_t* o) {
                                   return f.Read(offset, n, o);
                               });
            }
            *out = cv::imread(path, flags);
        }
    } catch (const cv::Exception& e) {
        throw IoError(path, std::string("cannot decode the image: ") + e.what());
    }
    if (out->empty()) throw IoError(path, "cannot decode the image (truncated or not an image)");
}

}  // namespace vantage::internal
