#pragma once
/// @file
/// Per-voxel TSDF maths as small pure functions, unit-tested on their own.

#include <algorithm>
#include <cstdint>

#include "fusion/packed_color.h"
#include "fusion/tsdf_volume.h"

namespace vantage::internal {

/// Weight of one observation at signed distance sdf_m (> 0 in front of the surface).
/// Returns 0 for observations that must not count.
inline float ObservationWeight(Weighting mode, float sdf_m, float trunc_m) {
    if (sdf_m < -trunc_m) return 0.f;
    if (mode == Weighting::kConstant || sdf_m >= 0.f) return 1.f;
    return 1.f + sdf_m / trunc_m;  // linear from 1 at the surface to 0 at -trunc
}

/// Running weighted average of a TSDF voxel (Curless and Levoy 1996):
/// D' = (W D + w d) / (W + w), W' = min(W + w, max_weight) (no cap when max_weight <= 0).
struct VoxelUpdate {
    float tsdf;
    float weight;
};
inline VoxelUpdate FuseVoxel(float tsdf, float weight, float sdf_obs, float w_obs,
                             float max_weight) {
    const float w_sum = weight + w_obs;
    VoxelUpdate out;
    out.tsdf = (weight * tsdf + w_obs * sdf_obs) / w_sum;
    out.weight = max_weight > 0.f ? std::min(w_sum, max_weight) : w_sum;
    return out;
}

/// The colour running average (the TSDF's, same alpha) on the packed grid, kept from stalling by
/// dithered rounding. Rounding each update to the nearest code stalls: once alpha |x - c| falls
/// under half a step, an observation changes nothing (8-bit codes stop at about 93 when a voxel
/// of 0 then sees 100 two hundred times). floor(y + t) with t uniform in [0, 1) has mean y; t
/// comes from a golden-ratio Weyl sequence in the frame number, offset per voxel (a hash of its
/// leaf plus a Weyl sequence in its offset within the leaf) and per channel by thirds.
/// Successive thresholds of one voxel are then equidistributed with low discrepancy, so its
/// rounding errors cancel within a few frames instead of adding up as independent random
/// dither's do, and neighbouring voxels do not round in step. Over voxels the error has mean 0
/// for a colour that varies about its mean; one that drifts one way for hundreds of frames is
/// led by up to a third of a step (independent random dither has no lead there, but errors
/// about three times larger at worst). Everything is a function of (ijk, frame): the result
/// does not depend on the thread count.
inline constexpr std::uint32_t kGoldenWeyl = 0x9E3779B9u;  // 2^32 / golden ratio
inline constexpr std::uint32_t kPlasticWeyl = 0xC13FA9A9u;  // 2^32 / plastic number
inline constexpr std::uint32_t kThirdWeyl = 0x55555555u;    // 2^32 / 3

/// The dither state of the voxels of the leaf at leaf_origin at frame `frame` (frames
/// integrated before it): a hash of the origin (three odd multipliers, then Murmur3's
/// finalizer) plus frame / golden ratio, in 32-bit fixed point (unsigned arithmetic wraps).
inline std::uint32_t LeafColorDither(const openvdb::Coord& leaf_origin, std::uint64_t frame) {
    std::uint32_t h = static_cast<std::uint32_t>(leaf_origin.x()) * 0x8DA6B343u ^
                      static_cast<std::uint32_t>(leaf_origin.y()) * 0xD8163841u ^
                      static_cast<std::uint32_t>(leaf_origin.z()) * 0xCB1AB31Fu;
    h ^= h >> 16;
    h *= 0x85EBCA6Bu;
    h ^= h >> 13;
    h *= 0xC2B2AE35u;
    h ^= h >> 16;
    return h + static_cast<std::uint32_t>(frame) * kGoldenWeyl;
}

/// The dither state of voxel `offset` (LeafNode::coordToOffset) of that leaf.
inline std::uint32_t VoxelColorDither(std::uint32_t leaf_dither, openvdb::Index offset) {
    return leaf_dither + static_cast<std::uint32_t>(offset) * kPlasticWeyl;
}

inline constexpr int kColorFracBits = 20;  // fraction bits of alpha, of y and of the threshold

/// x / kColorStep a for one channel x in [0, 255] and a fixed-point alpha a <= 2^20: exact for
/// 8-bit x (at most kColorCodeMax 2^20 < 2^30), floored for float x (tests).
inline std::uint32_t WeightedObservation(unsigned char x, std::uint32_t a) {
    return (std::uint32_t{x} << 2) * a;  // / kColorStep = * 4
}
inline std::uint32_t WeightedObservation(float x, std::uint32_t a) {
    const auto x_fixed = static_cast<std::uint64_t>(
        static_cast<std::int32_t>(x * static_cast<float>(1 << (kColorFracBits + 2))));
    return static_cast<std::uint32_t>((x_fixed * a) >> kColorFracBits);
}

/// One colour observation bgr (B, G, R in [0, 255]: 8-bit, or float for tests) fused into a
/// packed colour with weight fraction alpha = w / (W + w) in (0, 1]: code q of each channel
/// becomes floor(y + t), y = q (1 - alpha) + (x / kColorStep) alpha, for the threshold
/// t = frac(dither / 2^32 + c / 3). In 32-bit integers with kColorFracBits fraction bits
/// (alpha rounded to them, the threshold truncated), exact for 8-bit x: a constant colour stays
/// on its code, alpha = 1 (a voxel's first observation) gives bgr dithered to a code (exactly
/// bgr for 8-bit colours), and y, a convex combination, keeps every code in range. An alpha
/// under 2^-21 (over two million observations) changes nothing.
template <typename T>
inline std::int32_t FuseColor(std::int32_t packed,
                              const T bgr[3],
                              float alpha,
                              std::uint32_t dither) {
    constexpr int kF = kColorFracBits;
    // alpha in (0, 1]: through int32 (unsigned conversions branch on x86-64).
    const auto a = static_cast<std::uint32_t>(
        static_cast<std::int32_t>(alpha * static_cast<float>(1 << kF) + 0.5f));
    const std::uint32_t a_keep = (1u << kF) - a;
    std::int32_t out = 0;
    for (int c = 0; c < 3; ++c) {
        const auto q = static_cast<std::uint32_t>(ColorCode(packed, c));
        const std::uint32_t y = q * a_keep + WeightedObservation(bgr[c], a);  // y 2^20 < 2^30
        const std::uint32_t t = (dither + static_cast<std::uint32_t>(c) * kThirdWeyl) >> (32 - kF);
        out |= static_cast<std::int32_t>((y + t) >> kF) << (kColorCodeBits * c);
    }
    return out;
}

}  // namespace vantage::internal
