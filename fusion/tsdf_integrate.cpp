// TsdfVolume::Integrate: projective TSDF fusion of one depth frame.
//
// 1. A min/max pyramid of the usable depth (internal/depth_range.h). Steps 1 and 2 read only
//    the frame: TsdfVolume::Prepare does them ahead, for a pipeline.
// 2. Band leaves: for each 8x8 pixel tile, every leaf that meets the frustum piece of the tile
//    between (min depth - trunc) and (max depth + trunc). A tile whose depth spans more than a
//    leaf (a depth edge) is split into 4x4 tiles and then into pixels, so that an edge does not
//    sweep the whole range between foreground and background. This is a superset of the leaves
//    holding a voxel that the band reaches; it is sorted, so deterministic.
// 3. The band leaves that exist, found by parallel probes; the others are new.
// 4. In parallel over leaves, each voxel written by exactly one task: cull the leaf by the
//    frustum and by the depth bounds over its image footprint, then walk each voxel column along
//    the volume axis nearest to the viewing direction over only the voxels whose camera depth can
//    be in the band (or, when carving, in front of it), with incremental arithmetic on the
//    leaf's own buffers. New leaves first, each into a thread's scratch leaves: only those a
//    band voxel reached are copied out and added to the grids (serially, never from several
//    threads), so free space is never allocated; then the existing leaves.
#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <sstream>
#include <type_traits>
#include <vector>

#include "fusion/internal/depth_range.h"
#include "fusion/internal/tsdf_update.h"
#include "fusion/tsdf_volume.h"

namespace vantage {
namespace {

using internal::DepthRange;
using internal::DepthRangePyramid;
using openvdb::Coord;
using openvdb::Index;
using FloatTree = openvdb::FloatGrid::TreeType;
using FloatLeaf = FloatTree::LeafNodeType;
using ColorLeaf = ColorGrid::TreeType::LeafNodeType;
constexpr int kLeafDim = FloatLeaf::DIM;  // 8
constexpr int kLeafLog2 = FloatLeaf::LOG2DIM;
constexpr float kLeafHalf = 0.5f * (kLeafDim - 1);  // half the span of a leaf's voxel centres

/// floor and ceil for |x| < 2^31 without a libm call (the baseline x86-64 target has no SSE4.1).
inline int FloorToInt(float x) {
    const int i = static_cast<int>(x);  // truncates toward zero
    return i - (x < static_cast<float>(i));
}
inline int CeilToInt(float x) {
    const int i = static_cast<int>(x);
    return i + (x > static_cast<float>(i));
}

constexpr int kPackBits = 21;
constexpr std::int64_t kPackBias = std::int64_t{1} << (kPackBits - 1);
constexpr std::uint64_t kPackMask = (std::uint64_t{1} << kPackBits) - 1;

/// A leaf (by its leaf coordinates, voxel >> 3) as one 64-bit key: 21 bits per axis (+-2^20
/// leaves = +-8.4 M voxels around the volume origin). Keys sort like (x, y, z) tuples.
inline std::uint64_t PackLeaf(int lx, int ly, int lz) {
    const auto f = [](int v) { return static_cast<std::uint64_t>(v + kPackBias) & kPackMask; };
    return (f(lx) << (2 * kPackBits)) | (f(ly) << kPackBits) | f(lz);
}
inline Coord UnpackLeafOrigin(std::uint64_t key) {
    const auto g = [](std::uint64_t bits) {
        // A multiplication, not << kLeafLog2: shifting a negative value left is undefined.
        return static_cast<int>(static_cast<std::int64_t>(bits & kPackMask) - kPackBias) *
               kLeafDim;
    };
    return Coord(g(key >> (2 * kPackBits)), g(key >> kPackBits), g(key));
}
inline std::uint64_t PackOrigin(const Coord& o) {
    return PackLeaf(o.x() >> kLeafLog2, o.y() >> kLeafLog2, o.z() >> kLeafLog2);
}

/// Open-addressing hash set of packed leaf keys (a frame names thousands of leaves tens of
/// thousands of times). Clear keeps the capacity, so steady-state frames do not allocate.
class LeafSet {
   public:
    LeafSet() : slots_(std::size_t{1} << 12, kEmpty) {}
    void Insert(std::uint64_t key) {
        if (key == last_) return;  // neighbouring chunks mostly name the same leaf
        last_ = key;
        if (2 * (size_ + 1) > slots_.size()) Grow();
        InsertNoGrow(key);
    }
    bool Contains(std::uint64_t key) const {
        const std::size_t mask = slots_.size() - 1;
        std::size_t i = static_cast<std::size_t>((key * 0x9E3779B97F4A7C15ull) >> shift_);
        while (slots_[i] != kEmpty) {
            if (slots_[i] == key) return true;
            i = (i + 1) & mask;
        }
        return false;
    }
    void AppendTo(std::vector<std::uint64_t>& out) const {
        for (const std::uint64_t k : slots_) {
            if (k != kEmpty) out.push_back(k);
        }
    }
    void Clear() {
        if (size_ > 0) std::fill(slots_.begin(), slots_.end(), kEmpty);
        size_ = 0;
        last_ = kEmpty;
    }

