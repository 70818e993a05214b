#include "datasets/synthetic.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "datasets/internal/synth_geometry.h"
#include "datasets/internal/synth_random.h"

namespace vantage {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegToRad = kPi / 180.0;
constexpr double kRadToDeg = 180.0 / kPi;

// Streams of the counter-based RNG: every random decision uses its own stream.
enum RandomStream : std::uint64_t {
    kStreamGrazing = 0,
    kStreamEdge = 1,
    kStreamNoise1 = 2,
    kStreamNoise2 = 3,
};
// Domain separators so that seeds of different consumers never collide.
constexpr std::uint64_t kDomainPath = 0x50415448ULL;     // "PATH"
constexpr std::uint64_t kDomainTexture = 0x54455854ULL;  // "TEXT"
constexpr std::uint64_t kDomainGrain = 0x47524149ULL;    // "GRAI"
constexpr std::uint64_t kDomainSensor = 0x53454e53ULL;   // "SENS"

bool IsUnitRgb(const Eigen::Vector3d& rgb) {
    return rgb.allFinite() && rgb.minCoeff() >= 0.0 && rgb.maxCoeff() <= 1.0;
}

// ------------------------------------------------------------------------------------------
// Ray casting over all primitives, grouped by shape so the inner loops carry no shape switch.

class RayCaster {
  public:
    struct Hit {
        double t = internal::kRayMiss;  // in units of |d_w|
        int index = -1;                 // primitive index in the description
    };

    // world_from_local: the pose of every primitive (the scene at one time), same indexing.
    RayCaster(const SynthSceneDescription& description,
              const std::vector<Pose>& world_from_local,
              const Eigen::Vector3d& origin_w)
        : description_(description), world_from_local_(world_from_local), origin_w_(origin_w) {
        const auto& prims = description.primitives;
        for (int i = 0; i < static_cast<int>(prims.size()); ++i) {
            const SynthPrimitive& p = prims[i];
            const Pose& pose = world_from_local[i];
            Item item;
            item.local_from_world = pose.linear().transpose();
            item.origin_l = item.local_from_world * (origin_w - pose.translation());
            item.size = p.size_m;
            item.index = i;
            groups_[static_cast<int>(p.shape)].push_back(item);
        }
    }

    /// Restricts every primitive to the pixels its bounding sphere can project to (rendering
    /// only; origin_w must be the camera centre). Conservative: the image-space box of the
    /// projected bounding cube, plus one pixel, or the whole image when the sphere reaches
    /// behind the camera. Culling never changes a hit, only skips impossible ones.
    void CullToImage(const PinholeIntrinsics& K, const Eigen::Matrix3d& world_from_cam_r) {
        const Eigen::Matrix3d cam_from_world_r = world_from_cam_r.transpose();
        for (auto& group : groups_) {
            for (Item& it : group) {
                const SynthPrimitive& p = description_.primitives[it.index];
                const Eigen::Vector3d c =
                    cam_from_world_r * (world_from_local_[it.index].translation() - origin_w_);
                const double rho = BoundingRadius(p) * (1.0 + 1e-9) + 1e-9;
                if (c.z() - rho < 1e-6 * (1.0 + c.norm())) continue;  // whole image
                double u0 = internal::kRayMiss, u1 = -internal::kRayMiss;
                double v0 = internal::kRayMiss, v1 = -internal::kRayMiss;
                for (int corner = 0; corner < 8; ++corner) {
                    const Eigen::Vector3d q =
                        c + rho * Eigen::Vector3d(corner & 1 ? 1 : -1, corner & 2 ? 1 : -1,
                                                  corner & 4 ? 1 : -1);
                    const double u = K.fx * q.x() / q.z() + K.cx, v = K.fy * q.y() / q.z() + K.cy;
                    u0 = std::min(u0, u);
                    u1 = std::max(u1, u);
                    v0 = std::min(v0, v);
                    v1 = std::max(v1, v);
                }
                it.u0 = ClampPixel(std::floor(u0) - 1.0);
                it.u1 = ClampPixel(std::ceil(u1) + 1.0);
                it.v0 = ClampPixel(std::floor(v0) - 1.0);
                it.v1 = ClampPixel(std::ceil(v1) + 1.0);
            }
        }
    }

    /// Nearest hit of origin_w + t d_w, t > 0, for pixel (u, v) (any pixel when not culled).
    Hit Intersect(const Eigen::Vector3d& d_w, int u = 0, int v = 0) const {
        Hit best;
        for (const Item& it : groups_[static_cast<int>(SynthShape::kBox)]) {
            if (!it.Covers(u, v)) continue;
            Consider(internal::IntersectBox(it.origin_l, it.local_from_world * d_w, it.size), it,
                     &best);
        }
        for (const Item& it : groups_[static_cast<int>(SynthShape::kSphere)]) {
            if (!it.Covers(u, v)) continue;
            Consider(internal::IntersectSphere(it.origin_l, it.local_from_world * d_w, it.size.x()),
                     it, &best);
        }
        for (const Item& it : groups_[static_cast<int>(SynthShape::kCylinder)]) {
            if (!it.Covers(u, v)) continue;
            Consider(internal::IntersectCylinder(it.origin_l, it.local_from_world * d_w,
                                                 it.size.x(), it.size.z()),
                     it, &best);
        }
        for (const Item& it : groups_[static_cast<int>(SynthShape::kRectangle)]) {
            if (!it.Covers(u, v)) continue;
            Consider(internal::IntersectRectangle(it.origin_l, it.local_from_world * d_w,
                                                  it.size.x(), it.size.y()),
                     it, &best);
        }
        return best;
    }

    /// Local hit point and outward local normal of a hit.
    void Surface(const Hit& hit,
                 const Eigen::Vector3d& d_w,
                 Eigen::Vector3d* p_l,
                 Eigen::Vector3d* n_l) const {
        const SynthPrimitive& prim = description_.primitives[hit.index];
        const Pose& world_from_local = world_from_local_[hit.index];
        const Eigen::Matrix3d local_from_world = world_from_local.linear().transpose();
        const Eigen::Vector3d o_l = local_from_world * (origin_w_ - world_from_local.translation());
        *p_l = o_l + hit.t * (local_from_world * d_w);
        switch (prim.shape) {
            case SynthShape::kBox:
                *n_l = internal::BoxNormal(*p_l, prim.size_m);
                break;
            case SynthShape::kSphere:
                *n_l = p_l->normalized();
                break;
            case SynthShape::kCylinder:
                *n_l = internal::CylinderNormal(*p_l, prim.size_m.x(), prim.size_m.z());
                break;
            case SynthShape::kRectangle:
                *n_l = Eigen::Vector3d::UnitZ();
                break;
        }
    }

  private:
    struct Item {
        Eigen::Matrix3d local_from_world;
        Eigen::Vector3d origin_l;
        Eigen::Vector3d size;
        int index = 0;
        int u0 = std::numeric_limits<int>::min(), u1 = std::numeric_limits<int>::max();
        int v0 = std::numeric_limits<int>::min(), v1 = std::numeric_limits<int>::max();
        bool Covers(int u, int v) const { return u >= u0 && u <= u1 && v >= v0 && v <= v1; }
    };

