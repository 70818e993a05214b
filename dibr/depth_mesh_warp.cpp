#include "dibr/depth_mesh_warp.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

#include "fusion/mesh.h"
#include "raycast/mesh_renderer.h"

namespace vantage {
namespace {

constexpr std::uint64_t kEmpty = std::numeric_limits<std::uint64_t>::max();
// Barycentric slack of the inside test: a pixel centre on a triangle's edge or vertex stays
// inside despite the float rounding of the projection (~1e-6 of a pixel).
constexpr float kEdgeSlack = 1e-5f;

// Depth jump test of one mesh edge; z1, z2 valid.
template <SplitRule kRule>
inline bool Splits(float z1, float z2, float param) {
    const float dz = std::abs(z1 - z2);
    if constexpr (kRule == SplitRule::kAbsolute) {
        return dz > param;
    } else {
        const float z = std::min(z1, z2);
        return dz > param * z * z;
    }
}

float SplitParam(const WarpOptions& o) {
    return o.split_rule == SplitRule::kAbsolute ? o.split_threshold_m : o.split_relative_per_m;
}

template <SplitRule kRule>
void ForegroundEdgesRows(const DepthImage& depth, float param, cv::Mat1b* out, int r0, int r1) {
    const int W = depth.cols, H = depth.rows;
    for (int v = r0; v < r1; ++v) {
        const float* row = depth[v];
        std::uint8_t* o = (*out)[v];
        for (int u = 0; u < W; ++u) {
            const float z = row[u];
            std::uint8_t flag = 0;
            if (IsValidDepth(z)) {
                for (int dv = -1; dv <= 1 && !flag; ++dv) {
                    const int vv = v + dv;
                    if (vv < 0 || vv >= H) continue;
                    const float* nrow = depth[vv];
                    for (int du = -1; du <= 1; ++du) {
                        const int uu = u + du;
                        if (uu < 0 || uu >= W || (du == 0 && dv == 0)) continue;
                        const float zn = nrow[uu];
                        if (IsValidDepth(zn) && zn > z && Splits<kRule>(z, zn, param)) {
                            flag = 255;
                            break;
                        }
                    }
                }
            }
            o[u] = flag;
        }
    }
}

void ForegroundEdgesInto(const DepthImage& depth, const WarpOptions& options, cv::Mat1b* out) {
    out->create(depth.rows, depth.cols);
    const float param = SplitParam(options);
    tbb::parallel_for(tbb::blocked_range<int>(0, depth.rows, 16),
                      [&](const tbb::blocked_range<int>& r) {
                          if (options.split_rule == SplitRule::kAbsolute) {
                              ForegroundEdgesRows<SplitRule::kAbsolute>(depth, param, out,
                                                                        r.begin(), r.end());
                          } else {
                              ForegroundEdgesRows<SplitRule::kRelative>(depth, param, out,
                                                                        r.begin(), r.end());
                          }
                      });
}

// A projected mesh vertex: virtual pixel coordinates and 1 / z (0 = not drawable).
struct Projected {
    float x, y, iz;
};

inline std::uint32_t FloatBits(float f) {
    std::uint32_t b;
    std::memcpy(&b, &f, sizeof b);
    return b;
}

inline void AtomicMin(std::atomic<std::uint64_t>* a, std::uint64_t key) {
    std::uint64_t cur = a->load(std::memory_order_relaxed);
    while (key < cur && !a->compare_exchange_weak(cur, key, std::memory_order_relaxed)) {
    }
}

}  // namespace

std::string ToString(SplitRule rule) {
    return rule == SplitRule::kAbsolute ? "absolute" : "relative";
}
std::string ToString(WarpBackend backend) {
    return backend == WarpBackend::kCpu ? "cpu" : "osmesa";
}
SplitRule ParseSplitRule(const std::string& name) {
    if (name == "absolute") return SplitRule::kAbsolute;
    if (name == "relative") return SplitRule::kRelative;
    throw InvalidArgument("split rule must be absolute|relative, not '" + name + "'");
}
WarpBackend ParseWarpBackend(const std::string& name) {
    if (name == "cpu") return WarpBackend::kCpu;
    if (name == "osmesa") return WarpBackend::kOsMesa;
    throw InvalidArgument("warp back end must be cpu|osmesa, not '" + name + "'");
}

void WarpOptions::Validate() const {
    VANTAGE_CHECK_ARG(std::isfinite(split_threshold_m) && split_threshold_m > 0.f,
                      "WarpOptions::split_threshold_m = " << split_threshold_m << ", need > 0");
    VANTAGE_CHECK_ARG(std::isfinite(split_relative_per_m) && split_relative_per_m > 0.f,
                      "WarpOptions::split_relative_per_m = " << split_relative_per_m
                                                             << ", need > 0");
    VANTAGE_CHECK_ARG(std::isfinite(near_m) && near_m > 0.f,
                      "WarpOptions::near_m = " << near_m << ", need > 0");
}

cv::Mat1b ForegroundSplitEdges(const DepthImage& depth, const WarpOptions& options) {
    options.Validate();
    cv::Mat1b out;
    ForegroundEdgesInto(depth, options, &out);
    return out;
}

struct DepthMeshWarper::Impl {
    std::vector<Projected> vertices;  // per source pixel
    std::unique_ptr<std::atomic<std::uint64_t>[]> visibility;
    std::size_t visibility_size = 0;
    cv::Mat1b fg_edges;
    std::unique_ptr<MeshRenderer> renderer;
    TriangleMesh mesh;
};

DepthMeshWarper::DepthMeshWarper(const WarpOptions& options)
    : options_((options.Validate(), options)), impl_(std::make_unique<Impl>()) {
    if (options_.backend == WarpBackend::kOsMesa) impl_->renderer = std::make_unique<MeshRenderer>();
}

DepthMeshWarper::~DepthMeshWarper() = default;

namespace {

// Index of the triangle (t = 0: top-left, right, below; t = 1: right, below-right, below) of
// the quad whose top-left pixel is (u, v), and its three source pixels.
inline void TriangleCorners(int u, int v, int t, int W, int idx[3]) {
    const int a = v * W + u;
    if (t == 0) {
        idx[0] = a;
        idx[1] = a + 1;
        idx[2] = a + W;
    } else {
        idx[0] = a + 1;
        idx[1] = a + W + 1;
        idx[2] = a + W;
    }
}

template <SplitRule kRule>
inline bool Drawable(const float* z, float param) {
    if (!IsValidDepth(z[0]) || !IsValidDepth(z[1]) || !IsValidDepth(z[2])) return false;
    return !Splits<kRule>(z[0], z[1], param) && !Splits<kRule>(z[1], z[2], param) &&
           !Splits<kRule>(z[0], z[2], param);
}

struct Counts {
    std::int64_t drawn = 0, split = 0;
};

template <SplitRule kRule>
Counts RasterizeRows(const DepthImage& depth,
                     const std::vector<Projected>& vert,
                     std::atomic<std::uint64_t>* vis,
                     const PinholeIntrinsics& K,
                     float param,
                     int r0,
                     int r1) {
    const int W = depth.cols;
    const float* zs = depth[0];
    Counts c;
    for (int v = r0; v < r1; ++v) {
        for (int u = 0; u + 1 < W; ++u) {
            for (int t = 0; t < 2; ++t) {
                int idx[3];
                TriangleCorners(u, v, t, W, idx);
                const float z[3] = {zs[idx[0]], zs[idx[1]], zs[idx[2]]};
                if (!IsValidDepth(z[0]) || !IsValidDepth(z[1]) || !IsValidDepth(z[2])) continue;
                if (!Drawable<kRule>(z, param)) {
                    ++c.split;
                    continue;
                }
                const Projected& p0 = vert[idx[0]];
                const Projected& p1 = vert[idx[1]];
                const Projected& p2 = vert[idx[2]];
                if (p0.iz <= 0.f || p1.iz <= 0.f || p2.iz <= 0.f) continue;
                const float area = (p1.x - p0.x) * (p2.y - p0.y) - (p1.y - p0.y) * (p2.x - p0.x);
                if (!(std::abs(area) > 1e-12f)) continue;
                // Bounding box of the pixel centres, widened by the rounding slack and
                // clamped before the integer conversion (a vertex near the near plane can
                // project arbitrarily far).
                constexpr float kBoxSlack = 1e-3f;
                const float wx = static_cast<float>(K.width), hy = static_cast<float>(K.height);
                const int x0 = static_cast<int>(
                    std::ceil(std::clamp(std::min({p0.x, p1.x, p2.x}) - kBoxSlack, -1.f, wx)));
                const int x1 = static_cast<int>(
                    std::floor(std::clamp(std::max({p0.x, p1.x, p2.x}) + kBoxSlack, -1.f, wx)));
                const int y0 = static_cast<int>(
                    std::ceil(std::clamp(std::min({p0.y, p1.y, p2.y}) - kBoxSlack, -1.f, hy)));
                const int y1 = static_cast<int>(
                    std::floor(std::clamp(std::max({p0.y, p1.y, p2.y}) + kBoxSlack, -1.f, hy)));
                if (x1 < 0 || y1 < 0 || x0 > K.width - 1 || y0 > K.height - 1) continue;
                if (x0 > x1 || y0 > y1) continue;
                ++c.drawn;
                const int xa = std::max(x0, 0), xb = std::min(x1, K.width - 1);
                const int ya = std::max(y0, 0), yb = std::min(y1, K.height - 1);
                const float inv_area = 1.f / area;
                const std::uint64_t id =
                    (static_cast<std::uint64_t>(v * W + u) << 1) | static_cast<std::uint64_t>(t);
                for (int y = ya; y <= yb; ++y) {
                    const float fy = static_cast<float>(y);
                    for (int x = xa; x <= xb; ++x) {
                        const float fx = static_cast<float>(x);
                        // Barycentric weights from edge functions; edges are inclusive (within
                        // kEdgeSlack, float rounding of the projection) so that shared edges leave
                        // no crack: the minimum key resolves the overlap.
                        const float b0 =
                            ((p1.x - fx) * (p2.y - fy) - (p1.y - fy) * (p2.x - fx)) * inv_area;
                        const float b1 =
                            ((p2.x - fx) * (p0.y - fy) - (p2.y - fy) * (p0.x - fx)) * inv_area;
                        const float b2 = 1.f - b0 - b1;
                        if (b0 < -kEdgeSlack || b1 < -kEdgeSlack || b2 < -kEdgeSlack) continue;
                        const float iz = b0 * p0.iz + b1 * p1.iz + b2 * p2.iz;
                        const float zd = 1.f / iz;
                        AtomicMin(&vis[y * K.width + x],
                                  (static_cast<std::uint64_t>(FloatBits(zd)) << 32) | id);
                    }
                }
            }
        }
    }
    return c;
}

}  // namespace

WarpResult DepthMeshWarper::Warp(const DepthImage& depth,
                                 const ColorImage& color,
                                 const PinholeIntrinsics& K_source,
                                 const VirtualCamera& target) {
    const auto t_start = std::chrono::steady_clock::now();
    K_source.Validate();
    target.K.Validate();
    ValidatePose(target.source_from_virtual, "VirtualCamera::source_from_virtual");
    VANTAGE_CHECK_ARG(depth.cols == K_source.width && depth.rows == K_source.height,
                      "depth " << depth.cols << "x" << depth.rows << " vs K_source "
                               << K_source.width << "x" << K_source.height);
    VANTAGE_CHECK_ARG(color.size() == depth.size(), "colour " << color.cols << "x" << color.rows
                                                              << " vs depth " << depth.cols
                                                              << "x" << depth.rows);
    VANTAGE_CHECK_ARG(depth.isContinuous() && color.isContinuous(),
                      "depth and colour must be continuous images");
    const int W = depth.cols, H = depth.rows;
    const PinholeIntrinsics& Kt = target.K;
    const int N = Kt.width * Kt.height;
    Impl& s = *impl_;
    ForegroundEdgesInto(depth, options_, &s.fg_edges);
    const Eigen::Isometry3f virtual_from_source = target.source_from_virtual.inverse().cast<float>();
    const Eigen::Matrix3f R = virtual_from_source.linear();
    const Eigen::Vector3f tr = virtual_from_source.translation();
    const float near = options_.near_m;
    const float param = SplitParam(options_);

    WarpResult out;
    out.depth.create(Kt.height, Kt.width);
    out.color.create(Kt.height, Kt.width);
    out.hole.create(Kt.height, Kt.width);
    out.contour.create(Kt.height, Kt.width);

    if (options_.backend == WarpBackend::kOsMesa) {
        // The mesh lives in the source camera frame ("world" = source), rendered from the
        // virtual camera at source_from_virtual. A second pass with contour flags as colours
        // gives the contour image.
        TriangleMesh& m = s.mesh;
        m.origin_m.setZero();
        m.vertices.resize(static_cast<std::size_t>(W) * H);
        m.colors.resize(m.vertices.size());
        m.normals.clear();
        m.triangles.clear();
        for (int v = 0; v < H; ++v) {
            for (int u = 0; u < W; ++u) {
                const float z = depth(v, u);
                m.vertices[v * W + u] = IsValidDepth(z) ? K_source.Unproject(float(u), float(v), z)
                                                        : Eigen::Vector3f::Zero();
                const cv::Vec3b c = color(v, u);
                m.colors[v * W + u] = {c[2], c[1], c[0]};
            }
        }
        const float* zs = depth[0];
        for (int v = 0; v + 1 < H; ++v) {
            for (int u = 0; u + 1 < W; ++u) {
                for (int t = 0; t < 2; ++t) {
                    int idx[3];
                    TriangleCorners(u, v, t, W, idx);
                    const float z[3] = {zs[idx[0]], zs[idx[1]], zs[idx[2]]};
                    if (!IsValidDepth(z[0]) || !IsValidDepth(z[1]) || !IsValidDepth(z[2])) continue;
                    const bool ok = options_.split_rule == SplitRule::kAbsolute
                                        ? Drawable<SplitRule::kAbsolute>(z, param)
                                        : Drawable<SplitRule::kRelative>(z, param);
                    if (ok) {
                        m.triangles.emplace_back(idx[0], idx[1], idx[2]);
                    } else {
                        ++out.split_triangles;
                    }
                }
            }
        }
        out.triangles = static_cast<std::int64_t>(m.triangles.size());
        MeshRenderOptions ro;
        ro.near_m = near;
        ro.far_m = 1000.f;
        s.renderer->SetMesh(m);
        MeshRenderImage img = s.renderer->Render(Kt, target.source_from_virtual, ro);
        out.depth = img.depth;
        out.color = img.color;
        for (int i = 0; i < W * H; ++i) {
            const std::uint8_t f = s.fg_edges(i / W, i % W);
            m.colors[i] = {f, f, f};
        }
        s.renderer->SetMesh(m);
        const MeshRenderImage flags = s.renderer->Render(Kt, target.source_from_virtual, ro);
        for (int v = 0; v < Kt.height; ++v) {
            for (int u = 0; u < Kt.width; ++u) {
                const bool hole = !IsValidDepth(out.depth(v, u));
                out.hole(v, u) = hole ? 255 : 0;
                out.contour(v, u) = !hole && flags.color(v, u)[0] > 0 ? 255 : 0;
                out.hole_pixels += hole;
            }
        }
        out.seconds =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
        return out;
    }

    // 1. Project every valid source pixel once.
    s.vertices.resize(static_cast<std::size_t>(W) * H);
    tbb::parallel_for(tbb::blocked_range<int>(0, H, 8), [&](const tbb::blocked_range<int>& r) {
        for (int v = r.begin(); v < r.end(); ++v) {
            const float* zrow = depth[v];
            Projected* prow = &s.vertices[static_cast<std::size_t>(v) * W];
            for (int u = 0; u < W; ++u) {
                const float z = zrow[u];
                if (!IsValidDepth(z)) {
                    prow[u] = {0.f, 0.f, 0.f};
                    continue;
                }
                const Eigen::Vector3f q = R * K_source.Unproject(float(u), float(v), z) + tr;
                if (!(q.z() >= near)) {
                    prow[u] = {0.f, 0.f, 0.f};
                    continue;
                }
                const float iz = 1.f / q.z();
                prow[u] = {Kt.fx * q.x() * iz + Kt.cx, Kt.fy * q.y() * iz + Kt.cy, iz};
            }
        }
    });
    // 2. Visibility buffer: the minimum (depth bits, triangle id) key per virtual pixel.
    if (s.visibility_size != static_cast<std::size_t>(N)) {
        s.visibility.reset(new std::atomic<std::uint64_t>[N]);
        s.visibility_size = static_cast<std::size_t>(N);
    }
    std::atomic<std::uint64_t>* vis = s.visibility.get();
    tbb::parallel_for(tbb::blocked_range<int>(0, N, 1 << 14), [&](const tbb::blocked_range<int>& r) {
        for (int i = r.begin(); i < r.end(); ++i) vis[i].store(kEmpty, std::memory_order_relaxed);
    });
    const Counts counts = tbb::parallel_reduce(
        tbb::blocked_range<int>(0, H - 1, 4), Counts{},
        [&](const tbb::blocked_range<int>& r, Counts c) {
            const Counts d = options_.split_rule == SplitRule::kAbsolute
                                 ? RasterizeRows<SplitRule::kAbsolute>(depth, s.vertices, vis, Kt,
                                                                       param, r.begin(), r.end())
                                 : RasterizeRows<SplitRule::kRelative>(depth, s.vertices, vis, Kt,
                                                                       param, r.begin(), r.end());
            c.drawn += d.drawn;
            c.split += d.split;
            return c;
        },
        [](Counts a, const Counts& b) {
            a.drawn += b.drawn;
            a.split += b.split;
            return a;
        });
    out.triangles = counts.drawn;
    out.split_triangles = counts.split;
    // 3. Resolve: shade each covered pixel from its winning triangle (perspective-correct
    // colour), mark holes and contour.
    const cv::Vec3b* src_color = color[0];
    const std::uint8_t* fg = s.fg_edges[0];
    out.hole_pixels = tbb::parallel_reduce(
        tbb::blocked_range<int>(0, Kt.height, 8), std::int64_t{0},
        [&](const tbb::blocked_range<int>& r, std::int64_t holes) {
            for (int y = r.begin(); y < r.end(); ++y) {
                float* drow = out.depth[y];
                cv::Vec3b* crow = out.color[y];
                std::uint8_t* hrow = out.hole[y];
                std::uint8_t* krow = out.contour[y];
                for (int x = 0; x < Kt.width; ++x) {
                    const std::uint64_t key = vis[y * Kt.width + x].load(std::memory_order_relaxed);
                    if (key == kEmpty) {
                        drow[x] = 0.f;
                        crow[x] = cv::Vec3b(0, 0, 0);
                        hrow[x] = 255;
                        krow[x] = 0;
                        ++holes;
                        continue;
                    }
                    const std::uint32_t id = static_cast<std::uint32_t>(key & 0xffffffffu);
                    const int quad = static_cast<int>(id >> 1);
                    int idx[3];
                    TriangleCorners(quad % W, quad / W, static_cast<int>(id & 1u), W, idx);
                    const Projected& p0 = s.vertices[idx[0]];
                    const Projected& p1 = s.vertices[idx[1]];
                    const Projected& p2 = s.vertices[idx[2]];
                    const float fx = static_cast<float>(x), fy = static_cast<float>(y);
                    const float inv_area =
                        1.f / ((p1.x - p0.x) * (p2.y - p0.y) - (p1.y - p0.y) * (p2.x - p0.x));
                    const float b0 = std::max(
                        0.f, ((p1.x - fx) * (p2.y - fy) - (p1.y - fy) * (p2.x - fx)) * inv_area);
                    const float b1 = std::max(
                        0.f, ((p2.x - fx) * (p0.y - fy) - (p2.y - fy) * (p0.x - fx)) * inv_area);
                    const float b2 = std::max(0.f, 1.f - b0 - b1);
                    const float w0 = b0 * p0.iz, w1 = b1 * p1.iz, w2 = b2 * p2.iz;
                    const float inv_w = 1.f / (w0 + w1 + w2);
                    std::uint32_t zbits = static_cast<std::uint32_t>(key >> 32);
                    float z;
                    std::memcpy(&z, &zbits, sizeof z);
                    drow[x] = z;
                    const cv::Vec3b& c0 = src_color[idx[0]];
                    const cv::Vec3b& c1 = src_color[idx[1]];
                    const cv::Vec3b& c2 = src_color[idx[2]];
                    for (int k = 0; k < 3; ++k) {
                        crow[x][k] = cv::saturate_cast<std::uint8_t>(
                            (w0 * c0[k] + w1 * c1[k] + w2 * c2[k]) * inv_w);
                    }
                    hrow[x] = 0;
                    krow[x] = (fg[idx[0]] | fg[idx[1]] | fg[idx[2]]) ? 255 : 0;
                }
            }
            return holes;
        },
        [](std::int64_t a, std::int64_t b) { return a + b; });
    out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
    return out;
}

}  // namespace vantage
