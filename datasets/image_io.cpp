#include "datasets/image_io.h"

#include <cctype>
#include <cmath>
#include <filesystem>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <vector>

#include "datasets/internal/image_decode.h"
#include "datasets/internal/png_decode.h"
#include "datasets/internal/png_encode.h"

namespace vantage {
namespace {

namespace fs = std::filesystem;

/// cv::imwrite to a temporary sibling, renamed into place when complete.
void WriteAtomic(const std::string& path, const cv::Mat& image, const std::vector<int>& params) {
    WriteFileAtomicWith(path, [&](const std::string& tmp) {
        try {
            return cv::imwrite(tmp, image, params);
        } catch (const cv::Exception&) {
            return false;
        }
    });
}

bool HasPngExtension(const std::string& path) {
    std::string ext = fs::path(path).extension().string();
    for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return ext == ".png";
}

/// Decodes through internal::DecodeImageFile: header size limits, OpenCV errors as IoError.
cv::Mat ReadRaw(const std::string& path, int flags) {
    return internal::DecodeImageFile(path, flags);
}

}  // namespace

void DepthEncoding::Validate() const {
    switch (kind) {
        case Kind::kScaled:
            VANTAGE_CHECK_ARG(std::isfinite(units_per_m) && units_per_m > 0,
                              "DepthEncoding::units_per_m = " << units_per_m);
            break;
        case Kind::kDisparity:
            VANTAGE_CHECK_ARG(std::isfinite(disparity_scale) && disparity_scale > 0,
                              "DepthEncoding::disparity_scale = " << disparity_scale);
            VANTAGE_CHECK_ARG(std::isfinite(focal_baseline_px_m) && focal_baseline_px_m > 0,
                              "DepthEncoding::focal_baseline_px_m = " << focal_baseline_px_m);
            break;
        case Kind::kFloatMeters:
            break;
    }
}

DepthImage ReadDepthImage(const std::string& path, const DepthEncoding& encoding) {
    encoding.Validate();
    // The file's samples only live until they are converted: a per-thread scratch Mat, whose
    // buffer the PNG decoder reuses frame after frame.
    thread_local cv::Mat raw;
    internal::DecodeImageFile(path, cv::IMREAD_ANYDEPTH | cv::IMREAD_GRAYSCALE, &raw);
    DepthImage depth(raw.rows, raw.cols, 0.f);
    if (encoding.kind == DepthEncoding::Kind::kFloatMeters) {
        if (raw.type() != CV_32FC1) {
            throw IoError(path, "expected a 32-bit float depth image in metres");
        }
        for (int v = 0; v < raw.rows; ++v) {
            const float* in = raw.ptr<float>(v);
            float* out = depth[v];
            for (int u = 0; u < raw.cols; ++u) out[u] = IsValidDepth(in[u]) ? in[u] : 0.f;
        }
        return depth;
    }
    if (raw.type() != CV_16UC1 && raw.type() != CV_8UC1) {
        throw IoError(path, "expected an 8- or 16-bit single-channel depth image");
    }
    cv::Mat raw16 = raw;
    if (raw.type() != CV_16UC1) raw.convertTo(raw16, CV_16U);
    const std::uint32_t invalid = encoding.invalid_value;
    if (encoding.kind == DepthEncoding::Kind::kScaled) {
        const double inv = 1.0 / encoding.units_per_m;
        for (int v = 0; v < raw16.rows; ++v) {
            const std::uint16_t* in = raw16.ptr<std::uint16_t>(v);
            float* out = depth[v];
            for (int u = 0; u < raw16.cols; ++u) {
                const std::uint16_t s = in[u];
                out[u] = (s == 0 || s == invalid) ? 0.f : static_cast<float>(s * inv);
            }
        }
    } else {
        const double fb = encoding.focal_baseline_px_m, scale = encoding.disparity_scale;
        for (int v = 0; v < raw16.rows; ++v) {
            const std::uint16_t* in = raw16.ptr<std::uint16_t>(v);
            float* out = depth[v];
            for (int u = 0; u < raw16.cols; ++u) {
                const std::uint16_t s = in[u];
                out[u] = (s == 0 || s == invalid) ? 0.f : static_cast<float>(fb * scale / s);
            }
        }
    }
    return depth;
}

ColorImage ReadColorImage(const std::string& path) {
    cv::Mat raw = ReadRaw(path, cv::IMREAD_COLOR);
    if (raw.depth() != CV_8U) raw.convertTo(raw, CV_8U, 1.0 / 257.0);
    if (raw.channels() != 3) throw IoError(path, "cannot convert the image to 3-channel colour");
    return ColorImage(raw);
}

void WriteImage(const std::string& path, const cv::Mat& image) {
    // Depth maps and colour views through vantage's PNG encoder (internal/png_encode.h); every
    // other type and format through cv::imwrite.
    thread_local std::vector<std::uint8_t> png;
    if (HasPngExtension(path) && internal::EncodePng(image, &png)) {
        WriteFileAtomic(path, png.data(), png.size());
        if (png.capacity() > internal::kKeptScratchBytes) std::vector<std::uint8_t>().swap(png);
        return;
    }
    WriteAtomic(path, image, {});
}

void WriteDepthPng(const std::string& path, const DepthImage& depth_m, double units_per_m) {
    VANTAGE_CHECK_ARG(std::isfinite(units_per_m) && units_per_m > 0,
                      "WriteDepthPng units_per_m = " << units_per_m);
    cv::Mat_<std::uint16_t> out(depth_m.rows, depth_m.cols, std::uint16_t{0});
    for (int v = 0; v < depth_m.rows; ++v) {
        const float* in = depth_m[v];
        std::uint16_t* o = out[v];
        for (int u = 0; u < depth_m.cols; ++u) {
            if (!IsValidDepth(in[u])) continue;
            const double s = std::round(in[u] * units_per_m);
            o[u] = (s >= 1 && s <= 65535) ? static_cast<std::uint16_t>(s) : 0;
        }
    }
    WriteImage(path, out);
}

void WriteDepthTiff(const std::string& path, const DepthImage& depth_m) {
    WriteAtomic(path, depth_m, {cv::IMWRITE_TIFF_COMPRESSION, 1});
}

}  // namespace vantage
