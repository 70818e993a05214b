#pragma once
/// @file
/// Min and max of the usable depth over square pixel tiles at power-of-two sizes: conservative
/// depth bounds for a pixel rectangle in a few lookups. The fusion uses them to find the leaves
/// the truncation band touches and to skip the voxels of a leaf that cannot be in it.

#include <tbb/blocked_range.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

#include "datasets/types.h"

namespace vantage::internal {

/// Depth bounds of a pixel set; empty() when it holds no usable depth.
struct DepthRange {
    float lo = std::numeric_limits<float>::infinity();
    float hi = -std::numeric_limits<float>::infinity();
    bool empty() const { return !(lo <= hi); }
    void Add(const DepthRange& o) {
        lo = std::min(lo, o.lo);
        hi = std::max(hi, o.hi);
    }
};

/// Level 0 holds 4x4-pixel tiles, level l tiles of 4 * 2^l pixels; each tile keeps the min and
/// max depth of its pixels whose depth lies in [depth_min_m, depth_max_m] (0, NaN and
/// out-of-range pixels never count). Build reuses its buffers across frames.
class DepthRangePyramid {
   public:
    static constexpr int kBaseLog2 = 2;  // level 0 tiles are 4x4 px
    static constexpr int kMaxSpan = 6;   // a query reads at most kMaxSpan^2 tiles

    /// Rebuilds the pyramid of depth (metres, any size) and usable(). Parallel over tile rows;
    /// the result does not depend on the thread count. Returns the number of usable pixels.
    std::size_t Build(const DepthImage& depth, float depth_min_m, float depth_max_m) {
        width_ = depth.cols;
        height_ = depth.rows;
        int w = (width_ + (1 << kBaseLog2) - 1) >> kBaseLog2;
        int h = (height_ + (1 << kBaseLog2) - 1) >> kBaseLog2;
        std::size_t n_levels = 0;
        for (;;) {
            if (levels_.size() <= n_levels) levels_.emplace_back();
            Level& L = levels_[n_levels++];
            L.w = w;
            L.h = h;
            L.lo.resize(static_cast<std::size_t>(w) * h);
            L.hi.resize(static_cast<std::size_t>(w) * h);
            if (w == 1 && h == 1) break;
            w = (w + 1) >> 1;
            h = (h + 1) >> 1;
        }
        levels_.resize(n_levels);
        const float dmin = depth_min_m, dmax = depth_max_m;
        const float inf = std::numeric_limits<float>::infinity();
        usable_.resize(static_cast<std::size_t>(width_) * height_ + 1);
        usable_.back() = -inf;  // the sentinel pixel
        Level& L0 = levels_[0];
        const int W = width_, tw = L0.w;
        const std::size_t acc_w = static_cast<std::size_t>(tw) << kBaseLog2;  // >= W
        acc_lo_.resize(acc_w * L0.h);
        acc_hi_.resize(acc_w * L0.h);
        const std::size_t valid = tbb::parallel_reduce(
            tbb::blocked_range<int>(0, L0.h), std::size_t{0},
            [&](const tbb::blocked_range<int>& r, std::size_t count) {
                // Per tile row: element-wise min/max over its pixel rows (vectorizable),
                // then over each tile's columns.
                for (int ty = r.begin(); ty < r.end(); ++ty) {
                    float* const lo = acc_lo_.data() + static_cast<std::size_t>(ty) * acc_w;
                    float* const hi = acc_hi_.data() + static_cast<std::size_t>(ty) * acc_w;
                    std::fill(lo, lo + acc_w, inf);
                    std::fill(hi, hi + acc_w, -inf);
                    const int v_end = std::min(height_, (ty + 1) << kBaseLog2);
                    for (int v = ty << kBaseLog2; v < v_end; ++v) {
                        const float* const row = depth.ptr<float>(v);
                        float* const out = usable_.data() + static_cast<std::size_t>(v) * W;
                        unsigned n = 0;
                        for (int u = 0; u < W; ++u) {
                            const float d = row[u];
                            const bool ok = d >= dmin && d <= dmax;  // false for NaN
                            n += ok;
                            out[u] = ok ? d : -inf;
                            lo[u] = std::min(lo[u], ok ? d : inf);
                            hi[u] = std::max(hi[u], out[u]);
                        }
                        count += n;
                    }
                    float* const tlo = L0.lo.data() + static_cast<std::size_t>(ty) * tw;
                    float* const thi = L0.hi.data() + static_cast<std::size_t>(ty) * tw;
                    for (int tx = 0; tx < tw; ++tx) {
                        const int u0 = tx << kBaseLog2;
                        float a = lo[u0], b = hi[u0];
                        for (int k = 1; k < (1 << kBaseLog2); ++k) {
                            a = std::min(a, lo[u0 + k]);  // padding past W holds +-inf
                            b = std::max(b, hi[u0 + k]);
                        }
                        tlo[tx] = a;
                        thi[tx] = b;
                    }
                }
                return count;
            },
            [](std::size_t a, std::size_t b) { return a + b; });
        for (std::size_t l = 1; l < levels_.size(); ++l) {
            const Level& F = levels_[l - 1];
            Level& C = levels_[l];
            for (int ty = 0; ty < C.h; ++ty) {
                for (int tx = 0; tx < C.w; ++tx) {
                    DepthRange r;
                    for (int dy = 0; dy < 2; ++dy) {
                        for (int dx = 0; dx < 2; ++dx) {
                            const int fx = 2 * tx + dx, fy = 2 * ty + dy;
                            if (fx < F.w && fy < F.h) r.Add(F.At(fx, fy));
                        }
                    }
                    C.Set(tx, ty, r);
                }
            }
        }
        return valid;
    }

