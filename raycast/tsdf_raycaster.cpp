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

namespace vantage {
namespace {

using openvdb::Coord;
using FloatTree = openvdb::FloatGrid::TreeType;
using FloatLeaf = FloatTree::LeafNodeType;
using ColorTree = openvdb::Vec3SGrid::TreeType;
constexpr int kTile = 8;  // pixels per range-map tile edge
constexpr float kInf = std::numeric_limits<float>::infinity();

/// floor() to int without a libm call.
inline int FloorInt(float x) {
    const int i = static_cast<int>(x);
    return i - (x < static_cast<float>(i));
}

inline int LeafOffset(int x, int y, int z) { return ((x & 7) << 6) | ((y & 7) << 3) | (z & 7); }

/// The camera in the volume frame, lengths in voxels.
struct Camera {
    Eigen::Matrix3f R;  // volume_from_cam rotation
    Eigen::Vector3f C;  // camera centre, voxels
    float fx, fy, cx, cy;
    int width, height;
    float voxel_m;

    /// Ray direction (voxels per metre of z-depth) of pixel (u, v).
    Eigen::Vector3f Direction(float u, float v) const {
        return R * Eigen::Vector3f((u - cx) / fx, (v - cy) / fy, 1.f) / voxel_m;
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

/// Per-task state of the pixel loop: accessors and the current leaf.
class RayMarcher {
   public:
    RayMarcher(const TsdfVolume& volume, float min_weight)
        : tacc_(volume.tsdf().tree()),
          wacc_(volume.weight().tree()),
          inv_voxel_(static_cast<float>(1.0 / volume.options().voxel_size_m)),
          min_w_(min_weight) {}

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
        if (!(wbuf_[n] > min_w_)) return false;
        *value = tbuf_[n] * inv_voxel_;
        return true;
    }

    /// Trilinear TSDF (voxels) at p; false unless all 8 corners are observed.
    bool Trilinear(const Eigen::Vector3f& p, float* value) {
        const int x = FloorInt(p.x()), y = FloorInt(p.y()), z = FloorInt(p.z());
        const float fx = p.x() - x, fy = p.y() - y, fz = p.z() - z;
        std::array<float, 8> c;
        if ((x & 7) != 7 && (y & 7) != 7 && (z & 7) != 7) {
            if (!Leaf(x, y, z)) return false;
            const int n = LeafOffset(x, y, z);
            static constexpr std::array<int, 8> kOff = {0, 1, 8, 9, 64, 65, 72, 73};
            for (int i = 0; i < 8; ++i) {
                if (!(wbuf_[n + kOff[i]] > min_w_)) return false;
                c[i] = tbuf_[n + kOff[i]];
            }
        } else {
            for (int i = 0; i < 8; ++i) {
                const Coord ijk(x + (i >> 2), y + ((i >> 1) & 1), z + (i & 1));
                if (!(wacc_.getValue(ijk) > min_w_)) return false;
                c[i] = tacc_.getValue(ijk);
            }
        }
        // c[i]: bit 2 = x, bit 1 = y, bit 0 = z.
        const float c00 = c[0] + (c[1] - c[0]) * fz, c01 = c[2] + (c[3] - c[2]) * fz;
        const float c10 = c[4] + (c[5] - c[4]) * fz, c11 = c[6] + (c[7] - c[6]) * fz;
        const float c0 = c00 + (c01 - c00) * fy, c1 = c10 + (c11 - c10) * fy;
        *value = (c0 + (c1 - c0) * fx) * inv_voxel_;
        return true;
    }

   private:
    /// Points tbuf_/wbuf_ at the leaf of voxel (x, y, z); false if it is not allocated.
    bool Leaf(int x, int y, int z) {
        const Coord origin(x & ~7, y & ~7, z & ~7);
        if (origin != origin_ || first_) {
            first_ = false;
            origin_ = origin;
            const FloatLeaf* t = tacc_.probeConstLeaf(origin);
            const FloatLeaf* w = t ? wacc_.probeConstLeaf(origin) : nullptr;
            tbuf_ = t ? t->buffer().data() : nullptr;
            wbuf_ = w ? w->buffer().data() : nullptr;
        }
        return wbuf_ != nullptr;
    }

    openvdb::tree::ValueAccessor<const FloatTree> tacc_, wacc_;
    const float inv_voxel_, min_w_;
    Coord origin_;
    bool first_ = true;
    const float* tbuf_ = nullptr;
    const float* wbuf_ = nullptr;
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

}  // namespace

void RaycastOptions::Validate() const {
    VANTAGE_CHECK_ARG(std::isfinite(min_weight), "RaycastOptions::min_weight = " << min_weight);
    VANTAGE_CHECK_ARG(std::isfinite(near_m) && near_m > 0.f, "RaycastOptions::near_m = " << near_m);
    VANTAGE_CHECK_ARG(std::isfinite(far_m) && (far_m == 0.f || far_m > near_m),
                      "RaycastOptions::far_m = " << far_m << " (0 or > near_m = " << near_m << ")");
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
    const Eigen::Matrix3f cam_from_volume_R = cam.R.transpose();

    // 1. Leaves in the frustum, found through the tree (nodes outside it are skipped whole).
    const Frustum frustum = MakeFrustum(cam, options.near_m, options.far_m);
    std::vector<const FloatLeaf*> leaves;
    const auto& root = volume.tsdf().tree().root();
    const auto node_box = [](const openvdb::CoordBBox& b, Eigen::Vector3f* lo,
                             Eigen::Vector3f* hi) {
        // Samples of a node's voxels reach one voxel beyond its index box.
        *lo = Eigen::Vector3f(b.min().x() - 1.f, b.min().y() - 1.f, b.min().z() - 1.f);
        *hi = Eigen::Vector3f(b.max().x() + 1.f, b.max().y() + 1.f, b.max().z() + 1.f);
    };
    Eigen::Vector3f lo, hi;
    for (auto i5 = root.cbeginChildOn(); i5; ++i5) {
        node_box(i5->getNodeBoundingBox(), &lo, &hi);
        if (!frustum.Intersects(lo, hi)) continue;
        for (auto i4 = i5->cbeginChildOn(); i4; ++i4) {
            node_box(i4->getNodeBoundingBox(), &lo, &hi);
            if (!frustum.Intersects(lo, hi)) continue;
            for (auto il = i4->cbeginChildOn(); il; ++il) {
                if (il->isEmpty()) continue;
                node_box(il->getNodeBoundingBox(), &lo, &hi);
                if (frustum.Intersects(lo, hi)) leaves.push_back(&*il);
            }
        }
    }
    out.leaves_in_frustum = leaves.size();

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
                    const openvdb::CoordBBox b = leaves[li]->getNodeBoundingBox();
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

    // 3. One ray per pixel, tile rows as tasks.
    const float far_m = options.far_m > 0 ? options.far_m : kInf;
    const ColorTree* color_tree = options.color ? &volume.color()->tree() : nullptr;
    tbb::enumerable_thread_specific<std::size_t> hits(0);
    tbb::parallel_for(tbb::blocked_range<int>(0, nty), [&](const tbb::blocked_range<int>& rows) {
        RayMarcher march(volume, min_w);
        std::optional<openvdb::tree::ValueAccessor<const ColorTree>> cacc;
        if (color_tree) cacc.emplace(*color_tree);
        std::size_t& n_hits = hits.local();
        for (int ty = rows.begin(); ty != rows.end(); ++ty) {
            for (int tx = 0; tx < ntx; ++tx) {
                const std::size_t t = static_cast<std::size_t>(ty) * ntx + tx;
                const float z_lo = std::max(tile_near_[t], options.near_m);
                const float z_hi = std::min(tile_far_[t], far_m);
                if (!(z_lo <= z_hi)) continue;
                const int v_end = std::min(K.height, (ty + 1) * kTile);
                const int u_end = std::min(K.width, (tx + 1) * kTile);
                for (int v = ty * kTile; v < v_end; ++v) {
                    for (int u = tx * kTile; u < u_end; ++u) {
                        const Eigen::Vector3f D =
                            cam.Direction(static_cast<float>(u), static_cast<float>(v));
                        const float z_per_voxel = 1.f / D.norm();
                        const auto at = [&](float z) -> Eigen::Vector3f { return cam.C + z * D; };
                        float z = z_lo, prev_z = 0, prev_v = 0;
                        bool have_prev = false;
                        float hit_z = 0;
                        for (int step = 0; step < 1 << 14 && z <= z_hi; ++step) {
                            const Eigen::Vector3f p = at(z);
                            float val = 0;
                            bool missing = false;
                            if (!march.Nearest(p, &val, &missing)) {
                                have_prev = false;
                                if (missing) {
                                    const Coord origin(FloorInt(p.x() + 0.5f) & ~7,
                                                       FloorInt(p.y() + 0.5f) & ~7,
                                                       FloorInt(p.z() + 0.5f) & ~7);
                                    const float z_exit = LeafExitZ(cam.C, D, origin);
                                    z = std::max(z_exit, z) + 1e-3f * z_per_voxel;
                                } else {
                                    z += z_per_voxel;
                                }
                                continue;
                            }
                            if (have_prev && prev_v > 0.f && val <= 0.f) {
                                // Bracketed between prev_z (+) and z (-): refine on trilinear
                                // samples (all 8 corners observed) by regula falsi.
                                float za = prev_z, zb = z, fa = 0, fb = 0;
                                bool ok =
                                    march.Trilinear(at(za), &fa) && march.Trilinear(at(zb), &fb);
                                if (ok && fa <= 0.f) {  // the crossing lies before za
                                    const float zc = za - z_per_voxel;
                                    float fc = 0;
                                    ok = march.Trilinear(at(zc), &fc) && fc > 0.f;
                                    if (ok) {
                                        zb = za, fb = fa, za = zc, fa = fc;
                                    }
                                } else if (ok && fb > 0.f) {  // ... or after zb
                                    const float zc = zb + z_per_voxel;
                                    float fc = 0;
                                    ok = march.Trilinear(at(zc), &fc) && fc <= 0.f;
                                    if (ok) {
                                        za = zb, fa = fb, zb = zc, fb = fc;
                                    }
                                }
                                if (ok) {
                                    for (int it = 0; it < 3; ++it) {
                                        const float zm = za + (zb - za) * fa / (fa - fb);
                                        float fm = 0;
                                        if (!march.Trilinear(at(zm), &fm)) break;
                                        if (fm > 0.f) {
                                            za = zm, fa = fm;
                                        } else {
                                            zb = zm, fb = fm;
                                        }
                                        if (std::abs(fm) < 1e-4f) break;
                                    }
                                    hit_z = za + (zb - za) * fa / (fa - fb);
                                    break;
                                }
                                // A cell with an unobserved corner makes no surface, as in
                                // marching cubes: march on.
                            }
                            have_prev = true;
                            prev_v = val;
                            prev_z = z;
                            z += (val > 1.25f ? 0.8f * val : 1.f) * z_per_voxel;
                        }
                        if (!(hit_z > 0.f)) continue;
                        out.depth(v, u) = hit_z;
                        ++n_hits;
                        const Eigen::Vector3f p = at(hit_z);
                        if (options.normals) {
                            Eigen::Vector3f g;
                            bool ok = true;
                            for (int a = 0; a < 3 && ok; ++a) {
                                Eigen::Vector3f dp = Eigen::Vector3f::Zero();
                                dp[a] = 1.f;
                                float f1 = 0, f0 = 0;
                                ok = march.Trilinear(p + dp, &f1) && march.Trilinear(p - dp, &f0);
                                g[a] = f1 - f0;
                            }
                            if (ok && g.squaredNorm() > 0.f) {
                                Eigen::Vector3f n = (cam_from_volume_R * g).normalized();
                                if (n.dot(Eigen::Vector3f((u - cam.cx) / cam.fx,
                                                          (v - cam.cy) / cam.fy, 1.f)) > 0)
                                    n = -n;
                                out.normal_in_cam(v, u) = cv::Vec3f(n.x(), n.y(), n.z());
                            }
                        }
                        if (cacc) {
                            const Coord ijk(FloorInt(p.x() + 0.5f), FloorInt(p.y() + 0.5f),
                                            FloorInt(p.z() + 0.5f));
                            const openvdb::Vec3s c = cacc->getValue(ijk);
                            const auto to8 = [](float x) {
                                return static_cast<uchar>(std::clamp(x + 0.5f, 0.f, 255.f));
                            };
                            out.color(v, u) = cv::Vec3b(to8(c[0]), to8(c[1]), to8(c[2]));
                        }
                    }
                }
            }
        }
    });
    for (const std::size_t n : hits) out.hits += n;
    out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
    return out;
}

}  // namespace vantage