    static double BoundingRadius(const SynthPrimitive& p) {
        switch (p.shape) {
            case SynthShape::kBox:
                return p.size_m.norm();
            case SynthShape::kSphere:
                return p.size_m.x();
            case SynthShape::kCylinder:
                return std::hypot(p.size_m.x(), p.size_m.z());
            case SynthShape::kRectangle:
                return std::hypot(p.size_m.x(), p.size_m.y());
        }
        return internal::kRayMiss;
    }
    static int ClampPixel(double x) { return static_cast<int>(std::clamp(x, -1e9, 1e9)); }

    static void Consider(double t, const Item& it, Hit* best) {
        if (t < best->t) {
            best->t = t;
            best->index = it.index;
        }
    }

    const SynthSceneDescription& description_;
    const std::vector<Pose>& world_from_local_;
    const Eigen::Vector3d origin_w_;
    std::array<std::vector<Item>, 4> groups_;
};

// ------------------------------------------------------------------------------------------
// Appearance.

// 2D surface coordinates (m) of a local surface point (see SynthPattern).
Eigen::Vector2d SurfaceCoordinates(const SynthPrimitive& prim,
                                   const Eigen::Vector3d& p_l,
                                   const Eigen::Vector3d& n_l) {
    switch (prim.shape) {
        case SynthShape::kBox: {
            if (n_l.x() != 0.0) return {p_l.y(), p_l.z()};
            if (n_l.y() != 0.0) return {p_l.x(), p_l.z()};
            return {p_l.x(), p_l.y()};
        }
        case SynthShape::kSphere: {
            const double r = prim.size_m.x();
            const double lat = std::acos(std::clamp(p_l.z() / r, -1.0, 1.0));
            return {r * std::atan2(p_l.y(), p_l.x()), r * lat};
        }
        case SynthShape::kCylinder: {
            if (n_l.z() != 0.0) return {p_l.x(), p_l.y()};
            return {prim.size_m.x() * std::atan2(p_l.y(), p_l.x()), p_l.z()};
        }
        case SynthShape::kRectangle:
            return {p_l.x(), p_l.y()};
    }
    return {0.0, 0.0};
}

bool OddCell(double x) { return (static_cast<std::int64_t>(std::floor(x)) & 1) != 0; }

// Albedo (RGB in [0, 1]) of a material at surface coordinates st.
Eigen::Vector3d Albedo(const SynthMaterial& m,
                       std::uint64_t texture_seed,
                       std::uint64_t grain_seed,
                       const Eigen::Vector2d& st) {
    const double u = st.x() / m.period_m, v = st.y() / m.period_m;
    double w = 0.0;
    switch (m.pattern) {
        case SynthPattern::kPlain:
            break;
        case SynthPattern::kChecker:
            w = OddCell(u) != OddCell(v) ? 1.0 : 0.0;
            break;
        case SynthPattern::kStripes:
            w = OddCell(u) ? 1.0 : 0.0;
            break;
        case SynthPattern::kValueNoise: {
            const double n = 0.65 * internal::ValueNoise2(texture_seed, u, v) +
                             0.35 * internal::ValueNoise2(texture_seed + 1, 2.0 * u, 2.0 * v);
            w = std::clamp((n - 0.5) * 1.8 + 0.5, 0.0, 1.0);  // stretch contrast
            break;
        }
    }
    const double grain = 0.95 + 0.1 * internal::ValueNoise2(grain_seed, 4.0 * u, 4.0 * v);
    return (m.base_rgb + w * (m.alt_rgb - m.base_rgb)) * grain;
}

cv::Vec3b ToBgr8(const Eigen::Vector3d& rgb) {
    auto q = [](double c) {
        return static_cast<std::uint8_t>(std::lround(std::clamp(c, 0.0, 1.0) * 255.0));
    };
    return {q(rgb.z()), q(rgb.y()), q(rgb.x())};
}

// ------------------------------------------------------------------------------------------
// Default scene construction helpers.

Eigen::Matrix3d FrameFromAxes(const Eigen::Vector3d& x_axis, const Eigen::Vector3d& z_axis) {
    Eigen::Matrix3d r;
    r.col(0) = x_axis.normalized();
    r.col(2) = z_axis.normalized();
    r.col(1) = r.col(2).cross(r.col(0));
    return r;
}

Pose MakePose(const Eigen::Vector3d& t, const Eigen::Matrix3d& r) {
    Pose p = Pose::Identity();
    p.linear() = r;
    p.translation() = t;
    return p;
}

Eigen::Matrix3d Yaw(double deg) {
    return Eigen::AngleAxisd(deg * kDegToRad, Eigen::Vector3d::UnitY()).toRotationMatrix();
}

SynthMaterial Material(const Eigen::Vector3d& base,
                       const Eigen::Vector3d& alt,
                       SynthPattern pattern,
                       double period_m) {
    SynthMaterial m;
    m.base_rgb = base;
    m.alt_rgb = alt;
    m.pattern = pattern;
    m.period_m = period_m;
    return m;
}

SynthPrimitive Primitive(SynthShape shape,
                         const Pose& world_from_local,
                         const Eigen::Vector3d& size,
                         SynthDefaultObject id,
                         const SynthMaterial& material) {
    SynthPrimitive p;
    p.shape = shape;
    p.world_from_local = world_from_local;
    p.size_m = size;
    p.object_id = static_cast<std::uint8_t>(id);
    p.material = material;
    return p;
}

// ------------------------------------------------------------------------------------------
// Tessellation.

class MeshBuilder {
  public:
    explicit MeshBuilder(SynthMesh* mesh) : mesh_(mesh) {}

    // Starts a primitive placed at world_from_local: later vertices are given in its local frame.
    void Begin(const SynthPrimitive& prim, const Pose& world_from_local) {
        world_from_local_ = world_from_local;
        local_.clear();
        const Eigen::Vector3d& c = prim.material.base_rgb;
        color_ = {ToU8(c.x()), ToU8(c.y()), ToU8(c.z())};
        base_ = static_cast<int>(mesh_->vertices_w.size());
    }
    int AddVertex(const Eigen::Vector3d& p_l) {
        local_.push_back(p_l);
        mesh_->vertices_w.push_back(world_from_local_ * p_l);
        mesh_->colors.push_back(color_);
        return static_cast<int>(mesh_->vertices_w.size()) - 1 - base_;
    }
    // Adds a triangle (local indices) oriented so that its normal points away from `inside_l`.
    void AddTriangle(int a, int b, int c, const Eigen::Vector3d& inside_l) {
        const Eigen::Vector3d &pa = local_[a], &pb = local_[b], &pc = local_[c];
        const Eigen::Vector3d n = (pb - pa).cross(pc - pa);
        if (n.dot((pa + pb + pc) / 3.0 - inside_l) < 0.0) std::swap(b, c);
        mesh_->faces.push_back({base_ + a, base_ + b, base_ + c});
    }