   private:
    static constexpr std::uint64_t kEmpty = ~std::uint64_t{0};
    void InsertNoGrow(std::uint64_t key) {
        const std::size_t mask = slots_.size() - 1;
        // Fibonacci hashing: the TOP bits of the product depend on every bit of the key.
        std::size_t i = static_cast<std::size_t>((key * 0x9E3779B97F4A7C15ull) >> shift_);
        while (slots_[i] != kEmpty) {
            if (slots_[i] == key) return;
            i = (i + 1) & mask;
        }
        slots_[i] = key;
        ++size_;
    }
    void Grow() {
        std::vector<std::uint64_t> old(slots_.size() * 2, kEmpty);
        old.swap(slots_);
        --shift_;
        size_ = 0;
        for (const std::uint64_t k : old) {
            if (k != kEmpty) InsertNoGrow(k);
        }
    }
    std::vector<std::uint64_t> slots_;
    std::size_t size_ = 0;
    int shift_ = 64 - 12;  // 64 - log2(slots_.size())
    std::uint64_t last_ = kEmpty;
};

/// A camera relative to the volume frame in float, with the volume in voxel units.
struct Geometry {
    Eigen::Matrix3f Rv;   // p_in_cam = Rv * ijk + t: cam_from_volume rotation times the voxel
    Eigen::Vector3f t;    // m
    Eigen::Matrix3f Rvc;  // ijk = Rvc * p_in_cam + tvc: volume_from_cam rotation / voxel
    Eigen::Vector3f tvc;  // camera centre, voxels
    // Homogeneous pixel coordinates (U, V, Z) = P * ijk + p0 with U = fx x + (cx + 0.5) z and
    // V = fy y + (cy + 0.5) z: the nearest pixel of ijk is (floor(U / Z), floor(V / Z)).
    Eigen::Matrix3f P;
    Eigen::Vector3f p0;
    float fx = 0, fy = 0, cx = 0, cy = 0;
    int width = 0, height = 0;
};

Geometry MakeGeometry(const PinholeIntrinsics& K,
                      const Pose& world_from_cam,
                      const Eigen::Vector3d& origin,
                      double voxel) {
    Pose volume_from_cam = world_from_cam;
    volume_from_cam.translation() -= origin;  // double: exact for far-away scenes
    const Pose cam_from_volume = volume_from_cam.inverse();
    Geometry g;
    g.Rv = (cam_from_volume.linear() * voxel).cast<float>();
    g.t = cam_from_volume.translation().cast<float>();
    g.Rvc = (volume_from_cam.linear() / voxel).cast<float>();
    g.tvc = (volume_from_cam.translation() / voxel).cast<float>();
    g.fx = K.fx;
    g.fy = K.fy;
    g.cx = K.cx;
    g.cy = K.cy;
    g.width = K.width;
    g.height = K.height;
    Eigen::Matrix3d Kh = Eigen::Matrix3d::Identity();
    Kh(0, 0) = K.fx;
    Kh(1, 1) = K.fy;
    Kh(0, 2) = K.cx + 0.5;
    Kh(1, 2) = K.cy + 0.5;
    g.P = (Kh * cam_from_volume.linear() * voxel).cast<float>();
    g.p0 = (Kh * cam_from_volume.translation()).cast<float>();
    return g;
}

/// Up to six half-spaces m . ijk + k >= 0 in voxel coordinates of the volume frame.
class Planes {
   public:
    /// The half-space n . p_in_cam + offset >= 0 of a camera.
    void AddCam(const Geometry& g, float nx, float ny, float nz, float offset) {
        const Eigen::Matrix3f& R = g.Rv;
        planes_[static_cast<std::size_t>(n_++)] = {
            R(0, 0) * nx + R(1, 0) * ny + R(2, 0) * nz, R(0, 1) * nx + R(1, 1) * ny + R(2, 1) * nz,
            R(0, 2) * nx + R(1, 2) * ny + R(2, 2) * nz,
            g.t.x() * nx + g.t.y() * ny + g.t.z() * nz + offset};
    }
    /// The pinhole frustum piece x/z in [a0, a1], y/z in [b0, b1], z in [zn, zf].
    static Planes Frustum(
        const Geometry& g, float a0, float a1, float b0, float b1, float zn, float zf) {
        Planes p;
        p.AddCam(g, 1.f, 0.f, -a0, 0.f);
        p.AddCam(g, -1.f, 0.f, a1, 0.f);
        p.AddCam(g, 0.f, 1.f, -b0, 0.f);
        p.AddCam(g, 0.f, -1.f, b1, 0.f);
        p.AddCam(g, 0.f, 0.f, 1.f, -zn);
        p.AddCam(g, 0.f, 0.f, -1.f, zf);
        return p;
    }
    /// False only if the box [lo, hi] (voxel coordinates) lies entirely outside one plane.
    bool MayIntersect(float lx, float ly, float lz, float hx, float hy, float hz) const {
        const float cx = 0.5f * (lx + hx), cy = 0.5f * (ly + hy), cz = 0.5f * (lz + hz);
        const float ex = 0.5f * (hx - lx), ey = 0.5f * (hy - ly), ez = 0.5f * (hz - lz);
        for (int i = 0; i < n_; ++i) {
            const std::array<float, 4>& p = planes_[static_cast<std::size_t>(i)];
            const float reach = p[0] * cx + p[1] * cy + p[2] * cz + p[3] + std::abs(p[0]) * ex +
                                std::abs(p[1]) * ey + std::abs(p[2]) * ez;
            if (reach < 0.f) return false;
        }
        return true;
    }

   private:
    std::array<std::array<float, 4>, 6> planes_{};
    int n_ = 0;
};

/// Finds the leaves that the truncation band of a depth image can reach (step 2).
class BandLeafFinder {
   public:
    BandLeafFinder(const Geometry& g,
                   const DepthRangePyramid& pyramid,
                   float trunc,
                   float split_m,
                   LeafSet* set)
        : g_(g), pyr_(pyramid), trunc_(trunc), split_m_(split_m), set_(set) {}

    /// Tile (tx, ty) of pyramid level l: one frustum piece when its depth spans at most
    /// split_m, else its four children, and at level 0 one piece per cluster of its depths.
    void VisitTile(int l, int tx, int ty) {
        const DepthRange r = pyr_.Tile(l, tx, ty);
        if (r.empty()) return;
        const int size = 1 << (DepthRangePyramid::kBaseLog2 + l);
        const int u0 = tx * size, v0 = ty * size;
        const int u1 = std::min(u0 + size, g_.width) - 1, v1 = std::min(v0 + size, g_.height) - 1;
        if (r.hi - r.lo <= split_m_) {
            Chunk(u0, v0, u1, v1, r.lo, r.hi);
            return;
        }
        if (l > 0) {
            for (int dy = 0; dy < 2; ++dy) {
                for (int dx = 0; dx < 2; ++dx) {
                    const int cx = 2 * tx + dx, cy = 2 * ty + dy;
                    if (cx < pyr_.TilesX(l - 1) && cy < pyr_.TilesY(l - 1))
                        VisitTile(l - 1, cx, cy);
                }
            }
            return;
        }
        // A depth edge inside a 4x4 tile: sort its usable depths and cover each run whose span
        // is at most split_m by one piece (foreground and background, typically).
        constexpr int kTile = 1 << DepthRangePyramid::kBaseLog2;
        std::array<float, kTile * kTile> d{};
        int n = 0;
        const float* usable = pyr_.usable();
        for (int v = v0; v <= v1; ++v) {
            for (int u = u0; u <= u1; ++u) {
                const float x = usable[static_cast<std::size_t>(v) * g_.width + u];
                if (x > 0.f) d[static_cast<std::size_t>(n++)] = x;  // -inf = unusable
            }
        }
        std::sort(d.begin(), d.begin() + n);
        for (int i = 0; i < n;) {
            int j = i + 1;
            while (j < n &&
                   d[static_cast<std::size_t>(j)] - d[static_cast<std::size_t>(i)] <= split_m_)
                ++j;
            Chunk(u0, v0, u1, v1, d[static_cast<std::size_t>(i)],
                  d[static_cast<std::size_t>(j - 1)]);
            i = j;
        }
    }

