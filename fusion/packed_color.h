#pragma once
/// @file
/// The colour grid's voxel value: BGR in [0, 255] in steps of kColorStep (1/4), as three 10-bit
/// fields of one int32 (4 bytes a voxel instead of a Vec3s's 12). Bits 0-9 hold B, 10-19 G and
/// 20-29 R, each as round(value / kColorStep) in [0, kColorCodeMax]; bits 30-31 are 0, so every
/// code is a non-negative int32 and 0 (the grid's background) is black. The fusion keeps its
/// running average unbiased at this precision by dithering (fusion/internal/tsdf_update.h).

#include <algorithm>
#include <cmath>
#include <cstdint>

#include <Eigen/Core>
#include <openvdb/openvdb.h>

namespace vantage {

/// The colour grid of a TsdfVolume: one EncodeColor code per voxel.
using ColorGrid = openvdb::Int32Grid;

inline constexpr float kColorStep = 0.25f;         // colour units (8-bit levels) per code step
inline constexpr int kColorCodeBits = 10;          // bits per channel
inline constexpr std::int32_t kColorCodeMax = 1020;  // 255 / kColorStep
inline constexpr std::int32_t kColorCodeMask = (1 << kColorCodeBits) - 1;

/// Channel c (0 = B, 1 = G, 2 = R) of a packed colour as its code in [0, kColorCodeMax].
inline std::int32_t ColorCode(std::int32_t packed, int c) {
    return (packed >> (kColorCodeBits * c)) & kColorCodeMask;
}

/// Packs three channel codes, each in [0, kColorCodeMax].
inline std::int32_t PackColorCodes(std::int32_t b, std::int32_t g, std::int32_t r) {
    return b | (g << kColorCodeBits) | (r << (2 * kColorCodeBits));
}

/// The nearest packed colour to bgr (B, G, R in [0, 255]; values outside are clamped, NaN
/// gives 0). Exact for multiples of kColorStep, so for every 8-bit colour.
inline std::int32_t EncodeColor(const Eigen::Vector3f& bgr) {
    const auto code = [](float v) {
        const float c = std::round(v / kColorStep);
        // !(c > 0) also catches NaN.
        return !(c > 0.f) ? 0 : static_cast<std::int32_t>(std::min(c, float{kColorCodeMax}));
    };
    return PackColorCodes(code(bgr.x()), code(bgr.y()), code(bgr.z()));
}

/// BGR in [0, 255] (multiples of kColorStep) of a packed colour.
inline Eigen::Vector3f DecodeColor(std::int32_t packed) {
    return Eigen::Vector3f(static_cast<float>(ColorCode(packed, 0)),
                           static_cast<float>(ColorCode(packed, 1)),
                           static_cast<float>(ColorCode(packed, 2))) *
           kColorStep;
}

}  // namespace vantage
