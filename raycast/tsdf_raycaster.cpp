#include "raycast/tsdf_raycaster.h"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <optional>

#include "fusion/packed_color.h"

namespace vantage {
namespace {

using openvdb::Coord;
using FloatTree = openvdb::FloatGrid::TreeType;
using FloatLeaf = FloatTree::LeafNodeType;
using ColorTree = ColorGrid::TreeType;
constexpr int kTile = 8;  // pixels per range-map tile edge
constexpr int kMid = 2;   // spacing of the finest grid; the last pixels resolve from it
// Coarse neighbours whose hits differ by at most this many voxels (times the depth in metres,
// beyond 1 m) are taken to see one surface.
constexpr float kCoarseSpreadVoxels = 3.f;
constexpr float kInf = std::numeric_limits<float>::infinity();
// Least interpolation weight of observed corners for a trilinear sample to count.
constexpr float kMinCellWeight = 0.75f;
// The flat tolerance of the grid before the last one, as a fraction of interpolate_flat_voxels.
constexpr float kUpFlatScale = 0.4f;
// A bracketed point of the 2-pixel grid whose second difference along a row (or column) exceeds
// the flat tolerance still counts as flat along it when its mean second difference over twice the
// spacing does not and its two neighbours' depths differ by at most this many voxels.
constexpr float kFlatSteepVoxels = 3.f;
// Samples a resolve's first bracket walks on when its samples lie on one side of the surface: the
// fused surface's noise puts many crossings a voxel or two off the prediction, which a walk finds
// for a fraction of a march's cost.
constexpr int kBracketWalk = 2;

/// floor() to int without a libm call.
inline int FloorInt(float x) {
    const int i = static_cast<int>(x);
    return i - (x < static_cast<float>(i));
}

/// Bilinear weights of a grid cell's corners (top left, top right, bottom left, bottom right) at
/// position (au, av) in the cell.
inline std::array<float, 4> CellWeights(float au, float av) {
    return {(1 - au) * (1 - av), au * (1 - av), (1 - au) * av, au * av};
}

inline int LeafOffset(int x, int y, int z) { return ((x & 7) << 6) | ((y & 7) << 3) | (z & 7); }

/// The camera in the volume frame, lengths in voxels.
struct Camera {
    Eigen::Matrix3f R;  // volume_from_cam rotation
    Eigen::Vector3f C;  // camera centre, voxels
    float fx, fy, cx, cy;
    int width, height;
    float voxel_m;
    float inv_fx, inv_fy, inv_voxel_m;  // their reciprocals: no division per ray

    /// Ray direction (voxels per metre of z-depth) of pixel (u, v).
    Eigen::Vector3f Direction(float u, float v) const {
        return R * Eigen::Vector3f((u - cx) * inv_fx, (v - cy) * inv_fy, 1.f) * inv_voxel_m;
    }
};

/// A half-space n.x + d >= 0 (x in voxels).
struct Plane {
    Eigen::Vector3f n;
    float d;
};

/// The frustum's side planes and its near (and optionally far) plane.
struct Frustum {
    std::array<Plane, 6> planes;
    int count = 0;

    /// False when the axis-aligned box [lo, hi] (voxels) lies wholly outside one plane.
    bool Intersects(const Eigen::Vector3f& lo, const Eigen::Vector3f& hi) const {
        for (int i = 0; i < count; ++i) {
            const Plane& p = planes[i];
            // The box corner farthest along the plane normal.
            const Eigen::Vector3f v(p.n.x() >= 0 ? hi.x() : lo.x(), p.n.y() >= 0 ? hi.y() : lo.y(),
                                    p.n.z() >= 0 ? hi.z() : lo.z());
            if (p.n.dot(v) + p.d < 0.f) return false;
        }
        return true;
    }
};

Frustum MakeFrustum(const Camera& cam, float near_m, float far_m) {
    Frustum f;
    const float u0 = -0.5f, v0 = -0.5f, u1 = cam.width - 0.5f, v1 = cam.height - 0.5f;
    const std::array<Eigen::Vector3f, 4> corner = {cam.Direction(u0, v0), cam.Direction(u1, v0),
                                                   cam.Direction(u1, v1), cam.Direction(u0, v1)};
    const Eigen::Vector3f forward = cam.R.col(2);
    for (int i = 0; i < 4; ++i) {
        Eigen::Vector3f n = corner[i].cross(corner[(i + 1) % 4]).normalized();
        if (n.dot(forward) < 0) n = -n;  // inside is where the optical axis is
        f.planes[f.count++] = {n, -n.dot(cam.C)};
    }
    const float near_vox = near_m / cam.voxel_m;
    f.planes[f.count++] = {forward, -forward.dot(cam.C) - near_vox};
    if (far_m > 0) f.planes[f.count++] = {-forward, forward.dot(cam.C) + far_m / cam.voxel_m};
    return f;
}

/// Index box of a leaf's active (observed) voxels, from its mask words: offset (x << 6) |
/// (y << 3) | z puts x in the word, y in the byte and z in the bit. Requires a non-empty leaf.
openvdb::CoordBBox ActiveBox(const FloatLeaf& leaf) {
    const auto& mask = leaf.getValueMask();
    int x0 = 8, x1 = -1, y0 = 8, y1 = -1;
    std::uint64_t any = 0;
    for (int x = 0; x < 8; ++x) {
        const auto w = mask.getWord<std::uint64_t>(x);
        if (w == 0) continue;
        x0 = std::min(x0, x);
        x1 = x;
        any |= w;
    }
    unsigned z_bits = 0;
    for (int y = 0; y < 8; ++y) {
        const unsigned b = static_cast<unsigned>(any >> (8 * y)) & 0xffu;
        if (b == 0) continue;
        y0 = std::min(y0, y);
        y1 = y;
        z_bits |= b;
    }
    const int z0 = __builtin_ctz(z_bits), z1 = 31 - __builtin_clz(z_bits);
    const Coord o = leaf.origin();
    return {o.offsetBy(x0, y0, z0), o.offsetBy(x1, y1, z1)};
}

using FrustumLeaf = TsdfRaycaster::FrustumLeaf;

/// Dense index of the frustum's leaves: one int per 8-voxel cell of their bounding box.
struct LeafIndex {
    const FrustumLeaf* leaves = nullptr;
    const std::int32_t* cells = nullptr;  // (x * ny + y) * nz + z, -1 = no leaf
    int gx = 0, gy = 0, gz = 0;           // first cell (leaf origin / 8)
    int nx = 0, ny = 0, nz = 0;

    /// Position in cells of the cell (x, y, z), counted from the first; each in [0, n).
    std::size_t Offset(int x, int y, int z) const {
        return (static_cast<std::size_t>(x) * ny + y) * nz + z;
    }

