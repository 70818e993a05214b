#pragma once
/// @file
/// Connected components of the variables of an inpainting problem: the unknown pixels, plus the
/// known pixels within ring_px of them when a data term makes those variables too.

#include <cstdint>
#include <cstring>
#include <opencv2/core.hpp>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <vector>
#ifdef __SSE2__
#include <emmintrin.h>
#endif

namespace vantage::dibr_internal {

/// Calls f(k) for k in [k0, k1): in parallel chunks of rows when `parallel` (f must then write
/// only what belongs to row k), else in order.
template <typename F>
void ForRows(int k0, int k1, bool parallel, F&& f) {
    if (!parallel) {
        for (int k = k0; k < k1; ++k) f(k);
        return;
    }
    tbb::parallel_for(tbb::blocked_range<int>(k0, k1, 8), [&](const tbb::blocked_range<int>& r) {
        for (int k = r.begin(); k != r.end(); ++k) f(k);
    });
}

/// Bit 7 of the first zero byte of w (little-endian) is the lowest set bit of this (bits above
/// it may be set wrongly; the lowest is exact); 0 when no byte is zero.
inline std::uint64_t ZeroBytes(std::uint64_t w) {
    return (w - 0x0101010101010101ull) & ~w & 0x8080808080808080ull;
}

/// The first byte at or after x (before W) that is zero (`zero` true) or non-zero; W if none.
/// Sixteen (SSE2) or eight bytes at a time: holes are a small part of a depth map, and long runs
/// of either kind are common.
inline int NextByte(const std::uint8_t* m, int x, int W, bool zero) {
#ifdef __SSE2__
    const __m128i z = _mm_setzero_si128();
    for (; x + 16 <= W; x += 16) {
        const __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(m + x));
        auto hit = static_cast<unsigned>(_mm_movemask_epi8(_mm_cmpeq_epi8(v, z)));
        if (!zero) hit ^= 0xffffu;
        if (hit != 0) return x + __builtin_ctz(hit);
    }
#endif
    for (; x + 8 <= W; x += 8) {
        std::uint64_t w;
        std::memcpy(&w, m + x, 8);
        const std::uint64_t hit = zero ? ZeroBytes(w) : w;
        if (hit != 0) return x + (__builtin_ctzll(hit) >> 3);
    }
    for (; x < W; ++x) {
        if ((m[x] == 0) == zero) return x;
    }
    return W;
}

/// A run of variables in one image row: columns [x0, x1].
struct Run {
    int y, x0, x1;
};

/// Components of one image. Component c has label c + 1 in labels (0 = not a variable);
/// components are numbered in raster order of their first pixel. Kept between calls of
/// FindComponents, which clears only the previous variables' labels (the runs) when the image
/// size is unchanged: callers do not write to it.
struct Components {
    cv::Mat1i labels;
    std::vector<cv::Rect> boxes;  // bounding box of each component's variables
    std::vector<int> areas;       // variables per component
    std::vector<int> order;       // components by decreasing area, then increasing index
    std::vector<Run> runs;        // the variables' runs in raster order
    std::vector<int> row_runs;    // row y's runs are runs[row_runs[y], row_runs[y + 1])
    std::vector<int> run_label;   // component of each run
    // Component c's runs, in raster order, are runs[component_runs[k]] for k in
    // [component_runs_begin[c], component_runs_begin[c + 1]).
    std::vector<int> component_runs, component_runs_begin;
    std::vector<int> scratch;
};

/// Labels the variables with 8-connectivity, which separates components that share no dual
/// node: the forward-difference gradient at x couples x, x + (1, 0) and x + (0, 1), so two
/// variables in one node are at most a diagonal step apart. Deterministic. Runs of variables row
/// by row, joined by union-find with the runs of the row above that they touch: the cost is a
/// scan of the mask (8 known pixels at a time) plus the runs, not a pass over every pixel's
/// neighbours.
void FindComponents(const cv::Mat1b& known, int ring_px, Components* out);

}  // namespace vantage::dibr_internal