   private:
    /// Every leaf meeting the frustum piece of pixels [u0, u1] x [v0, v1] (whose voxel centres
    /// project within half a pixel of them) between camera depths zlo - trunc and zhi + trunc.
    void Chunk(int u0, int v0, int u1, int v1, float zlo, float zhi) {
        // A little wider than exact, so that rounding never drops a voxel the kernel updates.
        constexpr float kPixelMargin = 0.01f;
        const float a0 = (u0 - 0.5f - kPixelMargin - g_.cx) / g_.fx;
        const float a1 = (u1 + 0.5f + kPixelMargin - g_.cx) / g_.fx;
        const float b0 = (v0 - 0.5f - kPixelMargin - g_.cy) / g_.fy;
        const float b1 = (v1 + 0.5f + kPixelMargin - g_.cy) / g_.fy;
        const float zmargin = 1e-3f * trunc_;
        const float zn = std::max(zlo - trunc_ - zmargin, 0.f), zf = zhi + trunc_ + zmargin;
        const Eigen::Matrix3f& M = g_.Rvc;
        float lo[3], hi[3];
        for (int r = 0; r < 3; ++r) {
            // Row r of ijk = M (a z, b z, z) + tvc is z (M(r,0) a + M(r,1) b + M(r,2)) + tvc(r):
            // its extremes over the piece are at the corners.
            const float base = M(r, 2);
            const float da0 = M(r, 0) * a0, da1 = M(r, 0) * a1;
            const float db0 = M(r, 1) * b0, db1 = M(r, 1) * b1;
            const float dmin = base + std::min(da0, da1) + std::min(db0, db1);
            const float dmax = base + std::max(da0, da1) + std::max(db0, db1);
            const float t = g_.tvc[r];
            lo[r] = std::min(dmin * zn, dmin * zf) + t;
            hi[r] = std::max(dmax * zn, dmax * zf) + t;
        }
        // Voxel centres are the integer points; their leaves are voxel >> 3.
        const int i0 = CeilToInt(lo[0]), i1 = FloorToInt(hi[0]);
        const int j0 = CeilToInt(lo[1]), j1 = FloorToInt(hi[1]);
        const int k0 = CeilToInt(lo[2]), k1 = FloorToInt(hi[2]);
        if (i0 > i1 || j0 > j1 || k0 > k1) return;
        const int lx0 = i0 >> kLeafLog2, lx1 = i1 >> kLeafLog2;
        const int ly0 = j0 >> kLeafLog2, ly1 = j1 >> kLeafLog2;
        const int lz0 = k0 >> kLeafLog2, lz1 = k1 >> kLeafLog2;
        if (lx0 == lx1 && ly0 == ly1 && lz0 == lz1) {
            set_->Insert(PackLeaf(lx0, ly0, lz0));
            return;
        }
        // The bounding box of an oblique piece holds leaves the piece misses: test each that is
        // not named yet (neighbouring pieces mostly name the same leaves), with the planes
        // built at the first.
        Planes planes;
        bool have_planes = false;
        for (int lx = lx0; lx <= lx1; ++lx) {
            const float bx0 = static_cast<float>(std::max(lx * kLeafDim, i0));
            const float bx1 = static_cast<float>(std::min(lx * kLeafDim + kLeafDim - 1, i1));
            for (int ly = ly0; ly <= ly1; ++ly) {
                const float by0 = static_cast<float>(std::max(ly * kLeafDim, j0));
                const float by1 = static_cast<float>(std::min(ly * kLeafDim + kLeafDim - 1, j1));
                for (int lz = lz0; lz <= lz1; ++lz) {
                    const float bz0 = static_cast<float>(std::max(lz * kLeafDim, k0));
                    const float bz1 =
                        static_cast<float>(std::min(lz * kLeafDim + kLeafDim - 1, k1));
                    const std::uint64_t key = PackLeaf(lx, ly, lz);
                    if (set_->Contains(key)) continue;
                    if (!have_planes) {
                        planes = Planes::Frustum(g_, a0, a1, b0, b1, zn, zf);
                        have_planes = true;
                    }
                    if (planes.MayIntersect(bx0, by0, bz0, bx1, by1, bz1)) set_->Insert(key);
                }
            }
        }
    }

