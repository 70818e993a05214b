#pragma once
/// @file
/// Counter-based random numbers for the synthetic scene: every value is a pure function of its
/// integer coordinates (seed, frame, pixel, stream), so parallel code gives results independent
/// of the thread count and scheduling. No state, no std::mt19937 shared between threads.

#include <cmath>
#include <cstdint>

namespace vantage::internal {

/// splitmix64 finaliser (Steele, Lea, Flood 2014): a bijective 64-bit mixer.
inline std::uint64_t SplitMix64(std::uint64_t z) {
    z += 0x9e3779b97f4a7c15ULL;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}

/// Hash of an ordered tuple of integers (chained splitmix64).
inline std::uint64_t HashCombine(std::uint64_t a, std::uint64_t b) {
    return SplitMix64(SplitMix64(a) ^ b);
}
inline std::uint64_t Hash(std::uint64_t a, std::uint64_t b, std::uint64_t c) {
    return HashCombine(HashCombine(a, b), c);
}
inline std::uint64_t Hash(std::uint64_t a, std::uint64_t b, std::uint64_t c, std::uint64_t d) {
    return HashCombine(Hash(a, b, c), d);
}

/// Uniform double in [0, 1) from the top 53 bits of h.
inline double UniformFromHash(std::uint64_t h) {
    return static_cast<double>(h >> 11) * (1.0 / 9007199254740992.0);
}

/// Standard normal from two hashes (Box-Muller, cosine branch). u1 is taken in (0, 1] so the
/// logarithm is finite.
inline double NormalFromHashes(std::uint64_t h1, std::uint64_t h2) {
    const double u1 = (static_cast<double>(h1 >> 11) + 1.0) * (1.0 / 9007199254740992.0);
    const double u2 = UniformFromHash(h2);
    constexpr double kTwoPi = 6.283185307179586476925286766559;
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(kTwoPi * u2);
}

/// Smooth 2D value noise in [0, 1): hashed lattice values at integer (i, j), blended with the
/// smoothstep weight 3w^2 - 2w^3 (C1 continuous).
inline double ValueNoise2(std::uint64_t seed, double x, double y) {
    const double fx = std::floor(x), fy = std::floor(y);
    const auto ix = static_cast<std::int64_t>(fx), iy = static_cast<std::int64_t>(fy);
    const double wx = x - fx, wy = y - fy;
    const double sx = wx * wx * (3.0 - 2.0 * wx), sy = wy * wy * (3.0 - 2.0 * wy);
    auto lattice = [seed](std::int64_t i, std::int64_t j) {
        return UniformFromHash(
            Hash(seed, static_cast<std::uint64_t>(i), static_cast<std::uint64_t>(j)));
    };
    const double v00 = lattice(ix, iy), v10 = lattice(ix + 1, iy);
    const double v01 = lattice(ix, iy + 1), v11 = lattice(ix + 1, iy + 1);
    const double a = v00 + sx * (v10 - v00);
    const double b = v01 + sx * (v11 - v01);
    return a + sy * (b - a);
}

}  // namespace vantage::internal