  private:
    static std::uint8_t ToU8(double c) {
        return static_cast<std::uint8_t>(std::lround(std::clamp(c, 0.0, 1.0) * 255.0));
    }
    SynthMesh* mesh_;
    Pose world_from_local_ = Pose::Identity();
    std::vector<Eigen::Vector3d> local_;  // this primitive's vertices, local frame
    std::array<std::uint8_t, 3> color_{};
    int base_ = 0;
};

void TessellateBox(const SynthPrimitive& prim, MeshBuilder* mb) {
    const Eigen::Vector3d& h = prim.size_m;
    for (int axis = 0; axis < 3; ++axis) {
        for (double sign : {-1.0, 1.0}) {
            const int a = (axis + 1) % 3, b = (axis + 2) % 3;
            Eigen::Vector3d corner[4];
            const double sa[4] = {-1, 1, 1, -1}, sb[4] = {-1, -1, 1, 1};
            int idx[4];
            for (int k = 0; k < 4; ++k) {
                corner[k] = Eigen::Vector3d::Zero();
                corner[k][axis] = sign * h[axis];
                corner[k][a] = sa[k] * h[a];
                corner[k][b] = sb[k] * h[b];
                idx[k] = mb->AddVertex(corner[k]);
            }
            mb->AddTriangle(idx[0], idx[1], idx[2], Eigen::Vector3d::Zero());
            mb->AddTriangle(idx[0], idx[2], idx[3], Eigen::Vector3d::Zero());
        }
    }
}

void TessellateRectangle(const SynthPrimitive& prim, MeshBuilder* mb) {
    const double hx = prim.size_m.x(), hy = prim.size_m.y();
    const int i0 = mb->AddVertex({-hx, -hy, 0}), i1 = mb->AddVertex({hx, -hy, 0});
    const int i2 = mb->AddVertex({hx, hy, 0}), i3 = mb->AddVertex({-hx, hy, 0});
    const Eigen::Vector3d below(0, 0, -1);  // counter-clockwise about local +z
    mb->AddTriangle(i0, i1, i2, below);
    mb->AddTriangle(i0, i2, i3, below);
}

// UV sphere: n_lat rings of latitude, 2 n_lat segments of longitude. Returns the achieved
// bound r - min(distance of a triangle plane from the centre); every point of an inscribed
// triangle is at least that far from the centre, so the mesh lies in the shell [r - err, r].
double SphereError(double r, int n_lat) {
    const int n_lon = 2 * n_lat;
    double min_dist = r;
    auto point = [&](int i, int j) {
        const double th = kPi * i / n_lat, ph = 2.0 * kPi * j / n_lon;
        return Eigen::Vector3d(r * std::sin(th) * std::cos(ph), r * std::sin(th) * std::sin(ph),
                               r * std::cos(th));
    };
    for (int i = 0; i < n_lat; ++i) {
        // All cells of a ring are congruent: checking longitude 0 suffices.
        const Eigen::Vector3d p00 = point(i, 0), p01 = point(i, 1);
        const Eigen::Vector3d p10 = point(i + 1, 0), p11 = point(i + 1, 1);
        const Eigen::Vector3d tris[2][3] = {{p00, p10, p11}, {p00, p11, p01}};
        for (const auto& tri : tris) {
            const Eigen::Vector3d n = (tri[1] - tri[0]).cross(tri[2] - tri[0]);
            if (n.norm() < 1e-300) continue;  // degenerate pole triangle
            min_dist = std::min(min_dist, std::abs(n.normalized().dot(tri[0])));
        }
    }
    return r - min_dist;
}

double TessellateSphere(const SynthPrimitive& prim, double max_err, MeshBuilder* mb) {
    const double r = prim.size_m.x();
    int n_lat = 4;
    while (SphereError(r, n_lat) > max_err && n_lat < 4096) n_lat = n_lat + 1 + n_lat / 8;
    const int n_lon = 2 * n_lat;
    const int north = mb->AddVertex({0, 0, r});
    std::vector<int> ring_start;
    for (int i = 1; i < n_lat; ++i) {
        ring_start.push_back(-1);
        const double th = kPi * i / n_lat;
        for (int j = 0; j < n_lon; ++j) {
            const double ph = 2.0 * kPi * j / n_lon;
            const int id = mb->AddVertex({r * std::sin(th) * std::cos(ph),
                                          r * std::sin(th) * std::sin(ph), r * std::cos(th)});
            if (j == 0) ring_start.back() = id;
        }
    }
    const int south = mb->AddVertex({0, 0, -r});
    const Eigen::Vector3d c = Eigen::Vector3d::Zero();
    auto ring = [&](int i, int j) { return ring_start[i] + (j % n_lon); };
    for (int j = 0; j < n_lon; ++j) mb->AddTriangle(north, ring(0, j), ring(0, j + 1), c);
    for (int i = 0; i + 1 < n_lat - 1; ++i) {
        for (int j = 0; j < n_lon; ++j) {
            mb->AddTriangle(ring(i, j), ring(i + 1, j), ring(i + 1, j + 1), c);
            mb->AddTriangle(ring(i, j), ring(i + 1, j + 1), ring(i, j + 1), c);
        }
    }
    for (int j = 0; j < n_lon; ++j) {
        mb->AddTriangle(south, ring(n_lat - 2, j + 1), ring(n_lat - 2, j), c);
    }
    return SphereError(r, n_lat);
}

// Prism inscribed in the cylinder: the side quads are planar and exact along the axis, the
// worst point lies mid-segment at r (1 - cos(pi / n)) from the surface; caps are exact planes.
double TessellateCylinder(const SynthPrimitive& prim, double max_err, MeshBuilder* mb) {
    const double r = prim.size_m.x(), hz = prim.size_m.z();
    int n = 8;
    while (r * (1.0 - std::cos(kPi / n)) > max_err && n < 65536) ++n;
    std::vector<int> top(n), bottom(n);
    for (int j = 0; j < n; ++j) {
        const double ph = 2.0 * kPi * j / n;
        top[j] = mb->AddVertex({r * std::cos(ph), r * std::sin(ph), hz});
        bottom[j] = mb->AddVertex({r * std::cos(ph), r * std::sin(ph), -hz});
    }
    const int top_c = mb->AddVertex({0, 0, hz}), bottom_c = mb->AddVertex({0, 0, -hz});
    for (int j = 0; j < n; ++j) {
        const int k = (j + 1) % n;
        // Reference point inside: on the axis at the quad's height (the side is vertical).
        mb->AddTriangle(bottom[j], bottom[k], top[k], Eigen::Vector3d::Zero());
        mb->AddTriangle(bottom[j], top[k], top[j], Eigen::Vector3d::Zero());
        mb->AddTriangle(top_c, top[j], top[k], Eigen::Vector3d(0, 0, hz - 1.0));
        mb->AddTriangle(bottom_c, bottom[k], bottom[j], Eigen::Vector3d(0, 0, -hz + 1.0));
    }
    return r * (1.0 - std::cos(kPi / n));
}

}  // namespace