    const Geometry& g_;
    const DepthRangePyramid& pyr_;
    const float trunc_, split_m_;
    LeafSet* set_;
};

/// The three leaves of one leaf position (colour may be absent).
struct LeafTask {
    FloatLeaf* tsdf = nullptr;
    FloatLeaf* weight = nullptr;
    ColorLeaf* color = nullptr;
};

struct LeafCount {
    std::uint32_t band = 0;     // voxels updated from inside the band
    std::uint32_t carved = 0;   // voxels updated as free space
    std::uint32_t visited = 0;  // voxels projected into the image
    bool culled = true;         // no voxel could be in reach: nothing was visited
};

/// What the per-leaf kernel reads; copied into each task's locals.
struct KernelContext {
    Geometry g;   // depth camera
    Geometry cg;  // colour camera (when sampling colour)
    const DepthRangePyramid* pyramid = nullptr;
    const unsigned char* color = nullptr;  // BGR8
    std::size_t color_step = 0;
    float dmin = 0, dmax = 0, trunc = 0, max_weight = 0;
    std::uint64_t frame = 0;  // frames integrated before this one: the colour dither's index
    int axis_a = 2, axis_b = 0, axis_c = 1;  // inner (nearest the viewing direction), outer axes
};

template <Weighting kWeighting>
inline float Weight(float sdf, float trunc) {
    if constexpr (kWeighting == Weighting::kConstant) {
        return 1.f;
    } else {
        return internal::ObservationWeight(kWeighting, sdf, trunc);
    }
}

inline int LowestBit(unsigned m) { return __builtin_ctz(m); }

/// The depth image as the kernel samples it.
struct ImageSampler {
    const float* depth;     // DepthRangePyramid::usable(): unusable pixels are -inf
    std::int32_t sentinel;  // index of an extra -inf pixel
    int width;
    float wf, hf;  // width and height as floats
    float trunc;   // m
};

/// One column of a leaf: voxels k = 0..7 along the walk's inner axis.
struct ColumnSamples {
    alignas(16) float z[kLeafDim];    // camera depth, m
    alignas(16) float sdf[kLeafDim];  // depth of the voxel's pixel minus z; -inf if unusable
    unsigned band = 0;                // bit k: k in range and |sdf| <= trunc
    unsigned front = 0;               // bit k: k in range and sdf > trunc (free space)
};

/// Projects the voxels k_first..k_last of a column whose homogeneous pixel coordinates are
/// (colU + dUa k, colV + dVa k, colZ + dZa k) (U / Z and V / Z, truncated, name the pixel) and
/// samples the depth image there. The same float operations as the scalar expressions, so the
/// result does not depend on the path. kInside: every voxel of the leaf projects into the
/// image, so no image test is needed; otherwise voxels behind the camera or outside the image
/// read the sentinel.
template <bool kInside>
inline ColumnSamples SampleColumn(float colU,
                                  float colV,
                                  float colZ,
                                  float dUa,
                                  float dVa,
                                  float dZa,
                                  int k_first,
                                  int k_last,
                                  const ImageSampler& im) {
    ColumnSamples cs;
    alignas(16) std::int32_t pix[kLeafDim];  // index into im.depth
#if defined(__SSE2__)
    const __m128 zero = _mm_setzero_ps(), one = _mm_set1_ps(1.f);
    const __m128 wf = _mm_set1_ps(im.wf), hf = _mm_set1_ps(im.hf);
    const __m128 wm1 = _mm_set1_ps(im.wf - 1.f), hm1 = _mm_set1_ps(im.hf - 1.f);
    for (int h = 0; h < 2; ++h) {
        __m128 ok_mask = zero;  // lanes that project into the image (unused when kInside)
        const float b = static_cast<float>(4 * h);
        const __m128 fk = _mm_setr_ps(b, b + 1.f, b + 2.f, b + 3.f);
        const __m128 Z = _mm_add_ps(_mm_set1_ps(colZ), _mm_mul_ps(_mm_set1_ps(dZa), fk));
        const __m128 iz = _mm_div_ps(one, Z);
        __m128 uh = _mm_mul_ps(_mm_add_ps(_mm_set1_ps(colU), _mm_mul_ps(_mm_set1_ps(dUa), fk)), iz);
        __m128 vh = _mm_mul_ps(_mm_add_ps(_mm_set1_ps(colV), _mm_mul_ps(_mm_set1_ps(dVa), fk)), iz);
        if constexpr (!kInside) {
            // NaN fails every comparison.
            ok_mask =
                _mm_and_ps(_mm_and_ps(_mm_cmpgt_ps(Z, zero), _mm_cmpge_ps(uh, zero)),
                           _mm_and_ps(_mm_cmpge_ps(vh, zero),
                                      _mm_and_ps(_mm_cmplt_ps(uh, wf), _mm_cmplt_ps(vh, hf))));
            // Clamped (max(x, 0) maps NaN to 0) so that the conversions are defined.
            uh = _mm_min_ps(_mm_max_ps(uh, zero), wm1);
            vh = _mm_min_ps(_mm_max_ps(vh, zero), hm1);
        }
        _mm_store_ps(cs.z + 4 * h, Z);
        // The pixel index v W + u in one pmaddwd of the 16-bit pairs (v, u) and (W, 1): both
        // coordinates are in [0, 2^15) (Integrate checks the image size).
        __m128i p = _mm_madd_epi16(
            _mm_or_si128(_mm_cvttps_epi32(vh), _mm_slli_epi32(_mm_cvttps_epi32(uh), 16)),
            _mm_set1_epi32(im.width | (1 << 16)));
        if constexpr (!kInside) {
            const __m128i okm = _mm_castps_si128(ok_mask);
            p = _mm_or_si128(_mm_and_si128(okm, p),
                             _mm_andnot_si128(okm, _mm_set1_epi32(im.sentinel)));
        }
        _mm_store_si128(reinterpret_cast<__m128i*>(pix + 4 * h), p);
    }
#else
    for (int k = 0; k < kLeafDim; ++k) {
        const float fk = static_cast<float>(k);
        const float Z = colZ + dZa * fk;
        const float iz = 1.f / Z;
        float uh = (colU + dUa * fk) * iz, vh = (colV + dVa * fk) * iz;
        bool ok = true;
        if constexpr (!kInside) {
            ok = (Z > 0.f) & (uh >= 0.f) & (vh >= 0.f) & (uh < im.wf) & (vh < im.hf);
            uh = ok ? uh : 0.f;
            vh = ok ? vh : 0.f;
        }
        cs.z[k] = Z;
        pix[k] = ok ? static_cast<std::int32_t>(vh) * im.width + static_cast<std::int32_t>(uh)
                    : im.sentinel;
    }
#endif
    const float inf = std::numeric_limits<float>::infinity();
    alignas(16) float d[kLeafDim];
    for (int k = 0; k < kLeafDim; ++k) d[k] = -inf;
    for (int k = k_first; k <= k_last; ++k) d[k] = im.depth[pix[k]];
    const unsigned range = ((2u << k_last) - 1u) & ~((1u << k_first) - 1u);
#if defined(__SSE2__)
    const __m128 trunc = _mm_set1_ps(im.trunc), ntrunc = _mm_set1_ps(-im.trunc);
    unsigned band = 0, front = 0;
    for (int h = 0; h < 2; ++h) {
        const __m128 sdf = _mm_sub_ps(_mm_load_ps(d + 4 * h), _mm_load_ps(cs.z + 4 * h));
        _mm_store_ps(cs.sdf + 4 * h, sdf);
        band |= static_cast<unsigned>(_mm_movemask_ps(
                    _mm_and_ps(_mm_cmpge_ps(sdf, ntrunc), _mm_cmple_ps(sdf, trunc))))
                << (4 * h);
        front |= static_cast<unsigned>(_mm_movemask_ps(_mm_cmpgt_ps(sdf, trunc))) << (4 * h);
    }
    cs.band = band & range;
    cs.front = front & range;
#else
    for (int k = 0; k < kLeafDim; ++k) {
        const float sdf = d[k] - cs.z[k];  // never NaN: z is finite, d finite or -inf
        cs.sdf[k] = sdf;
        if (sdf >= -im.trunc && sdf <= im.trunc) cs.band |= 1u << k;
        if (sdf > im.trunc) cs.front |= 1u << k;
    }
    cs.band &= range;
    cs.front &= range;
#endif
    return cs;
}

/// Updates one leaf (step 4). kCarve: also update observed voxels in front of the band as free
/// space; kColor: sample the colour image for band voxels.
template <Weighting kWeighting, bool kCarve, bool kColor>
LeafCount UpdateLeaf(const KernelContext& ctx, const LeafTask& task) {
    // Scalars rather than Eigen expressions throughout: in this loop nest GCC did not inline
    // Eigen's assignment loops, which tripled the instruction count.
    LeafCount out;
    const Geometry& g = ctx.g;
    const Coord o = task.tsdf->origin();
    const float ox = static_cast<float>(o.x()), oy = static_cast<float>(o.y()),
                oz = static_cast<float>(o.z());
    const Eigen::Matrix3f& P = g.P;
    // (U, V, Z) of the leaf's voxel 0.
    const float U0 = P(0, 0) * ox + P(0, 1) * oy + P(0, 2) * oz + g.p0.x();
    const float V0 = P(1, 0) * ox + P(1, 1) * oy + P(1, 2) * oz + g.p0.y();
    const float Z0 = P(2, 0) * ox + P(2, 1) * oy + P(2, 2) * oz + g.p0.z();
    // Camera depth range of the leaf's voxel centres.
    const float zc = Z0 + kLeafHalf * (P(2, 0) + P(2, 1) + P(2, 2));
    const float zh = kLeafHalf * (std::abs(P(2, 0)) + std::abs(P(2, 1)) + std::abs(P(2, 2)));
    const float zmin = zc - zh, zmax = zc + zh;
    if (!(zmax > 0.f)) return out;
    const int W = g.width, H = g.height;
    const float wf = static_cast<float>(W), hf = static_cast<float>(H);
    int u0 = 0, v0 = 0, u1 = W - 1, v1 = H - 1;
    // Inside: every voxel is in front of the camera and projects into the image, so the
    // voxel loop needs neither test. The margin covers the rounding of the incremental walk.
    constexpr float kInsideMargin = 0.01f;  // px
    bool inside = false;
    if (zmin > 0.f) {
        // The footprint: the projection of a box in front of the camera is the hull of its
        // corners'.
        float umin = std::numeric_limits<float>::infinity(), umax = -umin;
        float vmin = umin, vmax = -umin;
        for (int corner = 0; corner < 8; ++corner) {
            const float dx = corner & 1 ? 7.f : 0.f, dy = corner & 2 ? 7.f : 0.f,
                        dz = corner & 4 ? 7.f : 0.f;
            const float U = U0 + P(0, 0) * dx + P(0, 1) * dy + P(0, 2) * dz;
            const float V = V0 + P(1, 0) * dx + P(1, 1) * dy + P(1, 2) * dz;
            const float Z = Z0 + P(2, 0) * dx + P(2, 1) * dy + P(2, 2) * dz;
            const float iz = 1.f / Z;
            umin = std::min(umin, U * iz);
            umax = std::max(umax, U * iz);
            vmin = std::min(vmin, V * iz);
            vmax = std::max(vmax, V * iz);
        }
        if (!(umax >= 0.f && vmax >= 0.f && umin < wf && vmin < hf)) return out;
        inside = umin >= kInsideMargin && vmin >= kInsideMargin && umax < wf - kInsideMargin &&
                 vmax < hf - kInsideMargin;
        u0 = std::max(0, FloorToInt(std::max(umin, -1.f)));
        v0 = std::max(0, FloorToInt(std::max(vmin, -1.f)));
        u1 = std::min(W - 1, FloorToInt(std::min(umax, wf)));
        v1 = std::min(H - 1, FloorToInt(std::min(vmax, hf)));
    }
    const DepthRange r = ctx.pyramid->Query(u0, v0, u1, v1);
    if (r.empty()) return out;
    const float trunc = ctx.trunc;
    // Band voxels have camera depth in [lo - trunc, hi + trunc]; in front of lo - trunc every
    // voxel with a usable pixel is free space (its pixel's depth is >= lo).
    const float leaf_band_lo = r.lo - trunc, leaf_band_hi = r.hi + trunc;
    if (zmin > leaf_band_hi) return out;
    if (!kCarve && zmax < leaf_band_lo) return out;
    out.culled = false;

    const int a = ctx.axis_a, b = ctx.axis_b, c = ctx.axis_c;
    constexpr int kStride[3] = {kLeafDim * kLeafDim, kLeafDim, 1};
    const int sa = kStride[a], sb = kStride[b], sc = kStride[c];
    const float dUa = P(0, a), dVa = P(1, a), dZa = P(2, a);
    const float dUb = P(0, b), dVb = P(1, b), dZb = P(2, b);
    const float dUc = P(0, c), dVc = P(1, c), dZc = P(2, c);
    const float inv_s = 1.f / dZa;  // |dZa| >= voxel / sqrt(3): a is the nearest axis
    // The colour camera: projected only for the voxels that take a colour sample.
    float cU0 = 0, cV0 = 0, cZ0 = 0, cwf = 0, chf = 0;
    std::uint32_t leaf_dither = 0;
    const Eigen::Matrix3f& Q = ctx.cg.P;
    if constexpr (kColor) {
        leaf_dither = internal::LeafColorDither(o, ctx.frame);
        cU0 = Q(0, 0) * ox + Q(0, 1) * oy + Q(0, 2) * oz + ctx.cg.p0.x();
        cV0 = Q(1, 0) * ox + Q(1, 1) * oy + Q(1, 2) * oz + ctx.cg.p0.y();
        cZ0 = Q(2, 0) * ox + Q(2, 1) * oy + Q(2, 2) * oz + ctx.cg.p0.z();
        cwf = static_cast<float>(ctx.cg.width);
        chf = static_cast<float>(ctx.cg.height);
    }
    // Colour projection coefficients along the walk's axes, out of the matrix (its column
    // index is not a constant).
    const float cUa = Q(0, a), cVa = Q(1, a), cZa = Q(2, a);
    const float cUb = Q(0, b), cVb = Q(1, b), cZb = Q(2, b);
    const float cUc = Q(0, c), cVc = Q(1, c), cZc = Q(2, c);
    const unsigned char* const cimg = ctx.color;
    const auto cstep = static_cast<std::uint32_t>(ctx.color_step);  // image < 4 GiB: checked
    const ImageSampler image{ctx.pyramid->usable(), ctx.pyramid->sentinel(), W, wf, hf, trunc};
    const float max_weight = ctx.max_weight;
    float* const tsdf = task.tsdf->buffer().data();
    float* const weight = task.weight->buffer().data();
    std::int32_t* const color = task.color ? task.color->buffer().data() : nullptr;
    std::uint32_t n_band = 0, n_carved = 0, n_visited = 0;
    // Colour updates are collected during the walk and applied after it, in a loop of their
    // own: inside the voxel loop, where every register is taken, the packed update spilled to
    // the stack at every step. A voxel appears at most once.
    struct ColorUpdate {
        std::uint32_t pixel;  // byte offset of the BGR pixel in the colour image
        float alpha;          // w / (W + w)
    };
    std::array<ColorUpdate, kColor ? FloatLeaf::SIZE : 1> color_updates;
    std::array<std::uint16_t, kColor ? FloatLeaf::SIZE : 1> color_voxels;
    std::uint32_t n_color = 0;
    // The voxels the band reached, set on the three leaves' value masks at the end.
    FloatLeaf::NodeMaskType active;

    // One column of voxels along axis a at a time: the k range whose camera depth can be in
    // reach comes from the sub-block's depth bounds; SampleColumn projects the column (four
    // voxels per SSE2 step) and samples the depth of the voxels in range, and only the voxels
    // its bitmasks name are updated. kInside drops the image tests.
    const auto walk = [&](auto inside_tag) {
        constexpr bool kInside = decltype(inside_tag)::value;
        // k ranges with a margin of 1e-3 voxel: the per-voxel test decides, the range only skips.
        constexpr float kKMargin = 1e-3f;
        // Four sub-blocks of 4x4 columns, each with the depth bounds of its own footprint:
        // tighter than the leaf's on oblique surfaces and near depth edges.
        constexpr int kHalf = kLeafDim / 2;
        for (int sub = 0; sub < 4; ++sub) {
            const int i_begin = (sub & 1) * kHalf, j_begin = (sub >> 1) * kHalf;
            float band_lo = leaf_band_lo, band_hi = leaf_band_hi;
            if (zmin > 0.f) {
                float umin = std::numeric_limits<float>::infinity(), umax = -umin;
                float vmin = umin, vmax = -umin;
                for (int corner = 0; corner < 8; ++corner) {
                    const float di = static_cast<float>(i_begin + (corner & 1 ? kHalf - 1 : 0));
                    const float dj = static_cast<float>(j_begin + (corner & 2 ? kHalf - 1 : 0));
                    const float dk = corner & 4 ? 7.f : 0.f;
                    const float U = U0 + dUb * di + dUc * dj + dUa * dk;
                    const float V = V0 + dVb * di + dVc * dj + dVa * dk;
                    const float iz = 1.f / (Z0 + dZb * di + dZc * dj + dZa * dk);
                    umin = std::min(umin, U * iz);
                    umax = std::max(umax, U * iz);
                    vmin = std::min(vmin, V * iz);
                    vmax = std::max(vmax, V * iz);
                }
                if (!(umax >= 0.f && vmax >= 0.f && umin < wf && vmin < hf)) continue;
                const DepthRange rs = ctx.pyramid->Query(
                    FloorToInt(std::max(umin, -1.f)), FloorToInt(std::max(vmin, -1.f)),
                    FloorToInt(std::min(umax, wf)), FloorToInt(std::min(vmax, hf)));
                if (rs.empty()) continue;
                band_lo = rs.lo - trunc;
                band_hi = rs.hi + trunc;
            }
            const float reach_lo = kCarve ? 0.f : band_lo;
            for (int i = i_begin; i < i_begin + kHalf; ++i) {
                for (int j = j_begin; j < j_begin + kHalf; ++j) {
                    const float fi = static_cast<float>(i), fj = static_cast<float>(j);
                    const float colZ = Z0 + dZb * fi + dZc * fj;
                    // Camera depth along the column is colZ + k dZa: the k with depth in reach.
                    const float ka = (reach_lo - colZ) * inv_s, kb = (band_hi - colZ) * inv_s;
                    const int k_first =
                        std::max(0, CeilToInt(std::max(std::min(ka, kb), -1.f) - kKMargin));
                    const int k_last = std::min(
                        kLeafDim - 1, FloorToInt(std::min(std::max(ka, kb), 8.f) + kKMargin));
                    if (k_first > k_last) continue;
                    const float colU = U0 + dUb * fi + dUc * fj;
                    const float colV = V0 + dVb * fi + dVc * fj;
                    const int n0 = i * sb + j * sc;
                    n_visited += static_cast<std::uint32_t>(k_last - k_first + 1);
                    const ColumnSamples cs = SampleColumn<kInside>(colU, colV, colZ, dUa, dVa, dZa,
                                                                   k_first, k_last, image);
                    if constexpr (kCarve) {
                        for (unsigned m = cs.front; m != 0; m &= m - 1) {
                            const int k = LowestBit(m);
                            const Index n = static_cast<Index>(n0 + k * sa);
                            if (!(weight[n] > 0.f)) continue;  // never activate free space
                            const internal::VoxelUpdate up =
                                internal::FuseVoxel(tsdf[n], weight[n], trunc, 1.f, max_weight);
                            tsdf[n] = up.tsdf;
                            weight[n] = up.weight;
                            ++n_carved;
                        }
                    }
                    if (cs.band == 0) continue;
                    // The colour camera's column, summed in the order of the full expression
                    // ((c0 + q_b i) + q_c j) + q_a k, so that the sample matches it exactly.
                    float ccolU = 0, ccolV = 0, ccolZ = 0;
                    if constexpr (kColor) {
                        ccolU = cU0 + cUb * fi + cUc * fj;
                        ccolV = cV0 + cVb * fi + cVc * fj;
                        ccolZ = cZ0 + cZb * fi + cZc * fj;
                    }
                    for (unsigned m = cs.band; m != 0; m &= m - 1) {
                        const int k = LowestBit(m);
                        const Index n = static_cast<Index>(n0 + k * sa);
                        if constexpr (kCarve) {
                            // In front of the band only observed voxels change: skip the others.
                            if (cs.z[k] < band_lo && !(weight[n] > 0.f)) continue;
                        }
                        const float sdf = cs.sdf[k];
                        const float w = Weight<kWeighting>(sdf, trunc);
                        if (!(w > 0.f)) continue;
                        if constexpr (kColor) {
                            const float fk = static_cast<float>(k);
                            const float cZ = ccolZ + cZa * fk;
                            if (cZ > 0.f) {
                                const float icz = 1.f / cZ;
                                const float cu = (ccolU + cUa * fk) * icz;
                                const float cv = (ccolV + cVa * fk) * icz;
                                if (cu >= 0.f && cv >= 0.f && cu < cwf && cv < chf) {
                                    // In range, so the int32 conversions are exact truncations.
                                    color_updates[n_color] = {
                                        cstep * static_cast<std::uint32_t>(
                                                    static_cast<std::int32_t>(cv)) +
                                            3u * static_cast<std::uint32_t>(
                                                     static_cast<std::int32_t>(cu)),
                                        w / (weight[n] + w)};
                                    color_voxels[n_color++] = static_cast<std::uint16_t>(n);
                                }
                            }
                        }
                        const internal::VoxelUpdate up =
                            internal::FuseVoxel(tsdf[n], weight[n], sdf, w, max_weight);
                        tsdf[n] = up.tsdf;
                        weight[n] = up.weight;
                        active.setOn(n);  // the active bit only: the value is written above
                        ++n_band;
                    }
                }
            }
        }
    };
    if (inside) {
        walk(std::true_type{});
    } else {
        walk(std::false_type{});
    }
    if (n_band > 0) {
        task.tsdf->getValueMask() |= active;
        task.weight->getValueMask() |= active;
        if (task.color) task.color->getValueMask() |= active;
    }
    if constexpr (kColor) {
        for (std::uint32_t i = 0; i < n_color; ++i) {
            const Index n = color_voxels[i];
            color[n] = internal::FuseColor(color[n], cimg + color_updates[i].pixel,
                                           color_updates[i].alpha,
                                           internal::VoxelColorDither(leaf_dither, n));
        }
    }
    out.band = n_band;
    out.carved = n_carved;
    out.visited = n_visited;
    return out;
}

using Kernel = LeafCount (*)(const KernelContext&, const LeafTask&);

/// Asks for the next leaf's buffers while the current one is updated: each leaf is visited once
/// a frame, so its voxels come from beyond the caches, and the walk's first loads of them
/// stalled (`vantage depth` built-in 100 frames, fusion 12.5-12.9 -> 11.6-12.1 ms a frame;
/// two or four leaves ahead were no better).
inline void PrefetchLeaf(const LeafTask& t) {
    const auto ahead = [](const void* p, std::size_t bytes) {
        const char* c = static_cast<const char*>(p);
        for (std::size_t k = 0; k < bytes; k += 64) __builtin_prefetch(c + k, 1, 3);
    };
    ahead(t.tsdf->buffer().data(), sizeof(float) * FloatLeaf::SIZE);
    ahead(t.weight->buffer().data(), sizeof(float) * FloatLeaf::SIZE);
    if (t.color) ahead(t.color->buffer().data(), sizeof(std::int32_t) * ColorLeaf::SIZE);
}

template <Weighting kWeighting>
Kernel PickKernel(bool carve, bool color) {
    if (carve)
        return color ? &UpdateLeaf<kWeighting, true, true> : &UpdateLeaf<kWeighting, true, false>;
    return color ? &UpdateLeaf<kWeighting, false, true> : &UpdateLeaf<kWeighting, false, false>;
}

/// Existing leaves in the frustum that the band did not name (carving's extra work), found
/// top-down so that the parts of the map behind or beside the camera cost one test per node.
void CollectFrustumLeaves(FloatTree& tree,
                          const Planes& frustum,
                          const std::vector<std::uint64_t>& band_sorted,
                          std::vector<FloatLeaf*>* out) {
    using Node2 = FloatTree::RootNodeType::ChildNodeType;
    using Node1 = Node2::ChildNodeType;
    const auto visible = [&](const openvdb::CoordBBox& b) {
        return frustum.MayIntersect(
            static_cast<float>(b.min().x()), static_cast<float>(b.min().y()),
            static_cast<float>(b.min().z()), static_cast<float>(b.max().x()),
            static_cast<float>(b.max().y()), static_cast<float>(b.max().z()));
    };
    for (auto i2 = tree.root().beginChildOn(); i2; ++i2) {
        Node2& n2 = *i2;
        if (!visible(n2.getNodeBoundingBox())) continue;
        for (auto i1 = n2.beginChildOn(); i1; ++i1) {
            Node1& n1 = *i1;
            if (!visible(n1.getNodeBoundingBox())) continue;
            for (auto il = n1.beginChildOn(); il; ++il) {
                FloatLeaf& leaf = *il;
                if (!visible(leaf.getNodeBoundingBox())) continue;
                if (!std::binary_search(band_sorted.begin(), band_sorted.end(),
                                        PackOrigin(leaf.origin()))) {
                    out->push_back(&leaf);
                }
            }
        }
    }
}

}  // namespace

/// A thread's leaves for fusing a fresh band leaf before it is known to be needed.
struct FreshScratch {
    FloatLeaf tsdf, weight;
    std::unique_ptr<ColorLeaf> color;
};
/// A fresh leaf's fused copies, to be added to the grids.
struct KeptLeaves {
    std::unique_ptr<FloatLeaf> tsdf, weight;
    std::unique_ptr<ColorLeaf> color;
};

struct TsdfVolume::Scratch {
    DepthRangePyramid pyramid;
    tbb::enumerable_thread_specific<LeafSet> sets;
    std::vector<std::uint64_t> band;
    std::vector<FloatLeaf*> extra;
    std::vector<LeafTask> found;       // per band leaf: its existing leaves (tsdf null: none)
    std::vector<LeafTask> tasks;       // the existing leaves to update
    std::vector<std::uint64_t> fresh;  // band leaves not allocated yet
    std::vector<LeafCount> counts, fresh_counts;
    std::vector<KeptLeaves> kept;  // per fresh leaf: its copies when a band voxel reached it
    tbb::enumerable_thread_specific<FreshScratch> fresh_scratch;
};

struct PreparedDepthFrame::Impl {
    DepthRangePyramid pyramid;
    std::vector<std::uint64_t> band;  // sorted, unique
    std::size_t valid_pixels = 0;
    // What it was made for.
    const void* depth_data = nullptr;
    int rows = 0, cols = 0;
    PinholeIntrinsics K;
    Pose world_from_cam;
    Eigen::Vector3d origin_m;