    /// Bounds of the usable depth over pixels [u0, u1] x [v0, v1] (inclusive, clamped to the
    /// image): a superset of the pixels' own, exact when the rectangle is tile-aligned.
    DepthRange Query(int u0, int v0, int u1, int v1) const {
        u0 = std::max(u0, 0);
        v0 = std::max(v0, 0);
        u1 = std::min(u1, width_ - 1);
        v1 = std::min(v1, height_ - 1);
        DepthRange r;
        if (u0 > u1 || v0 > v1) return r;
        std::size_t l = 0;
        int s = kBaseLog2;
        while (l + 1 < levels_.size() &&
               ((u1 >> s) - (u0 >> s) >= kMaxSpan || (v1 >> s) - (v0 >> s) >= kMaxSpan)) {
            ++l;
            ++s;
        }
        const Level& L = levels_[l];
        for (int ty = v0 >> s; ty <= (v1 >> s); ++ty) {
            for (int tx = u0 >> s; tx <= (u1 >> s); ++tx) r.Add(L.At(tx, ty));
        }
        return r;
    }

    /// Tiles of level l: their count along u and v, and the range of tile (tx, ty).
    int TilesX(int l) const { return levels_[static_cast<std::size_t>(l)].w; }
    int TilesY(int l) const { return levels_[static_cast<std::size_t>(l)].h; }
    DepthRange Tile(int l, int tx, int ty) const {
        return levels_[static_cast<std::size_t>(l)].At(tx, ty);
    }
    int levels() const { return static_cast<int>(levels_.size()); }
    /// The depth image with every unusable pixel set to -infinity (row-major, width() floats a
    /// row), so that d - z < -trunc rejects it without a test of its own.
    const float* usable() const { return usable_.data(); }
    /// Index of an extra pixel of usable() after the image, always -infinity.
    std::int32_t sentinel() const { return static_cast<std::int32_t>(width_) * height_; }
    int width() const { return width_; }
    int height() const { return height_; }

   private:
    struct Level {
        int w = 0, h = 0;
        std::vector<float> lo, hi;
        DepthRange At(int x, int y) const {
            const std::size_t i = static_cast<std::size_t>(y) * w + x;
            return {lo[i], hi[i]};
        }
        void Set(int x, int y, const DepthRange& r) {
            const std::size_t i = static_cast<std::size_t>(y) * w + x;
            lo[i] = r.lo;
            hi[i] = r.hi;
        }
    };
    std::vector<Level> levels_;
    std::vector<float> usable_;
    std::vector<float> acc_lo_, acc_hi_;  // per tile row: min/max over its pixel rows
    int width_ = 0, height_ = 0;
};

}  // namespace vantage::internal