// ----------------------------------------------------------------------------------------------
// Options.

float SensorModelOptions::GrazingDropoutProbability(float theta_deg) const {
    if (grazing_ramp_deg <= 0.f) return theta_deg >= grazing_angle_deg ? 1.f : 0.f;
    const float start = grazing_angle_deg - grazing_ramp_deg;
    return std::clamp((theta_deg - start) / grazing_ramp_deg, 0.f, 1.f);
}

void SensorModelOptions::Validate() const {
    VANTAGE_CHECK_ARG(std::isfinite(min_depth_m) && min_depth_m > 0.f,
                      "SensorModelOptions::min_depth_m = " << min_depth_m);
    VANTAGE_CHECK_ARG(std::isfinite(max_depth_m) && max_depth_m > min_depth_m,
                      "SensorModelOptions::max_depth_m = " << max_depth_m << " (min_depth_m = "
                                                           << min_depth_m << ")");
    VANTAGE_CHECK_ARG(std::isfinite(noise_sigma0_m) && noise_sigma0_m >= 0.f,
                      "SensorModelOptions::noise_sigma0_m = " << noise_sigma0_m);
    VANTAGE_CHECK_ARG(std::isfinite(noise_sigma2) && noise_sigma2 >= 0.f,
                      "SensorModelOptions::noise_sigma2 = " << noise_sigma2);
    VANTAGE_CHECK_ARG(std::isfinite(noise_z0_m), "SensorModelOptions::noise_z0_m = " << noise_z0_m);
    VANTAGE_CHECK_ARG(std::isfinite(disparity_step_px) && disparity_step_px >= 0.f,
                      "SensorModelOptions::disparity_step_px = " << disparity_step_px);
    VANTAGE_CHECK_ARG(std::isfinite(baseline_m) && baseline_m > 0.f,
                      "SensorModelOptions::baseline_m = " << baseline_m);
    VANTAGE_CHECK_ARG(std::isfinite(quantization_focal_px) && quantization_focal_px >= 0.f,
                      "SensorModelOptions::quantization_focal_px = " << quantization_focal_px);
    VANTAGE_CHECK_ARG(
        std::isfinite(grazing_angle_deg) && grazing_angle_deg > 0.f && grazing_angle_deg <= 90.f,
        "SensorModelOptions::grazing_angle_deg = " << grazing_angle_deg);
    VANTAGE_CHECK_ARG(std::isfinite(grazing_ramp_deg) && grazing_ramp_deg >= 0.f &&
                          grazing_ramp_deg <= grazing_angle_deg,
                      "SensorModelOptions::grazing_ramp_deg = " << grazing_ramp_deg);
    VANTAGE_CHECK_ARG(
        std::isfinite(edge_dropout_prob) && edge_dropout_prob >= 0.f && edge_dropout_prob <= 1.f,
        "SensorModelOptions::edge_dropout_prob = " << edge_dropout_prob);
    VANTAGE_CHECK_ARG(std::isfinite(edge_jump_m) && edge_jump_m > 0.f,
                      "SensorModelOptions::edge_jump_m = " << edge_jump_m);
}

void SynthPrimitive::Validate() const {
    ValidatePose(world_from_local, "SynthPrimitive::world_from_local", 1e-9);
    if (world_from_local_after) {
        ValidatePose(*world_from_local_after, "SynthPrimitive::world_from_local_after", 1e-9);
    } else {
        VANTAGE_CHECK_ARG(moved_at_ns == 0, "SynthPrimitive::moved_at_ns = "
                                                << moved_at_ns
                                                << " but world_from_local_after is unset (a "
                                                   "static primitive keeps moved_at_ns = 0)");
    }
    VANTAGE_CHECK_ARG(size_m.allFinite(), "SynthPrimitive::size_m is not finite");
    switch (shape) {
        case SynthShape::kBox:
            VANTAGE_CHECK_ARG(size_m.minCoeff() > 0.0,
                              "SynthPrimitive box half extents = " << size_m.transpose());
            break;
        case SynthShape::kSphere:
            VANTAGE_CHECK_ARG(size_m.x() > 0.0, "SynthPrimitive sphere radius = " << size_m.x());
            break;
        case SynthShape::kCylinder:
            VANTAGE_CHECK_ARG(size_m.x() > 0.0 && size_m.z() > 0.0,
                              "SynthPrimitive cylinder radius, half length = " << size_m.x() << ", "
                                                                               << size_m.z());
            break;
        case SynthShape::kRectangle:
            VANTAGE_CHECK_ARG(
                size_m.x() > 0.0 && size_m.y() > 0.0,
                "SynthPrimitive rectangle half extents = " << size_m.x() << ", " << size_m.y());
            break;
        default:
            VANTAGE_CHECK_ARG(false, "SynthPrimitive::shape = " << static_cast<int>(shape));
    }
    VANTAGE_CHECK_ARG(IsUnitRgb(material.base_rgb),
                      "SynthMaterial::base_rgb = " << material.base_rgb.transpose());
    VANTAGE_CHECK_ARG(IsUnitRgb(material.alt_rgb),
                      "SynthMaterial::alt_rgb = " << material.alt_rgb.transpose());
    VANTAGE_CHECK_ARG(std::isfinite(material.period_m) && material.period_m > 0.0,
                      "SynthMaterial::period_m = " << material.period_m);
    const int pattern = static_cast<int>(material.pattern);
    VANTAGE_CHECK_ARG(pattern >= 0 && pattern <= static_cast<int>(SynthPattern::kValueNoise),
                      "SynthMaterial::pattern = " << pattern);
}