    bool Matches(const DepthFrame& f, const Eigen::Vector3d& origin) const {
        return f.depth.data == depth_data && f.depth.rows == rows && f.depth.cols == cols &&
               f.K.fx == K.fx && f.K.fy == K.fy && f.K.cx == K.cx && f.K.cy == K.cy &&
               f.K.width == K.width && f.K.height == K.height &&
               f.world_from_cam.matrix() == world_from_cam.matrix() && origin == origin_m;
    }
};

PreparedDepthFrame::PreparedDepthFrame() = default;
PreparedDepthFrame::~PreparedDepthFrame() = default;
PreparedDepthFrame::PreparedDepthFrame(PreparedDepthFrame&&) noexcept = default;
PreparedDepthFrame& PreparedDepthFrame::operator=(PreparedDepthFrame&&) noexcept = default;
bool PreparedDepthFrame::ready() const { return impl_ != nullptr; }

namespace {

void ValidateDepthFrame(const DepthFrame& frame, const char* who) {
    frame.K.Validate();
    VANTAGE_CHECK_ARG(frame.depth.cols == frame.K.width && frame.depth.rows == frame.K.height,
                      who << ": depth is " << frame.depth.cols << "x" << frame.depth.rows
                          << " but K is " << frame.K.width << "x" << frame.K.height);
    // The kernel forms pixel indices from 16-bit coordinates.
    VANTAGE_CHECK_ARG(frame.K.width < (1 << 15) && frame.K.height < (1 << 15),
                      who << ": depth images are at most 32767 pixels wide and tall, got "
                          << frame.K.width << "x" << frame.K.height);
    ValidatePose(frame.world_from_cam, std::string(who) + " depth pose");
}

/// Steps 1 and 2 of Integrate, which read only the frame: the depth bounds per tile and the
/// band leaves (sorted, unique) into *band. Returns the number of usable pixels (0: *band is
/// left empty).
std::size_t FindBand(const DepthFrame& frame,
                     const Geometry& g,
                     const FusionOptions& o,
                     DepthRangePyramid* pyramid,
                     tbb::enumerable_thread_specific<LeafSet>* sets,
                     std::vector<std::uint64_t>* band) {
    band->clear();
    // 1. Depth bounds per tile.
    const std::size_t valid = pyramid->Build(frame.depth, o.depth_min_m, o.depth_max_m);
    if (valid == 0) return 0;
    // 2. Band leaves, deduplicated per task, merged and sorted.
    for (LeafSet& set : *sets) set.Clear();
    const int top = std::min(1, pyramid->levels() - 1);  // 8x8-pixel tiles
    const float trunc = static_cast<float>(o.trunc_m());
    const float split_m = kLeafDim * static_cast<float>(o.voxel_size_m);
    tbb::parallel_for(tbb::blocked_range<int>(0, pyramid->TilesY(top)),
                      [&](const tbb::blocked_range<int>& r) {
                          BandLeafFinder finder(g, *pyramid, trunc, split_m, &sets->local());
                          for (int ty = r.begin(); ty < r.end(); ++ty) {
                              for (int tx = 0; tx < pyramid->TilesX(top); ++tx) {
                                  finder.VisitTile(top, tx, ty);
                              }
                          }
                      });
    for (const LeafSet& set : *sets) set.AppendTo(*band);
    std::sort(band->begin(), band->end());
    band->erase(std::unique(band->begin(), band->end()), band->end());
    return valid;
}

}  // namespace

PreparedDepthFrame TsdfVolume::Prepare(const DepthFrame& frame) const {
    ValidateDepthFrame(frame, "TsdfVolume::Prepare");
    PreparedDepthFrame out;
    if (!origin_set_) return out;  // the first Integrate chooses the origin
    auto impl = std::make_unique<PreparedDepthFrame::Impl>();
    impl->depth_data = frame.depth.data;
    impl->rows = frame.depth.rows;
    impl->cols = frame.depth.cols;
    impl->K = frame.K;
    impl->world_from_cam = frame.world_from_cam;
    impl->origin_m = origin_m_;
    const Geometry g =
        MakeGeometry(frame.K, frame.world_from_cam, origin_m_, options_.voxel_size_m);
    tbb::enumerable_thread_specific<LeafSet> sets;
    impl->valid_pixels = FindBand(frame, g, options_, &impl->pyramid, &sets, &impl->band);
    out.impl_ = std::move(impl);
    return out;
}

IntegrationStats TsdfVolume::Integrate(const DepthFrame& frame, const ColorFrame* color) {
    return IntegrateWith(frame, color, nullptr);
}

IntegrationStats TsdfVolume::Integrate(const DepthFrame& frame,
                                       const ColorFrame* color,
                                       const PreparedDepthFrame& prepared) {
    return IntegrateWith(frame, color, &prepared);
}

IntegrationStats TsdfVolume::IntegrateWith(const DepthFrame& frame,
                                           const ColorFrame* color,
                                           const PreparedDepthFrame* prepared) {
    const auto start = std::chrono::steady_clock::now();
    ValidateDepthFrame(frame, "TsdfVolume::Integrate");
    const bool use_color = color_ && color && !color->image.empty();
    if (use_color) {
        color->K.Validate();
        VANTAGE_CHECK_ARG(
            color->image.cols == color->K.width && color->image.rows == color->K.height,
            "TsdfVolume::Integrate: colour is " << color->image.cols << "x" << color->image.rows
                                                << " but K is " << color->K.width << "x"
                                                << color->K.height);
        ValidatePose(color->world_from_cam, "TsdfVolume::Integrate colour pose");
        // The kernel keeps pixel offsets in 32 bits.
        VANTAGE_CHECK_ARG(color->image.step[0] * static_cast<std::size_t>(color->image.rows) <=
                              std::numeric_limits<std::uint32_t>::max(),
                          "TsdfVolume::Integrate: colour image of "
                              << color->image.cols << "x" << color->image.rows
                              << " pixels is over 4 GiB");
    }
    const bool origin_set_now = !origin_set_;
    if (!origin_set_) {
        // Snap to the voxel grid so that the volume frame's voxel centres are world voxel
        // centres of the same lattice whatever the first pose.
        const Eigen::Vector3d c = frame.world_from_cam.translation();
        const double s = options_.voxel_size_m;
        SetOrigin(Eigen::Vector3d(std::round(c.x() / s) * s, std::round(c.y() / s) * s,
                                  std::round(c.z() / s) * s));
    }
    if (!scratch_) scratch_ = std::make_shared<Scratch>();
    Scratch& sc = *scratch_;

    IntegrationStats stats;
    const double voxel_d = options_.voxel_size_m;
    const float trunc = static_cast<float>(options_.trunc_m());
    const float dmin = options_.depth_min_m, dmax = options_.depth_max_m;
    const Geometry g = MakeGeometry(frame.K, frame.world_from_cam, origin_m_, voxel_d);

    // 1.-2. Depth bounds per tile and band leaves: prepared, or found now.
    const PreparedDepthFrame::Impl* prep =
        prepared && prepared->impl_ && prepared->impl_->Matches(frame, origin_m_)
            ? prepared->impl_.get()
            : nullptr;
    const DepthRangePyramid& pyramid = prep ? prep->pyramid : sc.pyramid;
    const std::vector<std::uint64_t>& band = prep ? prep->band : sc.band;
    stats.valid_pixels =
        prep ? prep->valid_pixels : FindBand(frame, g, options_, &sc.pyramid, &sc.sets, &sc.band);
    if (stats.valid_pixels == 0) {  // nothing to fuse, and carving needs a usable pixel too
        ++frames_;
        stats.seconds =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        return stats;
    }

    // 3. Topology. The band's existing leaves are found in parallel (probes only read the
    //    tree; the accessors are unregistered, as nothing changes the topology meanwhile).
    auto& tsdf_tree = tsdf_->tree();
    auto& weight_tree = weight_->tree();
    ColorGrid::TreeType* color_tree = color_ ? &color_->tree() : nullptr;
    sc.found.resize(band.size());
    tbb::parallel_for(
        tbb::blocked_range<std::size_t>(0, band.size(), 512),
        [&](const tbb::blocked_range<std::size_t>& r) {
            openvdb::tree::ValueAccessor<FloatTree, false> ta(tsdf_tree), wa(weight_tree);
            std::optional<openvdb::tree::ValueAccessor<ColorGrid::TreeType, false>> ca;
            if (color_tree) ca.emplace(*color_tree);
            for (std::size_t i = r.begin(); i != r.end(); ++i) {
                const Coord c = UnpackLeafOrigin(band[i]);
                LeafTask t;
                t.tsdf = ta.probeLeaf(c);
                if (t.tsdf) {
                    t.weight = wa.probeLeaf(c);
                    if (ca) t.color = ca->probeLeaf(c);
                }
                sc.found[i] = t;
            }
        });
    sc.tasks.clear();
    sc.fresh.clear();
    for (std::size_t i = 0; i < band.size(); ++i) {
        if (sc.found[i].tsdf) {
            sc.tasks.push_back(sc.found[i]);
        } else {
            sc.fresh.push_back(band[i]);
        }
    }
    openvdb::FloatGrid::Accessor tsdf_acc = tsdf_->getAccessor();
    openvdb::FloatGrid::Accessor weight_acc = weight_->getAccessor();
    std::unique_ptr<ColorGrid::Accessor> color_acc;
    if (color_) color_acc = std::make_unique<ColorGrid::Accessor>(color_->getAccessor());
    // Carving also visits the existing leaves in the frustum that the band did not name.
    if (options_.carve) {
        const float far = pyramid.Tile(pyramid.levels() - 1, 0, 0).hi + trunc;
        const Planes frustum =
            Planes::Frustum(g, (-0.5f - g.cx) / g.fx, (g.width - 0.5f - g.cx) / g.fx,
                            (-0.5f - g.cy) / g.fy, (g.height - 0.5f - g.cy) / g.fy, 0.f, far);
        sc.extra.clear();
        CollectFrustumLeaves(tsdf_tree, frustum, band, &sc.extra);
        for (FloatLeaf* leaf : sc.extra) {
            LeafTask t;
            t.tsdf = leaf;
            t.weight = weight_acc.probeLeaf(leaf->origin());
            if (color_acc) t.color = color_acc->probeLeaf(leaf->origin());
            sc.tasks.push_back(t);
        }
    }

    // 4. Voxel updates, in parallel over leaves; each voxel is written by exactly one task.
    KernelContext ctx;
    ctx.g = g;
    if (use_color) {
        ctx.cg = MakeGeometry(color->K, color->world_from_cam, origin_m_, voxel_d);
        ctx.color = color->image.data;
        ctx.color_step = color->image.step[0];
    }
    ctx.pyramid = &pyramid;
    ctx.dmin = dmin;
    ctx.dmax = dmax;
    ctx.trunc = trunc;
    ctx.max_weight = options_.max_weight;
    ctx.frame = frames_;
    // Inner axis: the volume axis along which the camera depth changes fastest, so that a
    // column crosses the band in the fewest voxels.
    const Eigen::Vector3f rz = g.Rv.row(2).transpose().cwiseAbs();
    ctx.axis_a = rz.x() >= rz.y() ? (rz.x() >= rz.z() ? 0 : 2) : (rz.y() >= rz.z() ? 1 : 2);
    ctx.axis_b = (ctx.axis_a + 1) % 3;
    ctx.axis_c = (ctx.axis_a + 2) % 3;
    const Kernel kernel = options_.weighting == Weighting::kConstant
                              ? PickKernel<Weighting::kConstant>(options_.carve, use_color)
                              : PickKernel<Weighting::kLinearBehind>(options_.carve, use_color);
    // 4a. Fresh leaves first, before any existing voxel changes (the memory cap below may
    //     refuse them). Each is fused into a thread's scratch leaves (background values, no
    //     voxel active) and copied out only if a band voxel reached it: the band test is
    //     conservative, and most fresh leaves receive nothing (built-in scene: ~870 a frame,
    //     ~120 kept), so allocating them in the tree and removing them again cost more than
    //     fusing them. Only the kept ones are added to the grids, serially, in key order.
    const std::size_t n_fresh = sc.fresh.size();
    sc.fresh_counts.assign(n_fresh, LeafCount{});
    sc.kept.clear();
    sc.kept.resize(n_fresh);
    const float tsdf_bg = tsdf_tree.background(), weight_bg = weight_tree.background();
    const std::int32_t color_bg = color_tree ? color_tree->background() : 0;
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n_fresh),
                      [&](const tbb::blocked_range<std::size_t>& r) {
                          FreshScratch& fs = sc.fresh_scratch.local();
                          if (color_tree && !fs.color) fs.color = std::make_unique<ColorLeaf>();
                          for (std::size_t i = r.begin(); i < r.end(); ++i) {
                              const Coord c = UnpackLeafOrigin(sc.fresh[i]);
                              fs.tsdf.setOrigin(c);
                              fs.tsdf.fill(tsdf_bg, false);
                              fs.weight.setOrigin(c);
                              fs.weight.fill(weight_bg, false);
                              LeafTask t;
                              t.tsdf = &fs.tsdf;
                              t.weight = &fs.weight;
                              if (color_tree) {
                                  fs.color->setOrigin(c);
                                  fs.color->fill(color_bg, false);
                                  t.color = fs.color.get();
                              }
                              sc.fresh_counts[i] = kernel(ctx, t);
                              if (sc.fresh_counts[i].band == 0)
                                  continue;  // unchanged: nothing to keep
                              KeptLeaves& k = sc.kept[i];
                              k.tsdf = std::make_unique<FloatLeaf>(fs.tsdf);
                              k.weight = std::make_unique<FloatLeaf>(fs.weight);
                              if (color_tree) k.color = std::make_unique<ColorLeaf>(*fs.color);
                          }
                      });

    // The memory cap, on the fresh leaves that received band voxels.
    std::size_t kept = 0;
    for (const KeptLeaves& k : sc.kept) kept += k.tsdf != nullptr;
    const std::size_t max_leaves = MaxLeaves();
    const std::size_t leaves_before = tsdf_tree.leafCount();
    if (kept > 0 && (leaves_before > max_leaves || kept > max_leaves - leaves_before)) {
        sc.kept.clear();  // none is added: the volume's topology stays the previous frame's
        stats.leaves_refused = kept;
        if (options_.on_limit == LimitPolicy::kError) {
            if (origin_set_now) origin_set_ = false;
            std::ostringstream os;
            os << "TsdfVolume::Integrate: frame " << frames_ << " needs " << kept
               << " new leaves but the volume holds " << leaves_before << " of at most "
               << max_leaves << " (FusionOptions::max_voxels = " << options_.max_voxels
               << ", max_bytes = " << options_.max_bytes << ", " << BytesPerLeaf()
               << " bytes per leaf); raise the cap, or use LimitPolicy::kFreeze to keep fusing "
                  "into the existing leaves";
            throw ResourceLimit(os.str());
        }
        // kFreeze: the frame's contribution to the new leaves is dropped with them.
        sc.fresh_counts.assign(n_fresh, LeafCount{});
    }
    for (KeptLeaves& k : sc.kept) {
        if (!k.tsdf) continue;
        tsdf_acc.addLeaf(k.tsdf.release());
        weight_acc.addLeaf(k.weight.release());
        if (color_acc) color_acc->addLeaf(k.color.release());
        ++stats.leaves_allocated;
    }

    // 4b. The existing leaves (and carving's extra ones).
    sc.counts.assign(sc.tasks.size(), LeafCount{});
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, sc.tasks.size()),
                      [&](const tbb::blocked_range<std::size_t>& r) {
                          for (std::size_t i = r.begin(); i < r.end(); ++i) {
                              if (i + 1 < r.end()) PrefetchLeaf(sc.tasks[i + 1]);
                              sc.counts[i] = kernel(ctx, sc.tasks[i]);
                          }
                      });
    for (const auto* counts : {&sc.fresh_counts, &sc.counts}) {
        for (const LeafCount& n : *counts) {
            stats.voxels_updated += n.band + n.carved;
            stats.voxels_carved += n.carved;
            stats.voxels_visited += n.visited;
            stats.leaves_updated += !n.culled;
        }
    }
    ++frames_;
    stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return stats;
}

}  // namespace vantage