    /// Index of the leaf with origin (ox, oy, oz) (multiples of 8), -1 if none.
    int Find(int ox, int oy, int oz) const {
        const unsigned x = static_cast<unsigned>((ox >> 3) - gx),
                       y = static_cast<unsigned>((oy >> 3) - gy),
                       z = static_cast<unsigned>((oz >> 3) - gz);
        if (x >= static_cast<unsigned>(nx) || y >= static_cast<unsigned>(ny) ||
            z >= static_cast<unsigned>(nz))
            return -1;
        return cells[Offset(x, y, z)];
    }
};

/// Ray C + z D (voxels, z = z-depth in m; inv_D = 1 / D per axis) against box [lo, hi]: the z
/// interval inside it, empty (z_in > z_out) when the ray misses it.
inline void ClipRay(const Eigen::Vector3f& C,
                    const Eigen::Vector3f& D,
                    const Eigen::Vector3f& inv_D,
                    const Eigen::Vector3f& lo,
                    const Eigen::Vector3f& hi,
                    float* z_in,
                    float* z_out) {
    for (int a = 0; a < 3; ++a) {
        if (D[a] == 0.f) {
            if (C[a] < lo[a] || C[a] > hi[a]) *z_out = -kInf;
            continue;
        }
        const float inv = inv_D[a];
        const float t0 = (lo[a] - C[a]) * inv, t1 = (hi[a] - C[a]) * inv;
        *z_in = std::max(*z_in, std::min(t0, t1));
        *z_out = std::min(*z_out, std::max(t0, t1));
    }
}

/// The first z >= z0 at which the ray C + z D (voxels; z = z-depth, m) lies in the observed box of
/// a leaf of the index, in nearest-voxel terms (voxel i covers [i - 0.5, i + 0.5]): z0 itself
/// when it already does (then *box_exit is where the ray leaves that box: every z up to it lies
/// in the same leaf's box), else the box entry plus eps; kInf if no box starts before z_end. A 3D
/// DDA over the index's 8-voxel cells: empty cells cost one array read.
float SkipEmpty(const LeafIndex& index,
                const Eigen::Vector3f& C,
                const Eigen::Vector3f& D,
                const Eigen::Vector3f& inv_D,
                float z0,
                float z_end,
                float eps,
                float* box_exit) {
    // Nearest-voxel space q = p + 0.5: cell k of the index covers q in [8 (g + k), 8 (g + k + 1)).
    const Eigen::Vector3f Cq = C + Eigen::Vector3f::Constant(0.5f);
    const int g[3] = {index.gx, index.gy, index.gz}, n[3] = {index.nx, index.ny, index.nz};
    float z_in = z0, z_out = z_end;
    ClipRay(Cq, D, inv_D, Eigen::Vector3f(8.f * g[0], 8.f * g[1], 8.f * g[2]),
            Eigen::Vector3f(8.f * (g[0] + n[0]), 8.f * (g[1] + n[1]), 8.f * (g[2] + n[2])), &z_in,
            &z_out);
    if (!(z_in <= z_out)) return kInf;
    float z = z_in;
    int c[3], step[3];
    float t_next[3], t_delta[3];
    for (int a = 0; a < 3; ++a) {
        c[a] = std::clamp(FloorInt((Cq[a] + z * D[a]) * 0.125f) - g[a], 0, n[a] - 1);
        if (D[a] > 0.f) {
            step[a] = 1;
            t_next[a] = (8.f * (g[a] + c[a] + 1) - Cq[a]) * inv_D[a];
            t_delta[a] = 8.f * inv_D[a];
        } else if (D[a] < 0.f) {
            step[a] = -1;
            t_next[a] = (8.f * (g[a] + c[a]) - Cq[a]) * inv_D[a];
            t_delta[a] = -8.f * inv_D[a];
        } else {
            step[a] = 0;
            t_next[a] = kInf;
            t_delta[a] = kInf;
        }
    }
    for (;;) {
        const int i = index.cells[index.Offset(c[0], c[1], c[2])];
        if (i >= 0) {
            const openvdb::CoordBBox& b = index.leaves[i].box;
            float b_in = -kInf, b_out = kInf;
            ClipRay(C, D, inv_D,
                    Eigen::Vector3f(b.min().x() - 0.5f, b.min().y() - 0.5f, b.min().z() - 0.5f),
                    Eigen::Vector3f(b.max().x() + 0.5f, b.max().y() + 0.5f, b.max().z() + 0.5f),
                    &b_in, &b_out);
            if (b_in <= b_out && b_out >= z0) {
                if (b_in <= z0) {
                    *box_exit = b_out;
                    return z0;
                }
                return std::max(b_in, z) + eps;
            }
        }
        const int a = t_next[0] < t_next[1] ? (t_next[0] < t_next[2] ? 0 : 2)
                                            : (t_next[1] < t_next[2] ? 1 : 2);
        z = t_next[a];
        if (z > z_out) return kInf;
        c[a] += step[a];
        if (c[a] < 0 || c[a] >= n[a]) return kInf;
        t_next[a] += t_delta[a];
    }
}

/// Per-task state of the pixel loop: accessors and the current leaf.
///
/// A voxel counts as observed when its weight exceeds min_weight. Fusion activates exactly the
/// voxels it gives weight (and never lowers a weight to 0), so for min_weight 0, the default,
/// the test is the TSDF leaf's value mask and the weight grid is never read: half the memory
/// traffic of a sample.
class RayMarcher {
   public:
    /// index (optional, outliving the marcher) replaces tree probes by array reads.
    RayMarcher(const TsdfVolume& volume, float min_weight, const LeafIndex* index)
        : index_(index),
          tacc_(volume.tsdf().tree()),
          wacc_(volume.weight().tree()),
          inv_voxel_(static_cast<float>(1.0 / volume.options().voxel_size_m)),
          min_w_(min_weight),
          use_weight_(min_weight > 0.f) {}

    /// Nearest-voxel TSDF (voxels) at p; false when unobserved. Sets *missing_leaf when the
    /// voxel's leaf is not allocated.
    bool Nearest(const Eigen::Vector3f& p, float* value, bool* missing_leaf) {
        const int x = FloorInt(p.x() + 0.5f), y = FloorInt(p.y() + 0.5f),
                  z = FloorInt(p.z() + 0.5f);
        if (!Leaf(x, y, z)) {
            *missing_leaf = true;
            return false;
        }
        *missing_leaf = false;
        const int n = LeafOffset(x, y, z);
        if (!Seen(cur_, n)) return false;
        *value = cur_.tsdf[n] * inv_voxel_;
        return true;
    }

    /// The leaf of the last Nearest or Trilinear call (nullptr if not allocated).
    const FloatLeaf* leaf() const { return cur_.leaf; }

    /// ActiveBox of leaf(), which must be allocated; computed once per cached leaf.
    const openvdb::CoordBBox& LeafActiveBox() {
        if (index_) return index_->leaves[cur_index_].box;
        CacheEntry& e = cache_[Slot(origin_)];
        if (!e.valid || e.origin != origin_) {  // evicted since: compute it uncached
            scratch_box_ = ActiveBox(*cur_.leaf);
            return scratch_box_;
        }
        if (!e.has_box) {
            e.box = ActiveBox(*e.ref.leaf);
            e.has_box = true;
        }
        return e.box;
    }

    /// Trilinear TSDF (voxels) at p over the observed corners of its cell (weights renormalized);
    /// false when the observed corners carry less than kMinCellWeight of the interpolation
    /// weight. Noisy fusion leaves scattered unobserved voxels inside the band; requiring all 8
    /// corners would turn each into a hole.
    __attribute__((always_inline)) bool Trilinear(const Eigen::Vector3f& p, float* value) {
        const int x = FloorInt(p.x()), y = FloorInt(p.y()), z = FloorInt(p.z());
        const float fx = p.x() - x, fy = p.y() - y, fz = p.z() - z;
        // Inline: a cell inside one leaf with its 8 corners observed. Anything else is out of
        // line.
        if (!use_weight_ && (x & 7) != 7 && (y & 7) != 7 && (z & 7) != 7) {
            if (!Leaf(x, y, z)) return false;
            const int n = LeafOffset(x, y, z);
            const std::array<std::uint64_t, 2> w = CellMaskWords(x, n);
            if ((w[0] & w[1] & 0x303u) == 0x303u) {
                std::array<float, 8> c;
                for (int i = 0; i < 8; ++i) c[i] = cur_.tsdf[n + kCornerOffset[i]];
                *value = Lerp(c, fx, fy, fz) * inv_voxel_;
                return true;
            }
        }
        return TrilinearSlow(x, y, z, fx, fy, fz, value);
    }

   private:
    /// Offsets in a leaf of the 8 corners of the cell at offset n there (bit 2 = x, bit 1 = y,
    /// bit 0 = z), for a cell that does not straddle leaves.
    static constexpr std::array<int, 8> kCornerOffset = {0, 1, 8, 9, 64, 65, 72, 73};

    /// The current leaf's value-mask words of slabs x and x + 1 (x & 7 < 7), shifted so that bits
    /// 0, 1, 8, 9 are the observed flags of the corners of the cell at offset n.
    std::array<std::uint64_t, 2> CellMaskWords(int x, int n) const {
        const auto& mask = cur_.leaf->getValueMask();
        const int s = n & 63;
        return {mask.getWord<std::uint64_t>(x & 7) >> s,
                mask.getWord<std::uint64_t>((x & 7) + 1) >> s};
    }