void SynthCameraPath::Validate() const {
    VANTAGE_CHECK_ARG(orbit_center_w.allFinite(), "SynthCameraPath::orbit_center_w is not finite");
    VANTAGE_CHECK_ARG(target_w.allFinite(), "SynthCameraPath::target_w is not finite");
    VANTAGE_CHECK_ARG(std::isfinite(orbit_radius_m) && orbit_radius_m > 0.0,
                      "SynthCameraPath::orbit_radius_m = " << orbit_radius_m);
    VANTAGE_CHECK_ARG(std::isfinite(radius_amplitude_m) && radius_amplitude_m >= 0.0 &&
                          radius_amplitude_m < orbit_radius_m,
                      "SynthCameraPath::radius_amplitude_m = " << radius_amplitude_m);
    VANTAGE_CHECK_ARG(std::isfinite(height_m), "SynthCameraPath::height_m = " << height_m);
    VANTAGE_CHECK_ARG(std::isfinite(height_amplitude_m) && height_amplitude_m >= 0.0,
                      "SynthCameraPath::height_amplitude_m = " << height_amplitude_m);
    VANTAGE_CHECK_ARG(std::isfinite(angular_speed_rad_s),
                      "SynthCameraPath::angular_speed_rad_s = " << angular_speed_rad_s);
    VANTAGE_CHECK_ARG(std::isfinite(target_amplitude_m) && target_amplitude_m >= 0.0,
                      "SynthCameraPath::target_amplitude_m = " << target_amplitude_m);
    VANTAGE_CHECK_ARG(std::isfinite(roll_amplitude_rad) && roll_amplitude_rad >= 0.0,
                      "SynthCameraPath::roll_amplitude_rad = " << roll_amplitude_rad);
    VANTAGE_CHECK_ARG(std::isfinite(shake_translation_m) && shake_translation_m >= 0.0,
                      "SynthCameraPath::shake_translation_m = " << shake_translation_m);
    VANTAGE_CHECK_ARG(std::isfinite(shake_rotation_rad) && shake_rotation_rad >= 0.0,
                      "SynthCameraPath::shake_rotation_rad = " << shake_rotation_rad);
    // The look direction must never become vertical (the up vector would be undefined): the
    // horizontal camera-target distance is at least this margin.
    const Eigen::Vector2d target_offset(target_w.x() - orbit_center_w.x(),
                                        target_w.z() - orbit_center_w.z());
    const double margin = orbit_radius_m - radius_amplitude_m -
                          std::sqrt(2.0) * target_amplitude_m - target_offset.norm();
    VANTAGE_CHECK_ARG(margin > 1e-3,
                      "SynthCameraPath: the camera can get above the target "
                      "(horizontal margin "
                          << margin << " m)");
}

void SynthSceneDescription::Validate() const {
    VANTAGE_CHECK_ARG(!objects.empty() && objects.size() <= 256,
                      "SynthSceneDescription::objects.size() = " << objects.size());
    for (std::size_t i = 0; i < primitives.size(); ++i) {
        try {
            primitives[i].Validate();
        } catch (const InvalidArgument& e) {
            throw InvalidArgument("SynthSceneDescription::primitives[" + std::to_string(i) +
                                  "]: " + e.what());
        }
        const int id = primitives[i].object_id;
        VANTAGE_CHECK_ARG(id >= 1 && id < static_cast<int>(objects.size()),
                          "SynthSceneDescription::primitives["
                              << i << "].object_id = " << id
                              << " (objects.size() = " << objects.size() << ")");
    }
    VANTAGE_CHECK_ARG(light_w.allFinite(), "SynthSceneDescription::light_w is not finite");
    VANTAGE_CHECK_ARG(std::isfinite(ambient) && ambient >= 0.0 && ambient <= 1.0,
                      "SynthSceneDescription::ambient = " << ambient);
    path.Validate();
}

// ----------------------------------------------------------------------------------------------
// Scene.

SyntheticScene::SyntheticScene(SynthSceneDescription description, std::uint64_t seed)
    : description_(std::move(description)), seed_(seed) {
    description_.Validate();
    auto uniform = [seed](std::uint64_t k) {
        return internal::UniformFromHash(internal::Hash(seed, kDomainPath, k));
    };
    constexpr double kTwoPi = 2.0 * kPi;
    phases_.orbit = kTwoPi * uniform(0);
    phases_.radius = kTwoPi * uniform(1);
    phases_.height = kTwoPi * uniform(2);
    phases_.roll = kTwoPi * uniform(3);
    for (int i = 0; i < 3; ++i) phases_.target[i] = kTwoPi * uniform(4 + i);
    for (int axis = 0; axis < 6; ++axis) {
        for (int term = 0; term < 3; ++term) {
            const std::uint64_t k = 16 + 2 * (3 * axis + term);
            phases_.shake_hz[axis][term] = 1.5 + 5.5 * uniform(k);
            phases_.shake_phase[axis][term] = kTwoPi * uniform(k + 1);
        }
    }
}

SyntheticScene SyntheticScene::CreateDefault(std::uint64_t seed) {
    return SyntheticScene(DefaultDescription(), seed);
}

SynthSceneDescription SyntheticScene::DefaultDescription() {
    using O = SynthDefaultObject;
    using V = Eigen::Vector3d;
    SynthSceneDescription d;
    d.objects.resize(static_cast<std::size_t>(O::kCount));
    auto name = [&d](O id, const char* n, bool ir = false) {
        d.objects[static_cast<std::size_t>(id)] = SynthObject{n, ir};
    };
    name(O::kNone, "none");
    name(O::kFloor, "floor");
    name(O::kCeiling, "ceiling");
    name(O::kWallXMin, "wall_x_min");
    name(O::kWallXMax, "wall_x_max");
    name(O::kWallZMin, "wall_z_min");
    name(O::kWallZMax, "wall_z_max");
    name(O::kTable, "table");
    name(O::kCrate, "crate");
    name(O::kTableSphere, "table_sphere");
    name(O::kFloorSphere, "floor_sphere");
    name(O::kCan, "can");
    name(O::kPanel, "panel");
    name(O::kPole, "pole");
    name(O::kRamp, "ramp");
    name(O::kIrBox, "ir_box", /*ir=*/true);

    auto& p = d.primitives;
    const SynthShape kBox = SynthShape::kBox, kRect = SynthShape::kRectangle;
    // Room: 4.4 x 2.8 x 4.4 m, six rectangles with local +z pointing into the room. With the
    // default path about 95 % of the pixels lie within 0.5-4 m (the rest are far corners).
    constexpr double kHalf = 2.2, kHeight = 2.8;
    p.push_back(
        Primitive(kRect, MakePose(V(0, 0, 0), FrameFromAxes(V(1, 0, 0), V(0, 1, 0))),
                  V(kHalf, kHalf, 0), O::kFloor,
                  Material(V(0.62, 0.46, 0.30), V(0.40, 0.28, 0.17), SynthPattern::kChecker, 0.5)));
    p.push_back(Primitive(
        kRect, MakePose(V(0, kHeight, 0), FrameFromAxes(V(1, 0, 0), V(0, -1, 0))),
        V(kHalf, kHalf, 0), O::kCeiling,
        Material(V(0.92, 0.92, 0.88), V(0.74, 0.74, 0.70), SynthPattern::kValueNoise, 0.8)));
    p.push_back(
        Primitive(kRect, MakePose(V(-kHalf, kHeight / 2, 0), FrameFromAxes(V(0, 0, 1), V(1, 0, 0))),
                  V(kHalf, kHeight / 2, 0), O::kWallXMin,
                  Material(V(0.55, 0.66, 0.82), V(0.42, 0.52, 0.70), SynthPattern::kStripes, 0.3)));
    p.push_back(Primitive(
        kRect, MakePose(V(kHalf, kHeight / 2, 0), FrameFromAxes(V(0, 0, 1), V(-1, 0, 0))),
        V(kHalf, kHeight / 2, 0), O::kWallXMax,
        Material(V(0.62, 0.78, 0.55), V(0.38, 0.55, 0.33), SynthPattern::kValueNoise, 0.4)));
    p.push_back(
        Primitive(kRect, MakePose(V(0, kHeight / 2, -kHalf), FrameFromAxes(V(1, 0, 0), V(0, 0, 1))),
                  V(kHalf, kHeight / 2, 0), O::kWallZMin,
                  Material(V(0.92, 0.72, 0.56), V(0.76, 0.54, 0.40), SynthPattern::kChecker, 0.4)));
    p.push_back(Primitive(
        kRect, MakePose(V(0, kHeight / 2, kHalf), FrameFromAxes(V(0, 1, 0), V(0, 0, -1))),
        V(kHeight / 2, kHalf, 0), O::kWallZMax,
        Material(V(0.72, 0.62, 0.82), V(0.54, 0.44, 0.66), SynthPattern::kStripes, 0.25)));
    // Table at the centre: top 1.2 x 0.05 x 0.8 m at 0.70-0.75 m, four 5 cm legs.
    const SynthMaterial wood =
        Material(V(0.46, 0.30, 0.18), V(0.64, 0.44, 0.26), SynthPattern::kValueNoise, 0.15);
    p.push_back(Primitive(kBox, MakePose(V(0, 0.725, 0), Eigen::Matrix3d::Identity()),
                          V(0.6, 0.025, 0.4), O::kTable, wood));
    for (double sx : {-1.0, 1.0}) {
        for (double sz : {-1.0, 1.0}) {
            p.push_back(Primitive(
                kBox, MakePose(V(0.55 * sx, 0.35, 0.35 * sz), Eigen::Matrix3d::Identity()),
                V(0.025, 0.35, 0.025), O::kTable, wood));
        }
    }
    // Crate on the floor, yawed by 25 deg.
    p.push_back(Primitive(
        kBox, MakePose(V(-0.95, 0.25, -0.55), Yaw(25)), V(0.2, 0.25, 0.18), O::kCrate,
        Material(V(0.92, 0.52, 0.16), V(0.72, 0.36, 0.10), SynthPattern::kStripes, 0.08)));
    // Spheres: one resting on the table, one on the floor.
    p.push_back(Primitive(
        SynthShape::kSphere, MakePose(V(0.25, 0.90, -0.10), Yaw(0)), V(0.15, 0.15, 0.15),
        O::kTableSphere,
        Material(V(0.86, 0.16, 0.16), V(0.96, 0.90, 0.90), SynthPattern::kChecker, 0.06)));
    p.push_back(Primitive(
        SynthShape::kSphere, MakePose(V(0.35, 0.25, 0.85), FrameFromAxes(V(1, 0, 0), V(0, 1, 0))),
        V(0.25, 0.25, 0.25), O::kFloorSphere,
        Material(V(0.16, 0.30, 0.86), V(0.36, 0.56, 0.96), SynthPattern::kStripes, 0.1)));
    // Capped cylinder (a can) lying on the table, axis yawed 20 deg from +x.
    const V can_axis(std::cos(20 * kDegToRad), 0, std::sin(20 * kDegToRad));
    p.push_back(Primitive(
        SynthShape::kCylinder, MakePose(V(-0.25, 0.83, 0.12), FrameFromAxes(V(0, 1, 0), can_axis)),
        V(0.08, 0.08, 0.15), O::kCan,
        Material(V(0.96, 0.86, 0.20), V(0.80, 0.58, 0.10), SynthPattern::kStripes, 0.03)));
    // Thin objects: a 1 cm upright panel and a 2 cm pole standing on the floor.
    p.push_back(
        Primitive(kBox, MakePose(V(0.05, 0.45, -0.85), Yaw(10)), V(0.3, 0.45, 0.005), O::kPanel,
                  Material(V(0.10, 0.60, 0.60), V(0.05, 0.40, 0.45), SynthPattern::kChecker, 0.1)));
    p.push_back(Primitive(
        SynthShape::kCylinder, MakePose(V(0.75, 0.95, -0.5), FrameFromAxes(V(1, 0, 0), V(0, 1, 0))),
        V(0.01, 0.01, 0.95), O::kPole,
        Material(V(0.82, 0.22, 0.72), V(0.82, 0.22, 0.72), SynthPattern::kPlain, 0.1)));
    // Slanted finite rectangle: 0.7 m along the slope (35 deg), 0.5 m across, lower edge on
    // the floor.
    const double slope = 35 * kDegToRad;
    p.push_back(Primitive(
        kRect,
        MakePose(V(-0.75, 0.35 * std::sin(slope), 0.75),
                 FrameFromAxes(V(std::cos(slope), std::sin(slope), 0),
                               V(-std::sin(slope), std::cos(slope), 0))),
        V(0.35, 0.25, 0), O::kRamp,
        Material(V(0.52, 0.80, 0.30), V(0.30, 0.60, 0.20), SynthPattern::kChecker, 0.12)));
    // IR-absorbing box (black fabric) on the table: no sensor depth on it.
    p.push_back(Primitive(
        kBox, MakePose(V(0.30, 0.85, 0.25), Yaw(-15)), V(0.12, 0.1, 0.08), O::kIrBox,
        Material(V(0.08, 0.08, 0.10), V(0.16, 0.16, 0.19), SynthPattern::kValueNoise, 0.05)));
    return d;
}

PinholeIntrinsics SyntheticScene::Intrinsics(int width, int height) {
    VANTAGE_CHECK_ARG(width > 0 && height > 0,
                      "SyntheticScene::Intrinsics size = " << width << "x" << height);
    constexpr double kHalfFovRad = 29.0 * kDegToRad;  // 58 deg horizontal (Kinect v1)
    PinholeIntrinsics k;
    k.fx = k.fy = static_cast<float>(width / (2.0 * std::tan(kHalfFovRad)));
    k.cx = static_cast<float>((width - 1) / 2.0);
    k.cy = static_cast<float>((height - 1) / 2.0);
    k.width = width;
    k.height = height;
    return k;
}

Pose SyntheticScene::CameraAt(Timestamp t) const {
    const SynthCameraPath& c = description_.path;
    const double tau = static_cast<double>(t - kSynthEpochNs) * 1e-9;
    const double a = phases_.orbit + c.angular_speed_rad_s * tau;
    const double r =
        c.orbit_radius_m + c.radius_amplitude_m * std::sin(0.31 * tau + phases_.radius);
    const double h = c.height_m + c.height_amplitude_m * std::sin(0.43 * tau + phases_.height);
    const Eigen::Vector3d position =
        c.orbit_center_w + Eigen::Vector3d(r * std::cos(a), h, r * std::sin(a));
    const Eigen::Vector3d target =
        c.target_w +
        c.target_amplitude_m * Eigen::Vector3d(std::sin(0.29 * tau + phases_.target[0]),
                                               0.5 * std::sin(0.53 * tau + phases_.target[1]),
                                               std::sin(0.23 * tau + phases_.target[2]));
    // Look-at with world +y up: camera z forward, x right, y down (x = y cross z).
    const Eigen::Vector3d forward = (target - position).normalized();
    const Eigen::Vector3d right = forward.cross(Eigen::Vector3d::UnitY()).normalized();
    const Eigen::Vector3d down = forward.cross(right);
    Eigen::Matrix3d look;
    look << right, down, forward;

    // High-frequency shake: three sines per axis, weights 0.6 / 0.3 / 0.1 (bounded by 1).
    constexpr double kWeights[3] = {0.6, 0.3, 0.1};
    double shake[6];
    for (int axis = 0; axis < 6; ++axis) {
        shake[axis] = 0.0;
        for (int term = 0; term < 3; ++term) {
            shake[axis] +=
                kWeights[term] * std::sin(2.0 * kPi * phases_.shake_hz[axis][term] * tau +
                                          phases_.shake_phase[axis][term]);
        }
    }
    const Eigen::Vector3d shake_t =
        c.shake_translation_m * Eigen::Vector3d(shake[0], shake[1], shake[2]);
    const Eigen::Vector3d shake_r =
        c.shake_rotation_rad * Eigen::Vector3d(shake[3], shake[4], shake[5]);
    const double roll = c.roll_amplitude_rad * std::sin(0.37 * tau + phases_.roll);
    Eigen::Matrix3d rot =
        look * Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    const double angle = shake_r.norm();
    if (angle > 0.0) rot = rot * Eigen::AngleAxisd(angle, shake_r / angle).toRotationMatrix();

    return MakePose(position + shake_t, rot);
}