    /// Trilinear of cell (x, y, z) at (fx, fy, fz) in it, any case: some corners unobserved, the
    /// weight grid read, or the cell straddling leaves.
    __attribute__((noinline)) bool TrilinearSlow(
        int x, int y, int z, float fx, float fy, float fz, float* value) {
        std::array<float, 8> c;
        std::array<bool, 8> seen;
        if ((x & 7) != 7 && (y & 7) != 7 && (z & 7) != 7) {
            if (!Leaf(x, y, z)) return false;
            const int n = LeafOffset(x, y, z);
            for (int i = 0; i < 8; ++i) c[i] = cur_.tsdf[n + kCornerOffset[i]];
            if (!use_weight_) {
                const std::array<std::uint64_t, 2> w = CellMaskWords(x, n);
                for (int i = 0; i < 8; ++i) {
                    seen[i] = (w[i >> 2] >> (((i & 2) ? 8 : 0) + (i & 1))) & 1u;
                }
            } else {
                for (int i = 0; i < 8; ++i) seen[i] = Seen(cur_, n + kCornerOffset[i]);
            }
            return Partial(c, seen, fx, fy, fz, value);
        }
        const int sx = (x & 7) == 7, sy = (y & 7) == 7, sz = (z & 7) == 7;
        // The cell straddles two leaves along one axis (7 in 8 straddling cells): four
        // corners in each, at fixed offsets, with their mask bits in one or two words per
        // leaf. This path only takes the case with both leaves there and all 8 corners
        // observed; anything else takes the general one below.
        if (!use_weight_ && sx + sy + sz == 1 && Leaf(x, y, z)) {
            const int a = sx ? 0 : sy ? 1 : 2;
            Coord next_origin = origin_;
            next_origin[a] += 8;
            const LeafRef b = Lookup(next_origin);
            if (b.leaf != nullptr) {
                const int n = LeafOffset(x, y, z), xs = x & 7;
                const auto& ma = cur_.leaf->getValueMask();
                const auto& mb = b.leaf->getValueMask();
                const float* ta = cur_.tsdf;
                const float* tb = b.tsdf;
                // Bits s.. of slabs x and x + 1 of both leaves' masks, the second's from
                // bit s - d (d: the offset of its corners before this leaf's).
                const auto both_slabs = [&](int s_, int d) {
                    return (ma.getWord<std::uint64_t>(xs) >> s_) &
                           (ma.getWord<std::uint64_t>(xs + 1) >> s_) &
                           (mb.getWord<std::uint64_t>(xs) >> (s_ - d)) &
                           (mb.getWord<std::uint64_t>(xs + 1) >> (s_ - d));
                };
                const int s_ = n & 63;
                bool all = false;
                if (a == 0) {  // corners (0, y, z) here, (1, y, z) in b's slab x = 0
                    all = ((ma.getWord<std::uint64_t>(7) >> s_) &
                           (mb.getWord<std::uint64_t>(0) >> s_) & 0x303u) == 0x303u;
                    c = {ta[n],  ta[n + 1],  ta[n + 8],  ta[n + 9],
                         tb[s_], tb[s_ + 1], tb[s_ + 8], tb[s_ + 9]};
                } else if (a == 1) {  // corners (x, 0, z) here, (x, 1, z) in b's row y = 0
                    const int nb = n - 56;
                    all = (both_slabs(s_, 56) & 0x3u) == 0x3u;
                    c = {ta[n],      ta[n + 1],  tb[nb],      tb[nb + 1],
                         ta[n + 64], ta[n + 65], tb[nb + 64], tb[nb + 65]};
                } else {  // corners (x, y, 0) here, (x, y, 1) in b's column z = 0
                    const int nb = n - 7;
                    all = (both_slabs(s_, 7) & 0x101u) == 0x101u;
                    c = {ta[n],      tb[nb],      ta[n + 8],  tb[nb + 8],
                         ta[n + 64], tb[nb + 64], ta[n + 72], tb[nb + 72]};
                }
                if (all) {
                    *value = Lerp(c, fx, fy, fz) * inv_voxel_;
                    return true;
                }
            }
        }
        // The cell straddles leaves: 2 to 8 of them, each through the leaf cache.
        LeafRef refs[8];  // by (bx << 2 | by << 1 | bz); copies, as cache slots can collide
        for (int bx = 0; bx <= sx; ++bx) {
            for (int by = 0; by <= sy; ++by) {
                for (int bz = 0; bz <= sz; ++bz) {
                    refs[bx << 2 | by << 1 | bz] =
                        Lookup(Coord((x & ~7) + 8 * bx, (y & ~7) + 8 * by, (z & ~7) + 8 * bz));
                }
            }
        }
        // Each corner's offset in its leaf, per axis.
        const int ox[2] = {(x & 7) << 6, ((x + 1) & 7) << 6},
                  oy[2] = {(y & 7) << 3, ((y + 1) & 7) << 3}, oz[2] = {z & 7, (z + 1) & 7};
#pragma GCC unroll 8
        for (int i = 0; i < 8; ++i) {
            const int ix = i >> 2, iy = (i >> 1) & 1, iz = i & 1;
            const LeafRef& r = refs[(sx & ix) << 2 | (sy & iy) << 1 | (sz & iz)];
            if (r.leaf == nullptr) {
                seen[i] = false;
                c[i] = 0.f;
                continue;
            }
            const int n = ox[ix] | oy[iy] | oz[iz];
            seen[i] = Seen(r, n);
            c[i] = r.tsdf[n];
        }
        return Partial(c, seen, fx, fy, fz, value);
    }

    /// Trilinear of corners c (bit 2 = x, bit 1 = y, bit 0 = z) over those seen, weights
    /// renormalized; false when they carry less than kMinCellWeight.
    bool Partial(const std::array<float, 8>& c,
                 const std::array<bool, 8>& seen,
                 float fx,
                 float fy,
                 float fz,
                 float* value) const {
        unsigned all_seen = 1u;  // branch-free AND of the 8 flags
        for (int i = 0; i < 8; ++i) all_seen &= static_cast<unsigned>(seen[i]);
        if (all_seen) {
            *value = Lerp(c, fx, fy, fz) * inv_voxel_;
            return true;
        }
        float sum = 0, wsum = 0;
        for (int i = 0; i < 8; ++i) {
            const float w =
                ((i & 4) ? fx : 1 - fx) * ((i & 2) ? fy : 1 - fy) * ((i & 1) ? fz : 1 - fz);
            if (!seen[i]) continue;
            sum += w * c[i];
            wsum += w;
        }
        if (!(wsum >= kMinCellWeight)) return false;
        *value = sum / wsum * inv_voxel_;
        return true;
    }

    /// Trilinear interpolation of corners c (index bit 2 = x, bit 1 = y, bit 0 = z).
    __attribute__((always_inline)) static float Lerp(const std::array<float, 8>& c,
                                                     float fx,
                                                     float fy,
                                                     float fz) {
        const float c00 = c[0] + (c[1] - c[0]) * fz, c01 = c[2] + (c[3] - c[2]) * fz;
        const float c10 = c[4] + (c[5] - c[4]) * fz, c11 = c[6] + (c[7] - c[6]) * fz;
        const float c0 = c00 + (c01 - c00) * fy, c1 = c10 + (c11 - c10) * fy;
        return c0 + (c1 - c0) * fx;
    }

    /// One allocated leaf's arrays (leaf == nullptr: not allocated).
    struct LeafRef {  // no member initializers: the straddle path keeps 8 uninitialized
        const FloatLeaf* leaf;
        const float* tsdf;
        const float* weight;  // only read when use_weight_
    };

    bool Seen(const LeafRef& r, int n) const {
        return use_weight_ ? r.weight[n] > min_w_ : r.leaf->getValueMask().isOn(n);
    }

    /// Entry i of the index (i < 0: no leaf).
    LeafRef IndexRef(int i) const {
        if (i < 0) return LeafRef{nullptr, nullptr, nullptr};
        const FrustumLeaf& f = index_->leaves[i];
        return LeafRef{f.leaf, f.tsdf, f.weight};
    }

    LeafRef Probe(const Coord& origin) {
        LeafRef r{nullptr, nullptr, nullptr};
        r.leaf = tacc_.probeConstLeaf(origin);
        if (r.leaf == nullptr) return r;
        r.tsdf = r.leaf->buffer().data();
        if (use_weight_) {
            const FloatLeaf* w = wacc_.probeConstLeaf(origin);
            if (w == nullptr) return LeafRef{nullptr, nullptr, nullptr};  // shared topology: never
            r.weight = w->buffer().data();
        }
        return r;
    }

    /// The leaf at `origin` through a small direct-mapped cache: rays of one task revisit the
    /// same few leaves, and cells straddling leaves would otherwise probe the tree per corner.
    LeafRef Lookup(const Coord& origin) {
        if (index_) return IndexRef(index_->Find(origin.x(), origin.y(), origin.z()));
        CacheEntry& e = cache_[Slot(origin)];
        if (!e.valid || e.origin != origin) {
            e.origin = origin;
            e.ref = Probe(origin);
            e.valid = true;
            e.has_box = false;
        }
        return e.ref;
    }