std::vector<Pose> SyntheticScene::PosesAt(std::optional<Timestamp> t) const {
    std::vector<Pose> poses;
    poses.reserve(description_.primitives.size());
    for (const SynthPrimitive& p : description_.primitives) {
        poses.push_back(t ? p.WorldFromLocalAt(*t) : p.world_from_local);
    }
    return poses;
}

SynthRayHit SyntheticScene::CastRay(const Eigen::Vector3d& origin_w,
                                    const Eigen::Vector3d& dir_w,
                                    Timestamp t) const {
    return Cast(origin_w, dir_w, PosesAt(t));
}

SynthRayHit SyntheticScene::CastRay(const Eigen::Vector3d& origin_w,
                                    const Eigen::Vector3d& dir_w) const {
    return Cast(origin_w, dir_w, PosesAt(std::nullopt));
}

SynthRayHit SyntheticScene::Cast(const Eigen::Vector3d& origin_w,
                                 const Eigen::Vector3d& dir_w,
                                 const std::vector<Pose>& world_from_local) const {
    VANTAGE_CHECK_ARG(origin_w.allFinite() && dir_w.allFinite() && dir_w.squaredNorm() > 0.0,
                      "SyntheticScene::CastRay: bad ray origin "
                          << origin_w.transpose() << " direction " << dir_w.transpose());
    const Eigen::Vector3d d = dir_w.normalized();
    const RayCaster caster(description_, world_from_local, origin_w);
    const RayCaster::Hit hit = caster.Intersect(d);
    SynthRayHit out;
    if (hit.index < 0) return out;
    Eigen::Vector3d p_l, n_l;
    caster.Surface(hit, d, &p_l, &n_l);
    out.distance_m = hit.t;
    out.primitive_index = hit.index;
    out.object_id = description_.primitives[hit.index].object_id;
    out.normal_w = world_from_local[hit.index].linear() * n_l;
    if (out.normal_w.dot(d) > 0.0) out.normal_w = -out.normal_w;
    return out;
}

SynthRender SyntheticScene::RenderGroundTruth(const PinholeIntrinsics& K,
                                              const Pose& world_from_cam,
                                              Timestamp t) const {
    return Render(K, world_from_cam, PosesAt(t));
}

SynthRender SyntheticScene::RenderGroundTruth(const PinholeIntrinsics& K,
                                              const Pose& world_from_cam) const {
    return Render(K, world_from_cam, PosesAt(std::nullopt));
}

SynthRender SyntheticScene::Render(const PinholeIntrinsics& K,
                                   const Pose& world_from_cam,
                                   const std::vector<Pose>& world_from_local) const {
    K.Validate();
    ValidatePose(world_from_cam, "SyntheticScene::RenderGroundTruth world_from_cam", 1e-6);
    SynthRender out;
    out.depth_m.create(K.height, K.width);
    out.color.create(K.height, K.width);
    out.object_id.create(K.height, K.width);
    out.normal_in_cam.create(K.height, K.width);

    const Eigen::Matrix3d world_from_cam_r = world_from_cam.linear();
    RayCaster caster(description_, world_from_local, world_from_cam.translation());
    caster.CullToImage(K, world_from_cam_r);
    const Eigen::Matrix3d cam_from_world_r = world_from_cam_r.transpose();
    const double fx = K.fx, fy = K.fy, cx = K.cx, cy = K.cy;
    const auto& prims = description_.primitives;
    const double ambient = description_.ambient;

    // Per-object texture seeds, computed once.
    std::array<std::uint64_t, 256> texture_seed{}, grain_seed{};
    for (std::size_t id = 0; id < description_.objects.size(); ++id) {
        texture_seed[id] = internal::Hash(seed_, kDomainTexture, id);
        grain_seed[id] = internal::Hash(seed_, kDomainGrain, id);
    }

    tbb::parallel_for(
        tbb::blocked_range<int>(0, K.height), [&](const tbb::blocked_range<int>& rows) {
            for (int v = rows.begin(); v < rows.end(); ++v) {
                float* depth_row = out.depth_m.ptr<float>(v);
                cv::Vec3b* color_row = out.color.ptr<cv::Vec3b>(v);
                std::uint8_t* id_row = out.object_id.ptr<std::uint8_t>(v);
                cv::Vec3f* normal_row = out.normal_in_cam.ptr<cv::Vec3f>(v);
                const double y = (v - cy) / fy;
                for (int u = 0; u < K.width; ++u) {
                    // Ray with camera-frame direction (x, y, 1): its parameter t is the z-depth.
                    const Eigen::Vector3d d_w =
                        world_from_cam_r * Eigen::Vector3d((u - cx) / fx, y, 1.0);
                    const RayCaster::Hit hit = caster.Intersect(d_w, u, v);
                    if (hit.index < 0) {
                        depth_row[u] = 0.f;
                        color_row[u] = cv::Vec3b(0, 0, 0);
                        id_row[u] = 0;
                        normal_row[u] = cv::Vec3f(0.f, 0.f, 0.f);
                        continue;
                    }
                    const SynthPrimitive& prim = prims[hit.index];
                    Eigen::Vector3d p_l, n_l;
                    caster.Surface(hit, d_w, &p_l, &n_l);
                    Eigen::Vector3d n_w = world_from_local[hit.index].linear() * n_l;
                    if (n_w.dot(d_w) > 0.0) n_w = -n_w;  // face the camera (two-sided rectangles)
                    const Eigen::Vector3d p_w = world_from_cam.translation() + hit.t * d_w;
                    const Eigen::Vector3d albedo =
                        Albedo(prim.material, texture_seed[prim.object_id],
                               grain_seed[prim.object_id], SurfaceCoordinates(prim, p_l, n_l));
                    const double lambert =
                        std::max(0.0, n_w.dot((description_.light_w - p_w).normalized()));
                    const Eigen::Vector3d n_c = cam_from_world_r * n_w;
                    depth_row[u] = static_cast<float>(hit.t);
                    color_row[u] = ToBgr8(albedo * (ambient + (1.0 - ambient) * lambert));
                    id_row[u] = prim.object_id;
                    normal_row[u] =
                        cv::Vec3f(static_cast<float>(n_c.x()), static_cast<float>(n_c.y()),
                                  static_cast<float>(n_c.z()));
                }
            }
        });
    return out;
}

DepthImage SyntheticScene::ApplySensorModel(const SynthRender& gt,
                                            const PinholeIntrinsics& K,
                                            const SensorModelOptions& options,
                                            std::uint64_t frame_seed) const {
    options.Validate();
    K.Validate();
    const cv::Size size(K.width, K.height);
    VANTAGE_CHECK_ARG(
        gt.depth_m.size() == size && gt.object_id.size() == size && gt.normal_in_cam.size() == size,
        "SyntheticScene::ApplySensorModel: render sizes (depth "
            << gt.depth_m.cols << "x" << gt.depth_m.rows << ", id " << gt.object_id.cols << "x"
            << gt.object_id.rows << ", normal " << gt.normal_in_cam.cols << "x"
            << gt.normal_in_cam.rows << ") differ from K (" << K.width << "x" << K.height << ")");
    if (!options.enabled) return gt.depth_m.clone();

    std::array<bool, 256> ir_absorbing{};
    for (std::size_t id = 0; id < description_.objects.size(); ++id) {
        ir_absorbing[id] = description_.objects[id].ir_absorbing;
    }
    const std::uint64_t key = internal::Hash(seed_, kDomainSensor, frame_seed);
    const double fx = K.fx, fy = K.fy, cx = K.cx, cy = K.cy;
    const double focal_baseline =
        (options.quantization_focal_px > 0.f ? options.quantization_focal_px : fx) *
        static_cast<double>(options.baseline_m);
    const double step = options.disparity_step_px;
    const double min_z = options.min_depth_m, max_z = options.max_depth_m;
    const float jump = options.edge_jump_m;
    const double edge_prob = options.edge_dropout_prob;
    const int width = K.width, height = K.height;
    const double cos_ramp_start =
        std::cos((options.grazing_angle_deg - options.grazing_ramp_deg) * kDegToRad);

    DepthImage out(K.height, K.width);
    tbb::parallel_for(tbb::blocked_range<int>(0, height), [&](const tbb::blocked_range<int>& rows) {
        for (int v = rows.begin(); v < rows.end(); ++v) {
            const float* z_row = gt.depth_m.ptr<float>(v);
            const float* z_up = v > 0 ? gt.depth_m.ptr<float>(v - 1) : nullptr;
            const float* z_down = v + 1 < height ? gt.depth_m.ptr<float>(v + 1) : nullptr;
            const std::uint8_t* id_row = gt.object_id.ptr<std::uint8_t>(v);
            const cv::Vec3f* n_row = gt.normal_in_cam.ptr<cv::Vec3f>(v);
            float* out_row = out.ptr<float>(v);
            for (int u = 0; u < width; ++u) {
                out_row[u] = 0.f;
                const float z = z_row[u];
                if (!(z > 0.f) || ir_absorbing[id_row[u]]) continue;
                // Random numbers: hash of (frame key, pixel index, stream).
                const std::uint64_t pixel_key = internal::HashCombine(
                    key, static_cast<std::uint64_t>(v) * static_cast<std::uint64_t>(width) + u);
                auto hash = [pixel_key](std::uint64_t stream) {
                    return internal::HashCombine(pixel_key, stream);
                };
                // Rule 3: incidence angle between the normal and the ray back to the camera
                // (acos only where the dropout probability can be non-zero).
                const double rx = (u - cx) / fx, ry = (v - cy) / fy;
                const cv::Vec3f& n = n_row[u];
                const double cos_theta =
                    std::abs(n[0] * rx + n[1] * ry + n[2]) / std::sqrt(rx * rx + ry * ry + 1.0);
                if (cos_theta <= cos_ramp_start) {
                    const double theta_deg = std::acos(std::min(1.0, cos_theta)) * kRadToDeg;
                    const float p_graze =
                        options.GrazingDropoutProbability(static_cast<float>(theta_deg));
                    if (p_graze > 0.f &&
                        internal::UniformFromHash(hash(kStreamGrazing)) < p_graze) {
                        continue;
                    }
                }
                // Rule 4: depth edge (a 4-neighbour missing or jumping by more than edge_jump_m).
                auto jumps = [&](float zn) { return !(zn > 0.f) || std::abs(zn - z) > jump; };
                const bool edge =
                    (u > 0 && jumps(z_row[u - 1])) || (u + 1 < width && jumps(z_row[u + 1])) ||
                    (z_up != nullptr && jumps(z_up[u])) || (z_down != nullptr && jumps(z_down[u]));
                if (edge && internal::UniformFromHash(hash(kStreamEdge)) < edge_prob) continue;
                // Rule 5: axial noise (Nguyen et al. 2012).
                const double n01 =
                    internal::NormalFromHashes(hash(kStreamNoise1), hash(kStreamNoise2));
                double zm = z + static_cast<double>(options.NoiseSigma(z)) * n01;
                // Rule 6: quantization in disparity (z = f b / d).
                if (step > 0.0) {
                    if (!(zm > 0.0)) continue;
                    const double d_q = std::round(focal_baseline / zm / step) * step;
                    if (!(d_q > 0.0)) continue;
                    zm = focal_baseline / d_q;
                }
                // Rule 7: measurable range.
                if (zm < min_z || zm > max_z) continue;
                out_row[u] = static_cast<float>(zm);
            }
        }
    });
    return out;
}

SynthMesh SyntheticScene::GroundTruthMesh(double max_chord_error_m) const {
    VANTAGE_CHECK_ARG(std::isfinite(max_chord_error_m) && max_chord_error_m > 0.0,
                      "SyntheticScene::GroundTruthMesh max_chord_error_m = " << max_chord_error_m);
    SynthMesh mesh;
    MeshBuilder mb(&mesh);
    for (const SynthPrimitive& prim : description_.primitives) {
        mb.Begin(prim, prim.FinalWorldFromLocal());
        switch (prim.shape) {
            case SynthShape::kBox:
                TessellateBox(prim, &mb);
                break;
            case SynthShape::kRectangle:
                TessellateRectangle(prim, &mb);
                break;
            case SynthShape::kSphere:
                mesh.max_chord_error_m = std::max(mesh.max_chord_error_m,
                                                  TessellateSphere(prim, max_chord_error_m, &mb));
                break;
            case SynthShape::kCylinder:
                mesh.max_chord_error_m = std::max(mesh.max_chord_error_m,
                                                  TessellateCylinder(prim, max_chord_error_m, &mb));
                break;
        }
    }
    return mesh;
}

}  // namespace vantage