    static unsigned Slot(const Coord& origin) {
        return (static_cast<unsigned>(origin.x() >> 3) * 73856093u ^
                static_cast<unsigned>(origin.y() >> 3) * 19349663u ^
                static_cast<unsigned>(origin.z() >> 3) * 83492791u) &
               (kCacheSize - 1);
    }

    /// Points cur_ at the leaf of voxel (x, y, z); false if it is not allocated.
    __attribute__((always_inline)) bool Leaf(int x, int y, int z) {
        const Coord origin(x & ~7, y & ~7, z & ~7);
        if (origin != origin_ || first_) {
            first_ = false;
            origin_ = origin;
            if (index_) {
                cur_index_ = index_->Find(origin.x(), origin.y(), origin.z());
                cur_ = IndexRef(cur_index_);
            } else {
                cur_ = Lookup(origin);
            }
        }
        return cur_.leaf != nullptr;
    }

    struct CacheEntry {
        Coord origin;
        LeafRef ref{nullptr, nullptr, nullptr};
        bool valid = false;
        bool has_box = false;  // box is ActiveBox(*ref.leaf)
        openvdb::CoordBBox box;
    };
    static constexpr unsigned kCacheSize = 64;  // a power of two
    const LeafIndex* index_;
    int cur_index_ = -1;  // index_ entry of the current leaf
    std::array<CacheEntry, kCacheSize> cache_;
    // Not registered with their trees (IsSafe = false): a render reads a tree nothing changes
    // while it runs, and a render makes some 370 marchers (one per parallel chunk), whose
    // registering and releasing in the trees' shared tables showed in the render's time.
    openvdb::tree::ValueAccessor<const FloatTree, false> tacc_, wacc_;
    const float inv_voxel_, min_w_;
    const bool use_weight_;
    Coord origin_;
    bool first_ = true;
    LeafRef cur_{nullptr, nullptr, nullptr};
    openvdb::CoordBBox scratch_box_;
};

/// z (m) where the ray C + z D leaves the nearest-voxel cell block of the leaf at `origin`.
inline float LeafExitZ(const Eigen::Vector3f& C, const Eigen::Vector3f& D, const Coord& origin) {
    float z_exit = kInf;
    for (int a = 0; a < 3; ++a) {
        if (D[a] > 0) {
            z_exit = std::min(z_exit, (origin[a] + 7.5f - C[a]) / D[a]);
        } else if (D[a] < 0) {
            z_exit = std::min(z_exit, (origin[a] - 0.5f - C[a]) / D[a]);
        }
    }
    return z_exit;
}

/// The leaves of `frustum` with their observed boxes (and weight buffers if use_weight), in
/// tree order: the lowest internal nodes serially, their leaves in parallel (each leaf's box is
/// a scan of its mask), concatenated in the nodes' order so that the result does not depend on
/// the thread count. nodes and node_leaves are scratch.
using LowestInternalNode = FloatTree::RootNodeType::ChildNodeType::ChildNodeType;
void CollectFrustumLeaves(const TsdfVolume& volume,
                          const Frustum& frustum,
                          bool use_weight,
                          std::vector<const LowestInternalNode*>* nodes,
                          std::vector<std::vector<FrustumLeaf>>* node_leaves,
                          std::vector<FrustumLeaf>* leaves) {
    const auto node_box = [](const openvdb::CoordBBox& b, Eigen::Vector3f* lo,
                             Eigen::Vector3f* hi) {
        // Samples reach a voxel beyond a node's index box; normals at a hit, two.
        *lo = Eigen::Vector3f(b.min().x() - 2.f, b.min().y() - 2.f, b.min().z() - 2.f);
        *hi = Eigen::Vector3f(b.max().x() + 2.f, b.max().y() + 2.f, b.max().z() + 2.f);
    };
    nodes->clear();
    leaves->clear();
    Eigen::Vector3f lo, hi;
    for (auto i5 = volume.tsdf().tree().root().cbeginChildOn(); i5; ++i5) {
        node_box(i5->getNodeBoundingBox(), &lo, &hi);
        if (!frustum.Intersects(lo, hi)) continue;
        for (auto i4 = i5->cbeginChildOn(); i4; ++i4) {
            node_box(i4->getNodeBoundingBox(), &lo, &hi);
            if (frustum.Intersects(lo, hi)) nodes->push_back(&*i4);
        }
    }
    if (node_leaves->size() < nodes->size()) node_leaves->resize(nodes->size());
    tbb::parallel_for(
        tbb::blocked_range<std::size_t>(0, nodes->size()),
        [&](const tbb::blocked_range<std::size_t>& r) {
            openvdb::tree::ValueAccessor<const FloatTree, false> wacc(volume.weight().tree());
            Eigen::Vector3f leaf_lo, leaf_hi;
            for (std::size_t k = r.begin(); k != r.end(); ++k) {
                std::vector<FrustumLeaf>& mine = (*node_leaves)[k];
                mine.clear();
                for (auto il = (*nodes)[k]->cbeginChildOn(); il; ++il) {
                    if (il->isEmpty()) continue;
                    const openvdb::CoordBBox box = ActiveBox(*il);
                    node_box(box, &leaf_lo, &leaf_hi);
                    if (!frustum.Intersects(leaf_lo, leaf_hi)) continue;
                    const float* weight = nullptr;
                    if (use_weight) {
                        const FloatLeaf* w = wacc.probeConstLeaf(il->origin());
                        if (w == nullptr) continue;  // shared topology: never
                        weight = w->buffer().data();
                    }
                    mine.push_back({&*il, il->buffer().data(), weight, box});
                }
            }
        });
    for (std::size_t k = 0; k < nodes->size(); ++k)
        leaves->insert(leaves->end(), (*node_leaves)[k].begin(), (*node_leaves)[k].end());
}

/// The flat interpolations of row v's pixels that are not points of the 2-pixel grid (nu x nv
/// points, inverse depths inv_grid, flat marking its flat points): interp[u] = the interpolated
/// depth where every point of the cell around (u, v) that carries weight is flat, else 0 (entries
/// at grid points are left alone). The weights are 1/2 along a row or a column and 1/4 inside a
/// cell (1 where the cell is cut by the image's last row or column); they sum to exactly 1, and a
/// term of weight 0 adds exactly 0, so the sum of every term in corner order equals the sum over
/// the weighted corners alone.
void FlatRow(const float* inv_grid,
             int nu,
             int nv,
             const std::uint8_t* flat,
             int v,
             int width,
             float* interp) {
    const int j0 = v >> 1, j1 = std::min(j0 + 1, nv - 1);
    const float av = (v & 1) && j1 > j0 ? 0.5f : 0.f;
    const float* __restrict i0 = inv_grid + static_cast<std::size_t>(j0) * nu;
    const float* __restrict i1 = inv_grid + static_cast<std::size_t>(j1) * nu;
    const std::uint8_t* __restrict f0 = flat + static_cast<std::size_t>(j0) * nu;
    const std::uint8_t* __restrict f1 = flat + static_cast<std::size_t>(j1) * nu;
    const bool use1 = av > 0.f;
    // Odd columns: between points i and i + 1 of the row (or rows) j0 (and j1).
    for (int u = 1; u < width; u += 2) {
        const int i = u >> 1, ir = std::min(i + 1, nu - 1);
        const float au = ir > i ? 0.5f : 0.f;
        const float w0 = (1 - au) * (1 - av), w1 = au * (1 - av), w2 = (1 - au) * av, w3 = au * av;
        const bool ok =
            f0[i] && (au == 0.f || f0[ir]) && (!use1 || f1[i]) && (!use1 || au == 0.f || f1[ir]);
        const float inv = 0.f + w0 * i0[i] + w1 * i0[ir] + w2 * i1[i] + w3 * i1[ir];
        interp[u] = ok ? 1.f / inv : 0.f;
    }
    if (!(v & 1)) return;  // even columns of an even row are grid points
    // Even columns of an odd row: between points i of rows j0 and j1.
    for (int u = 0; u < width; u += 2) {
        const int i = u >> 1;
        const float w0 = 1 - av, w2 = av;
        const bool ok = f0[i] && (!use1 || f1[i]);
        const float inv = 0.f + w0 * i0[i] + w2 * i1[i];
        interp[u] = ok ? 1.f / inv : 0.f;
    }
}

}  // namespace

int RaycastOptions::CoarseSpacing(const PinholeIntrinsics& K) const {
    if (coarse_spacing > 0) return coarse_spacing;
    // The smaller focal length: the wider angle between pixels decides.
    const float f = std::min(K.fx, K.fy);
    int s = 4;
    while (s < 16 && 2 * s <= f / 64.f) s *= 2;
    return s;
}

void RaycastOptions::Validate() const {
    VANTAGE_CHECK_ARG(
        coarse_spacing == 0 || coarse_spacing == 4 || coarse_spacing == 8 || coarse_spacing == 16,
        "RaycastOptions::coarse_spacing = " << coarse_spacing << " (0, 4, 8 or 16)");
    VANTAGE_CHECK_ARG(std::isfinite(min_weight), "RaycastOptions::min_weight = " << min_weight);
    VANTAGE_CHECK_ARG(std::isfinite(near_m) && near_m > 0.f, "RaycastOptions::near_m = " << near_m);
    VANTAGE_CHECK_ARG(std::isfinite(far_m) && (far_m == 0.f || far_m > near_m),
                      "RaycastOptions::far_m = " << far_m << " (0 or > near_m = " << near_m << ")");
    VANTAGE_CHECK_ARG(
        std::isfinite(interpolate_flat_voxels) && interpolate_flat_voxels >= 0.f,
        "RaycastOptions::interpolate_flat_voxels = " << interpolate_flat_voxels << " (>= 0)");
}

RaycastImage TsdfRaycaster::Render(const PinholeIntrinsics& K,
                                   const Pose& world_from_cam,
                                   const RaycastOptions& options) {
    const auto t_start = std::chrono::steady_clock::now();
    K.Validate();
    ValidatePose(world_from_cam, "raycast world_from_cam");
    options.Validate();
    const TsdfVolume& volume = *volume_;
    VANTAGE_CHECK_ARG(!options.color || volume.color() != nullptr,
                      "raycast colour asked of a volume fused without colour");
    const float min_w = options.min_weight < 0 ? volume.options().min_weight : options.min_weight;
    const float voxel_m = static_cast<float>(volume.options().voxel_size_m);

    RaycastImage out;
    out.depth = DepthImage(K.height, K.width, 0.f);
    if (options.normals)
        out.normal_in_cam = cv::Mat_<cv::Vec3f>(K.height, K.width, cv::Vec3f(0, 0, 0));
    if (options.color) out.color = ColorImage(K.height, K.width, cv::Vec3b(0, 0, 0));

    // Camera in the volume frame: the origin is subtracted in double precision.
    Pose volume_from_cam = world_from_cam;
    volume_from_cam.translation() -= volume.origin_m();
    Camera cam;
    cam.R = volume_from_cam.linear().cast<float>();
    cam.C = (volume_from_cam.translation() / volume.options().voxel_size_m).cast<float>();
    cam.fx = K.fx;
    cam.fy = K.fy;
    cam.cx = K.cx;
    cam.cy = K.cy;
    cam.width = K.width;
    cam.height = K.height;
    cam.voxel_m = voxel_m;
    cam.inv_fx = 1.f / cam.fx;
    cam.inv_fy = 1.f / cam.fy;
    cam.inv_voxel_m = 1.f / voxel_m;
    const Eigen::Matrix3f cam_from_volume_R = cam.R.transpose();

    // 1. Leaves in the frustum, found through the tree (nodes outside it are skipped whole).
    const Frustum frustum = MakeFrustum(cam, options.near_m, options.far_m);
    std::vector<FrustumLeaf>& leaves = leaves_;
    CollectFrustumLeaves(volume, frustum, min_w > 0.f, &nodes_, &node_leaves_, &leaves);
    out.leaves_in_frustum = leaves.size();

    // The dense leaf index over the frustum leaves' bounding box, if small enough.
    LeafIndex index;
    if (!leaves.empty()) {
        Coord cmin(std::numeric_limits<int>::max()), cmax(std::numeric_limits<int>::min());
        for (const FrustumLeaf& f : leaves) {
            const Coord c(f.leaf->origin().x() >> 3, f.leaf->origin().y() >> 3,
                          f.leaf->origin().z() >> 3);
            cmin.minComponent(c);
            cmax.maxComponent(c);
        }
        const double cells =
            double(cmax.x() - cmin.x() + 1) * (cmax.y() - cmin.y() + 1) * (cmax.z() - cmin.z() + 1);
        if (cells <= static_cast<double>(options.max_leaf_index_cells)) {
            index.gx = cmin.x(), index.gy = cmin.y(), index.gz = cmin.z();
            index.nx = cmax.x() - cmin.x() + 1;
            index.ny = cmax.y() - cmin.y() + 1;
            index.nz = cmax.z() - cmin.z() + 1;
            leaf_cells_.assign(static_cast<std::size_t>(cells), -1);
            for (std::size_t i = 0; i < leaves.size(); ++i) {
                const Coord& o = leaves[i].leaf->origin();
                leaf_cells_[index.Offset((o.x() >> 3) - index.gx, (o.y() >> 3) - index.gy,
                                         (o.z() >> 3) - index.gz)] = static_cast<std::int32_t>(i);
            }
            index.leaves = leaves.data();
            index.cells = leaf_cells_.data();
        }
    }
    const LeafIndex* index_ptr = index.cells ? &index : nullptr;
    out.leaf_index = index_ptr != nullptr;

    // 2. Range map: per 8x8 tile, the depth range of the leaves that project onto it.
    const int ntx = (K.width + kTile - 1) / kTile, nty = (K.height + kTile - 1) / kTile;
    const std::size_t ntiles = static_cast<std::size_t>(ntx) * nty;
    tile_near_.assign(ntiles, kInf);
    tile_far_.assign(ntiles, -kInf);
    if (!leaves.empty()) {
        using TileMaps = std::pair<std::vector<float>, std::vector<float>>;
        tbb::enumerable_thread_specific<TileMaps> local([&] {
            return TileMaps(std::vector<float>(ntiles, kInf), std::vector<float>(ntiles, -kInf));
        });
        const float near_vox = options.near_m / voxel_m;
        tbb::parallel_for(
            tbb::blocked_range<std::size_t>(0, leaves.size(), 256),
            [&](const tbb::blocked_range<std::size_t>& r) {
                TileMaps& maps = local.local();
                for (std::size_t li = r.begin(); li != r.end(); ++li) {
                    const openvdb::CoordBBox& b = leaves[li].box;
                    float zmin = kInf, zmax = -kInf, umin = kInf, umax = -kInf, vmin = kInf,
                          vmax = -kInf;
                    bool behind = false;
                    for (int c = 0; c < 8; ++c) {
                        const Eigen::Vector3f corner(
                            (c & 4) ? b.max().x() + 1.f : b.min().x() - 1.f,
                            (c & 2) ? b.max().y() + 1.f : b.min().y() - 1.f,
                            (c & 1) ? b.max().z() + 1.f : b.min().z() - 1.f);
                        const Eigen::Vector3f q = cam_from_volume_R * (corner - cam.C);
                        zmin = std::min(zmin, q.z());
                        zmax = std::max(zmax, q.z());
                        if (q.z() <= near_vox) {
                            behind = true;
                            continue;
                        }
                        const float u = cam.fx * q.x() / q.z() + cam.cx;
                        const float v = cam.fy * q.y() / q.z() + cam.cy;
                        umin = std::min(umin, u);
                        umax = std::max(umax, u);
                        vmin = std::min(vmin, v);
                        vmax = std::max(vmax, v);
                    }
                    int tx0 = 0, tx1 = ntx - 1, ty0 = 0, ty1 = nty - 1;
                    if (!behind) {  // a box crossing the near plane may cover any pixel
                        tx0 = std::max(0, FloorInt((umin + 0.5f) / kTile));
                        tx1 = std::min(ntx - 1, FloorInt((umax + 0.5f) / kTile));
                        ty0 = std::max(0, FloorInt((vmin + 0.5f) / kTile));
                        ty1 = std::min(nty - 1, FloorInt((vmax + 0.5f) / kTile));
                    }
                    const float z0 = std::max(zmin, near_vox) * voxel_m, z1 = zmax * voxel_m;
                    for (int ty = ty0; ty <= ty1; ++ty) {
                        for (int tx = tx0; tx <= tx1; ++tx) {
                            const std::size_t t = static_cast<std::size_t>(ty) * ntx + tx;
                            maps.first[t] = std::min(maps.first[t], z0);
                            maps.second[t] = std::max(maps.second[t], z1);
                        }
                    }
                }
            });
        for (const TileMaps& maps : local) {  // min and max commute: thread-count independent
            for (std::size_t t = 0; t < ntiles; ++t) {
                tile_near_[t] = std::min(tile_near_[t], maps.first[t]);
                tile_far_[t] = std::max(tile_far_[t], maps.second[t]);
            }
        }
    }

    // 3. One ray per pixel: the coarse grid first (coarse rows as tasks), then every pixel (tile
    //    rows as tasks).
    const float far_m = options.far_m > 0 ? options.far_m : kInf;
    const ColorTree* color_tree = options.color ? &volume.color()->tree() : nullptr;
    tbb::enumerable_thread_specific<std::size_t> hits(0), steps(0);
    struct Task {
        Task(const TsdfVolume& v,
             float min_weight,
             const LeafIndex* index,
             const ColorTree* color_tree)
            : march(v, min_weight, index) {
            if (color_tree) color.emplace(*color_tree);
        }
        RayMarcher march;
        std::optional<openvdb::tree::ValueAccessor<const ColorTree, false>> color;
        std::size_t hits = 0, steps = 0;
    };
    // The crossing between za (trilinear f > 0) and zb (f <= 0), at most a voxel apart: the
    // secant. Trilinear interpolation reproduces a linear field exactly, so over a plane the
    // secant is the crossing; iterating regula falsi measured no better on fused spheres and
    // worse on noisy fusion (it follows the noise of single voxels).
    const auto refine = [](float za, float fa, float zb, float fb) -> float {
        return za + (zb - za) * fa / (fa - fb);
    };
    // Brackets the crossing predicted at z_pred on the ray C + z D (h: half a voxel along it)
    // within half a voxel; if both samples fall on one side, once more around their secant's root
    // (at most two voxels away). If the samples then still lie on one side, up to `walk` more
    // samples a voxel apart go on from them the way their sign says (away from the camera in
    // front of the surface, towards it behind), each bracketing with the one before. A bracket
    // means the ray sees that surface: its crossing, else 0.
    const auto bracket = [&](Task& t, const Eigen::Vector3f& D, float h, float z_pred,
                             int walk) -> float {
        float za = z_pred - h, zb = z_pred + h, fa = 0, fb = 0;
        for (int attempt = 0; attempt < 2; ++attempt) {
            if (!t.march.Trilinear(cam.C + za * D, &fa) || !t.march.Trilinear(cam.C + zb * D, &fb))
                return 0.f;
            t.steps += 2;
            if (fa > 0.f && fb <= 0.f) return refine(za, fa, zb, fb);
            if (fa == fb) break;
            const float z0 = refine(za, fa, zb, fb);
            if (!(std::abs(z0 - z_pred) <= 4.f * h)) break;
            za = z0 - h;
            zb = z0 + h;
        }
        const bool front = fa > 0.f && fb > 0.f, behind = fa <= 0.f && fb <= 0.f;
        if (!front && !behind) return 0.f;  // - then +: noise, or the ray leaving a surface
        for (int k = 0; k < walk; ++k) {
            const float zc = front ? zb + 2.f * h : za - 2.f * h;
            float fc = 0;
            if (!t.march.Trilinear(cam.C + zc * D, &fc)) return 0.f;
            ++t.steps;
            if (front) {
                if (fc <= 0.f) return refine(zb, fb, zc, fc);
                zb = zc, fb = fc;
            } else {
                if (fc > 0.f) return refine(zc, fc, za, fa);
                za = zc, fa = fc;
            }
        }
        return 0.f;
    };
    // z-depth of pixel (u, v)'s first + to - crossing in [z_lo, z_hi], 0 if none.
    const auto cast = [&](Task& t, int u, int v, float z_lo, float z_hi) -> float {
        const Eigen::Vector3f D = cam.Direction(static_cast<float>(u), static_cast<float>(v));
        const float z_per_voxel = 1.f / D.norm();
        const Eigen::Vector3f inv_D = D.cwiseInverse();  // inf on an axis D is 0 on: unused
        const auto at = [&](float z) -> Eigen::Vector3f { return cam.C + z * D; };
        float z = z_lo, prev_z = 0, prev_v = 0;
        // Up to here the ray lies in the observed box of the leaf it is in (SkipEmpty said so):
        // an unobserved voxel before it needs no new search, only the next voxel.
        float box_exit = -kInf;
        bool have_prev = false;
        float hit_z = 0;
        int step = 0;
        for (; step < 1 << 14 && z <= z_hi; ++step) {
            const Eigen::Vector3f p = at(z);
            float val = 0;
            bool missing = false;
            if (!t.march.Nearest(p, &val, &missing)) {
                have_prev = false;
                if (index_ptr != nullptr) {
                    if (z <= box_exit) {  // an unobserved voxel inside a leaf's observed box
                        z += z_per_voxel;
                        continue;
                    }
                    const float z_next = SkipEmpty(*index_ptr, cam.C, D, inv_D, z, z_hi,
                                                   1e-3f * z_per_voxel, &box_exit);
                    // z_next == z: an unobserved voxel inside a leaf's observed box.
                    z = z_next > z ? z_next : z + z_per_voxel;
                    continue;
                }
                if (missing) {
                    const Coord origin(FloorInt(p.x() + 0.5f) & ~7, FloorInt(p.y() + 0.5f) & ~7,
                                       FloorInt(p.z() + 0.5f) & ~7);
                    const float z_exit = LeafExitZ(cam.C, D, origin);
                    z = std::max(z_exit, z) + 1e-3f * z_per_voxel;
                } else {
                    // Unobserved voxel of an allocated leaf: jump to where the
                    // ray enters the leaf's observed box, or out of the leaf.
                    const openvdb::CoordBBox& b = t.march.LeafActiveBox();
                    float t_in = -kInf, t_out = kInf;
                    for (int a = 0; a < 3; ++a) {
                        const float lo_a = b.min()[a] - 0.5f, hi_a = b.max()[a] + 0.5f;
                        if (D[a] == 0.f) {
                            if (cam.C[a] < lo_a || cam.C[a] > hi_a) t_out = -kInf;
                            continue;
                        }
                        const float t0 = (lo_a - cam.C[a]) / D[a], t1 = (hi_a - cam.C[a]) / D[a];
                        t_in = std::max(t_in, std::min(t0, t1));
                        t_out = std::min(t_out, std::max(t0, t1));
                    }
                    if (t_in > z && t_in <= t_out) {
                        z = t_in + 1e-3f * z_per_voxel;
                    } else if (t_out < z || t_in > t_out) {
                        const Coord origin = t.march.leaf()->origin();
                        z = std::max(LeafExitZ(cam.C, D, origin), z) + 1e-3f * z_per_voxel;
                    } else {
                        z += z_per_voxel;
                    }
                }
                continue;
            }
            if (have_prev && prev_v > 0.f && val <= 0.f) {
                // Nearest samples change sign between prev_z and z. Bracket the trilinear
                // field half a voxel around their crossing (and around the secant root, as a
                // resolve does), else scan from a voxel before to a voxel after in half-voxel
                // steps, then take the secant.
                const float h = 0.5f * z_per_voxel;
                hit_z = bracket(t, D, h, prev_z + (z - prev_z) * prev_v / (prev_v - val), 0);
                if (hit_z > 0.f) break;
                float za = 0, fa = 0, zb = 0, fb = 0;
                bool found = false;
                za = prev_z - 2 * h;
                bool have_a = t.march.Trilinear(at(za), &fa);
                for (int k = 1; !found; ++k) {
                    const float zt = prev_z + (k - 2) * h;
                    if (zt > z + 2 * h + 1e-6f * z_per_voxel) break;
                    float ft = 0;
                    if (!t.march.Trilinear(at(zt), &ft)) {
                        have_a = false;
                        continue;
                    }
                    if (have_a && fa > 0.f && ft <= 0.f) {
                        zb = zt, fb = ft, found = true;
                    } else {
                        za = zt, fa = ft, have_a = true;
                    }
                }
                if (found) {
                    hit_z = refine(za, fa, zb, fb);
                    break;
                }
                // No crossing of the trilinear field with all corners observed
                // (noise, or an unobserved corner as marching cubes skips): march on.
            }
            have_prev = true;
            prev_v = val;
            prev_z = z;
            z += (val > 1.25f ? 0.8f * val : 1.f) * z_per_voxel;
        }
        t.steps += step;
        return hit_z;
    };
    // Normals and colour at a hit.
    const auto shade = [&](Task& t, int u, int v, float hit_z) {
        const Eigen::Vector3f D = cam.Direction(static_cast<float>(u), static_cast<float>(v));
        const auto at = [&](float z) -> Eigen::Vector3f { return cam.C + z * D; };
        const Eigen::Vector3f p = at(hit_z);
        if (options.normals) {
            Eigen::Vector3f g;
            bool ok = true;
            for (int a = 0; a < 3 && ok; ++a) {
                Eigen::Vector3f dp = Eigen::Vector3f::Zero();
                dp[a] = 1.f;
                float f1 = 0, f0 = 0;
                ok = t.march.Trilinear(p + dp, &f1) && t.march.Trilinear(p - dp, &f0);
                g[a] = f1 - f0;
            }
            if (ok && g.squaredNorm() > 0.f) {
                Eigen::Vector3f n = (cam_from_volume_R * g).normalized();
                if (n.dot(Eigen::Vector3f((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.f)) > 0)
                    n = -n;
                out.normal_in_cam(v, u) = cv::Vec3f(n.x(), n.y(), n.z());
            }
        }
        if (t.color) {
            const Coord ijk(FloorInt(p.x() + 0.5f), FloorInt(p.y() + 0.5f), FloorInt(p.z() + 0.5f));
            const Eigen::Vector3f c = DecodeColor(t.color->getValue(ijk));
            const auto to8 = [](float x) {
                return static_cast<uchar>(std::clamp(x + 0.5f, 0.f, 255.f));
            };
            out.color(v, u) = cv::Vec3b(to8(c[0]), to8(c[1]), to8(c[2]));
        }
    };
    const auto tile_range = [&](int u, int v, float* z_lo, float* z_hi) {
        const std::size_t t = static_cast<std::size_t>(v / kTile) * ntx + u / kTile;
        *z_lo = std::max(tile_near_[t], options.near_m);
        *z_hi = std::min(tile_far_[t], far_m);
        return *z_lo <= *z_hi;
    };
    // The hit of pixel (u, v) predicted from the corners c (z-depth, m; 0 = miss) of the grid cell
    // around it, (au, av) its position in the cell, searched in [z_lo, z_hi]: 0 if all 4 corners
    // miss; else the nearest surface the corners saw, bracketed around its predicted depth; else
    // a march over that surface's depths, the farther surface the corners saw bracketed, and a
    // march over the rest.
    const auto resolve = [&](Task& t, int u, int v, const float c[4], const float ci[4], float au,
                             float av, float z_lo, float z_hi) -> float {
        float lo = kInf, hi = 0.f;
        for (int i = 0; i < 4; ++i) {
            if (c[i] > 0.f) lo = std::min(lo, c[i]);
            hi = std::max(hi, c[i]);
        }
        // All 4 corners miss: so does this ray, but for a surface smaller than the grid spacing
        // (see coarse_to_fine).
        if (hi <= 0.f) return 0.f;
        // The nearest surface the corners saw: the hits within a few voxels of the nearest. 1/z
        // is bilinear in the pixel over a plane, so interpolating their 1/z predicts this
        // pixel's hit on it. The other hits are a farther surface.
        const std::array<float, 4> w = CellWeights(au, av);
        float inv[2] = {0, 0}, wsum[2] = {0, 0}, inv_any[2] = {0, 0}, near_hi = 0;
        int count[2] = {0, 0};
        for (int i = 0; i < 4; ++i) {
            if (!(c[i] > 0.f)) continue;
            const int far = c[i] - lo > kCoarseSpreadVoxels * voxel_m * std::max(1.f, c[i]);
            if (!far) near_hi = std::max(near_hi, c[i]);
            inv[far] += w[i] * ci[i];
            wsum[far] += w[i];
            inv_any[far] += ci[i];
            ++count[far];
        }
        const auto predict = [&](int k) {
            return wsum[k] > 0.f ? wsum[k] / inv[k] : count[k] / inv_any[k];
        };
        const Eigen::Vector3f D = cam.Direction(static_cast<float>(u), static_cast<float>(v));
        const float h = 0.5f / D.norm();  // half a voxel along the ray
        float z = bracket(t, D, h, predict(0), kBracketWalk);
        if (z > 0.f) return z;
        // An edge or curvature: march over the nearest surface's depths (nothing lies nearer than
        // the nearest corner's hit but a surface smaller than the grid spacing).
        const float margin = 2.f * voxel_m;  // >= 2 voxels along the ray
        const float z_from = std::max(z_lo, lo - margin),
                    z_near_end = std::min(z_hi, near_hi + margin);
        z = cast(t, u, v, z_from, z_near_end);
        if (z > 0.f || z_near_end >= z_hi) return z;
        // Past it: the farther surface the corners saw, else a march over the rest (from a margin
        // before the first march's end, so that a crossing at the seam is not lost).
        if (count[1] > 0) {
            z = bracket(t, D, h, predict(1), 0);
            if (z > 0.f) return z;
        }
        return cast(t, u, v, std::max(z_from, z_near_end - margin), z_hi);
    };
    // Corners and position of point (i, j) of a grid of half g's spacing in g's cell around it:
    // the corners' depths in c, their inverses in ci, their indices into g in idx, and the
    // position (0 or 1/2 per axis) in au, av.
    const auto cell = [](const Grid& g, int i, int j, float c[4], float ci[4], float* au, float* av,
                         std::size_t idx[4]) {
        const int i0 = i >> 1, j0 = j >> 1;
        const int i1 = std::min(i0 + 1, g.nu - 1), j1 = std::min(j0 + 1, g.nv - 1);
        *au = i1 > i0 && (i & 1) ? 0.5f : 0.f;
        *av = j1 > j0 && (j & 1) ? 0.5f : 0.f;
        idx[0] = static_cast<std::size_t>(j0) * g.nu + i0;
        idx[1] = static_cast<std::size_t>(j0) * g.nu + i1;
        idx[2] = static_cast<std::size_t>(j1) * g.nu + i0;
        idx[3] = static_cast<std::size_t>(j1) * g.nu + i1;
        for (int k = 0; k < 4; ++k) {
            c[k] = g.z[idx[k]];
            ci[k] = g.inv[idx[k]];
        }
    };
    // The inverse depths of a grid, once its depths are final (1 / z per hit, 0 per miss): each
    // point's is read by up to 4 points of the next grid and by the flat test.
    const auto invert = [](Grid& g) {
        tbb::parallel_for(tbb::blocked_range<std::size_t>(0, g.z.size(), 4096),
                          [&](const tbb::blocked_range<std::size_t>& r) {
                              for (std::size_t k = r.begin(); k != r.end(); ++k)
                                  g.inv[k] = g.z[k] > 0.f ? 1.f / g.z[k] : 0.f;
                          });
    };
    const bool c2f = options.coarse_to_fine;
    // Flat points of a grid: hits whose 4 neighbours hit and whose depth, along the row and along
    // the column, is within tol of the 1/z interpolation of the two neighbours (1/z is affine in
    // the pixel over a plane), or, for a point marked in `exact` (bracketed, not interpolated),
    // whose mean second difference over twice the spacing is. Between flat points the surface is
    // smooth at the grid's spacing, so their interpolation stands for the points' or pixels' own
    // brackets.
    const float flat_tol = options.interpolate_flat_voxels * voxel_m;
    const float steep_m = kFlatSteepVoxels * voxel_m;
    const auto mark_flat = [&](const Grid& g, float tol, std::vector<std::uint8_t>* flat,
                               const std::vector<std::uint8_t>* exact) {
        flat->assign(g.z.size(), 0);
        const int nu = g.nu, nv = g.nv;
        // Along the axis of stride `stride` through point k (position `pos` of `n` on it), whose
        // second difference is d (s: z^2 / 2, from 1/z to depth): flat if d <= tol, else, if k is
        // exact, if the mean over it and its two neighbours is: (i[-1] + i[1] - i[-2] - i[2]) / 3.
        // The mean does not read the point itself and has about a quarter of the noise of its
        // second difference, the same value over a constant curvature, but a third of it at a
        // crease; it is taken only where the neighbours' depths differ by at most steep_m (not
        // grazing: near a silhouette the curvature changes too fast for it).
        const auto flat_along = [&](const float* inv, std::size_t k, std::ptrdiff_t stride, int pos,
                                    int n, float d, float s) {
            if (d <= tol) return true;
            if (exact == nullptr || !(*exact)[k]) return false;
            if (pos < 2 || pos + 2 >= n) return false;
            const float* q = inv + k;
            const float a2 = q[-2 * stride], a1 = q[-stride], b1 = q[stride], b2 = q[2 * stride];
            if (!(a2 > 0.f && b2 > 0.f)) return false;
            return std::abs(a1 + b1 - a2 - b2) * s <= 3.f * tol &&
                   std::abs(1.f / a1 - 1.f / b1) <= steep_m;
        };
        tbb::parallel_for(
            tbb::blocked_range<int>(1, std::max(1, g.nv - 1)),
            [&](const tbb::blocked_range<int>& r) {
                for (int j = r.begin(); j != r.end(); ++j) {
                    for (int i = 1; i + 1 < nu; ++i) {
                        const std::size_t k = static_cast<std::size_t>(j) * nu + i;
                        // Inverse depths: of the point, and left, right, up, down of it.
                        const float i0 = g.inv[k], il = g.inv[k - 1], ir = g.inv[k + 1],
                                    iu = g.inv[k - nu], id = g.inv[k + nu];
                        if (!(i0 > 0.f && il > 0.f && ir > 0.f && iu > 0.f && id > 0.f)) continue;
                        // Depth off the neighbours' interpolation, to first order in 1/z.
                        const float z = g.z[k], s = 0.5f * z * z;
                        const float du = std::abs(2.f * i0 - il - ir) * s,
                                    dv = std::abs(2.f * i0 - iu - id) * s;
                        (*flat)[k] = flat_along(g.inv.data(), k, 1, i, nu, du, s) &&
                                     flat_along(g.inv.data(), k, nu, j, nv, dv, s);
                    }
                }
            });
    };
    // The grids, coarsest first: spacing S, S / 2, ..., kMid pixels (S = CoarseSpacing(K)).
    const int coarse_spacing = c2f ? options.CoarseSpacing(K) : 0;
    std::size_t levels = 0;
    for (int s = coarse_spacing; s >= kMid; s /= 2) ++levels;
    grids_.resize(levels);  // kept between renders, as are their buffers
    for (std::size_t l = 0; l < levels; ++l) {
        Grid& g = grids_[l];
        g.spacing = coarse_spacing >> l;
        g.nu = (K.width - 1) / g.spacing + 1;
        g.nv = (K.height - 1) / g.spacing + 1;
        g.z.assign(static_cast<std::size_t>(g.nu) * g.nv, 0.f);
        g.inv.resize(g.z.size());
    }
    static const Grid kNoGrid;
    const Grid& mid = c2f ? grids_.back() : kNoGrid;  // the 2-pixel grid
    const int nmu = mid.nu;
    const float up_flat_tol = flat_tol * kUpFlatScale;
    tbb::enumerable_thread_specific<std::size_t> interpolated(0);
    if (c2f) {
        // The coarse grid marches.
        Grid& coarse = grids_.front();
        const auto march_rows = [&](const tbb::blocked_range<int>& r) {
            Task t(volume, min_w, index_ptr, nullptr);
            for (int cvv = r.begin(); cvv != r.end(); ++cvv) {
                for (int cu = 0; cu < coarse.nu; ++cu) {
                    float z_lo, z_hi;
                    const int u = cu * coarse.spacing, v = cvv * coarse.spacing;
                    if (tile_range(u, v, &z_lo, &z_hi))
                        coarse.z[static_cast<std::size_t>(cvv) * coarse.nu + cu] =
                            cast(t, u, v, z_lo, z_hi);
                }
            }
            steps.local() += t.steps;
        };
        tbb::parallel_for(tbb::blocked_range<int>(0, coarse.nv), march_rows);
        invert(coarse);
        // Each finer grid, down to the 2-pixel one, resolves from the one before it.
        for (std::size_t level = 1; level < grids_.size(); ++level) {
            const Grid& up = grids_[level - 1];
            Grid& g = grids_[level];
            // The last grid's points between flat points of the one before it interpolate.
            const bool up_flat = up_flat_tol > 0.f && level + 1 == grids_.size();
            if (up_flat) mark_flat(up, up_flat_tol, &up_flat_, nullptr);
            if (level + 1 == grids_.size()) exact_.assign(g.z.size(), 1);  // until interpolated
            tbb::parallel_for(
                tbb::blocked_range<int>(0, g.nv), [&](const tbb::blocked_range<int>& r) {
                    Task t(volume, min_w, index_ptr, nullptr);
                    std::size_t n_up_interpolated = 0;
                    for (int j = r.begin(); j != r.end(); ++j) {
                        for (int i = 0; i < g.nu; ++i) {
                            const int u = i * g.spacing, v = j * g.spacing;
                            float& out_z = g.z[static_cast<std::size_t>(j) * g.nu + i];
                            if (((i | j) & 1) == 0) {  // a point of the grid before
                                out_z = up.z[static_cast<std::size_t>(j >> 1) * up.nu + (i >> 1)];
                                continue;
                            }
                            float z_lo, z_hi, c[4], ci[4], au, av;
                            std::size_t idx[4];
                            if (!tile_range(u, v, &z_lo, &z_hi)) continue;
                            cell(up, i, j, c, ci, &au, &av, idx);
                            if (up_flat) {
                                const std::array<float, 4> w = CellWeights(au, av);
                                bool ok = true;
                                float inv = 0.f;
                                for (int k = 0; k < 4; ++k) {
                                    ok &= w[k] == 0.f || up_flat_[idx[k]] != 0;
                                    inv += w[k] * ci[k];
                                }
                                if (ok) {
                                    exact_[static_cast<std::size_t>(j) * g.nu + i] = 0;
                                    out_z = 1.f / inv;
                                    ++n_up_interpolated;
                                    continue;
                                }
                            }
                            out_z = resolve(t, u, v, c, ci, au, av, z_lo, z_hi);
                        }
                    }
                    steps.local() += t.steps;
                    interpolated.local() += n_up_interpolated;
                });
            invert(g);
        }
        // Flat points of the 2-pixel grid, for the last level (none without a tolerance).
        if (flat_tol > 0.f) {
            mark_flat(mid, flat_tol, &flat_, &exact_);
        } else {
            flat_.assign(mid.z.size(), 0);
        }
    }
    // Every pixel: the grids' own, a flat interpolation, or its own bracket or march. Per row,
    // the flat interpolations come first, in loops without branches over the 2-pixel grid's
    // points (1/z interpolated between a row's or a column's pairs of points, or the 4 around),
    // then the pixels in tiles: a tile's depth range once, then per pixel its grid point, its
    // interpolation or its own resolve.
    tbb::parallel_for(tbb::blocked_range<int>(0, nty), [&](const tbb::blocked_range<int>& rows) {
        Task t(volume, min_w, index_ptr, color_tree);
        std::size_t n_interpolated = 0;
        std::vector<float> interp(c2f ? static_cast<std::size_t>(K.width) : 0);
        const int v_begin = rows.begin() * kTile, v_end = std::min(K.height, rows.end() * kTile);
        for (int v = v_begin; v < v_end; ++v) {
            if (c2f)
                FlatRow(mid.inv.data(), mid.nu, mid.nv, flat_.data(), v, K.width, interp.data());
            for (int tx = 0; tx < ntx; ++tx) {
                const int u0 = tx * kTile, u1 = std::min(K.width, u0 + kTile);
                float z_lo, z_hi;
                if (!tile_range(u0, v, &z_lo, &z_hi)) continue;
                for (int u = u0; u < u1; ++u) {
                    float hit_z = 0;
                    if (!c2f) {
                        hit_z = cast(t, u, v, z_lo, z_hi);
                    } else if (((u | v) & 1) == 0) {  // a point of the 2-pixel grid
                        hit_z = mid.z[static_cast<std::size_t>(v >> 1) * nmu + (u >> 1)];
                    } else if (interp[u] > 0.f) {
                        hit_z = interp[u];
                        ++n_interpolated;
                    } else {
                        float c[4], ci[4], au, av;
                        std::size_t idx[4];
                        cell(mid, u, v, c, ci, &au, &av, idx);
                        hit_z = resolve(t, u, v, c, ci, au, av, z_lo, z_hi);
                    }
                    if (!(hit_z > 0.f)) continue;
                    out.depth(v, u) = hit_z;
                    ++t.hits;
                    if (options.normals || t.color) shade(t, u, v, hit_z);
                }
            }
        }
        interpolated.local() += n_interpolated;
        hits.local() += t.hits;
        steps.local() += t.steps;
    });
    for (const std::size_t n : interpolated) out.interpolated += n;
    for (const std::size_t n : hits) out.hits += n;
    for (const std::size_t n : steps) out.march_steps += n;
    for (std::size_t t = 0; t < ntiles; ++t) out.tiles_empty += !(tile_near_[t] <= tile_far_[t]);
    out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
    return out;
}

}  // namespace vantage
