#include "datasets/synthetic.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include "datasets/image_io.h"
#include "datasets/internal/synth_random.h"
#include "tests/support/temp_dir.h"

namespace vantage {
namespace {

constexpr double kPi = 3.14159265358979323846;
using Obj = SynthDefaultObject;

std::uint8_t Id(Obj o) { return static_cast<std::uint8_t>(o); }

// world_from_cam of a camera at eye looking at target; camera x right, y down, z forward, with
// `up` (world) pointing up in the image.
Pose LookAt(const Eigen::Vector3d& eye,
            const Eigen::Vector3d& target,
            const Eigen::Vector3d& up = Eigen::Vector3d::UnitY()) {
    const Eigen::Vector3d z = (target - eye).normalized();
    const Eigen::Vector3d x = z.cross(up).normalized();
    const Eigen::Vector3d y = z.cross(x);
    Pose p = Pose::Identity();
    p.linear() << x, y, z;
    p.translation() = eye;
    return p;
}

// Camera-frame direction of the ray through pixel centre (u, v), with z = 1.
Eigen::Vector3d PixelRay(const PinholeIntrinsics& K, int u, int v) {
    return {(u - static_cast<double>(K.cx)) / K.fx, (v - static_cast<double>(K.cy)) / K.fy, 1.0};
}

// The full-resolution (640 x 480) camera cropped to w x h around the principal point: the
// sensor model's disparity quantization depends on fx, so tests of it use the real focal length.
PinholeIntrinsics CroppedKinect(int w, int h) {
    PinholeIntrinsics k = SyntheticScene::Intrinsics(640, 480);
    k.width = w;
    k.height = h;
    k.cx = (w - 1) / 2.0f;
    k.cy = (h - 1) / 2.0f;
    return k;
}

// Sensor options with every effect switched off; tests switch on the one they measure.
SensorModelOptions QuietSensor() {
    SensorModelOptions s;
    s.min_depth_m = 0.1f;
    s.max_depth_m = 1000.f;
    s.noise_sigma0_m = 0.f;
    s.noise_sigma2 = 0.f;
    s.disparity_step_px = 0.f;
    s.grazing_angle_deg = 90.f;
    s.grazing_ramp_deg = 0.f;
    s.edge_dropout_prob = 0.f;
    return s;
}

// A scene of rectangles facing the identity camera (world = camera frame here).
SynthPrimitive Rect(const Eigen::Vector3d& centre,
                    const Eigen::Matrix3d& r,
                    double hx,
                    double hy,
                    std::uint8_t id) {
    SynthPrimitive p;
    p.shape = SynthShape::kRectangle;
    p.world_from_local = Pose::Identity();
    p.world_from_local.linear() = r;
    p.world_from_local.translation() = centre;
    p.size_m = Eigen::Vector3d(hx, hy, 0.0);
    p.object_id = id;
    p.material.pattern = SynthPattern::kChecker;
    return p;
}

SynthSceneDescription EmptyDescription(int num_objects) {
    SynthSceneDescription d;
    d.objects.resize(num_objects);
    d.objects[0].name = "none";
    for (int i = 1; i < num_objects; ++i) d.objects[i].name = "object" + std::to_string(i);
    return d;
}

// Single fronto-parallel wall at depth z in front of the identity camera.
SyntheticScene WallScene(double z, std::uint64_t seed = 3) {
    SynthSceneDescription d = EmptyDescription(2);
    d.primitives.push_back(Rect({0, 0, z}, Eigen::Matrix3d::Identity(), 100, 100, 1));
    return SyntheticScene(d, seed);
}

double Mean(const std::vector<double>& v) {
    double s = 0;
    for (double x : v) s += x;
    return s / v.size();
}
double StdDev(const std::vector<double>& v) {
    const double m = Mean(v);
    double s = 0;
    for (double x : v) s += (x - m) * (x - m);
    return std::sqrt(s / (v.size() - 1));
}

bool SameMat(const cv::Mat& a, const cv::Mat& b) {
    if (a.size() != b.size() || a.type() != b.type()) return false;
    for (int r = 0; r < a.rows; ++r) {
        if (std::memcmp(a.ptr(r), b.ptr(r), a.cols * a.elemSize()) != 0) return false;
    }
    return true;
}

std::vector<std::string> ReadLines(const std::string& path) {
    std::ifstream in(path);
    std::vector<std::string> lines;
    for (std::string line; std::getline(in, line);) lines.push_back(line);
    return lines;
}

std::vector<std::string> DataLines(const std::string& path) {
    std::vector<std::string> out;
    for (const std::string& l : ReadLines(path)) {
        if (!l.empty() && l[0] != '#') out.push_back(l);
    }
    return out;
}

// ------------------------------------------------------------------------------------------
// Intrinsics, path, ray caster.

TEST(SyntheticScene, IntrinsicsAreKinectLike) {
    const PinholeIntrinsics K = SyntheticScene::Intrinsics(640, 480);
    EXPECT_NEAR(2.0 * std::atan(320.0 / K.fx) * 180.0 / kPi, 58.0, 1e-4);
    EXPECT_FLOAT_EQ(K.fx, K.fy);
    EXPECT_NEAR(K.fx, 577.29, 0.01);
    EXPECT_FLOAT_EQ(K.cx, 319.5f);
    EXPECT_FLOAT_EQ(K.cy, 239.5f);
    EXPECT_EQ(K.width, 640);
    EXPECT_EQ(K.height, 480);
    EXPECT_THROW(SyntheticScene::Intrinsics(0, 10), InvalidArgument);
}

TEST(SyntheticScene, CameraPathIsSmoothRigidAndInsideTheRoom) {
    const SyntheticScene scene = SyntheticScene::CreateDefault(5);
    Pose prev = scene.CameraAt(kSynthEpochNs);
    for (int i = 1; i <= 2400; ++i) {  // 60 s at 25 ms
        const Timestamp t = kSynthEpochNs + i * 25'000'000LL;
        const Pose p = scene.CameraAt(t);
        ASSERT_NO_THROW(ValidatePose(p, "CameraAt", 1e-12));
        const Eigen::Vector3d c = p.translation();
        EXPECT_LT(c.cwiseAbs().x(), 2.0);
        EXPECT_LT(c.cwiseAbs().z(), 2.0);
        EXPECT_GT(c.y(), 1.0);
        EXPECT_LT(c.y(), 2.0);
        // Continuity: at most ~2 cm and ~2 deg per 25 ms.
        EXPECT_LT((c - prev.translation()).norm(), 0.02);
        EXPECT_LT(Eigen::AngleAxisd(prev.linear().transpose() * p.linear()).angle(), 0.035);
        // The camera is never inside an object: rays in all 6 axis directions leave it freely.
        for (int a = 0; a < 3; ++a) {
            for (double s : {-1.0, 1.0}) {
                EXPECT_GT(scene.RayDistance(c, s * Eigen::Vector3d::Unit(a)), 0.3);
            }
        }
        prev = p;
    }
}

TEST(SyntheticScene, DefaultViewsSeeMostlyMeasurableDepths) {
    const SyntheticScene scene = SyntheticScene::CreateDefault(1);
    const PinholeIntrinsics K = SyntheticScene::Intrinsics(64, 48);
    std::size_t in_range = 0, total = 0, misses = 0;
    for (int i = 0; i < 20; ++i) {
        const Timestamp t = kSynthEpochNs + i * 1'500'000'000LL;
        const SynthRender r = scene.RenderGroundTruth(K, scene.CameraAt(t));
        for (int v = 0; v < K.height; ++v) {
            for (int u = 0; u < K.width; ++u) {
                const float z = r.depth_m(v, u);
                misses += z == 0.f;
                in_range += z >= 0.5f && z <= 4.0f;
                ++total;
            }
        }
    }
    EXPECT_EQ(misses, 0u);  // closed room
    EXPECT_GT(static_cast<double>(in_range) / total, 0.9);
}

TEST(SyntheticScene, GroundTruthDepthEqualsRayOracle) {
    const SyntheticScene scene = SyntheticScene::CreateDefault(2);
    const PinholeIntrinsics K = SyntheticScene::Intrinsics(80, 60);
    int room_pixels = 0;
    for (int i = 0; i < 5; ++i) {
        const Pose pose = scene.CameraAt(kSynthEpochNs + i * 2'345'678'901LL);
        const SynthRender r = scene.RenderGroundTruth(K, pose);
        ASSERT_EQ(r.depth_m.rows, K.height);
        ASSERT_EQ(r.depth_m.cols, K.width);
        const int step = i == 0 ? 1 : 3;  // every pixel of the first view
        for (int v = 0; v < K.height; v += step) {
            for (int u = 0; u < K.width; u += step) {
                const Eigen::Vector3d d_c = PixelRay(K, u, v);
                const Eigen::Vector3d d_w = pose.linear() * d_c;
                const SynthRayHit hit = scene.CastRay(pose.translation(), d_w);
                ASSERT_TRUE(hit.hit());
                // Unit ray distance -> z-depth: the unit ray's camera z is 1 / |d_c|.
                const double z = hit.distance_m / d_c.norm();
                EXPECT_NEAR(r.depth_m(v, u), z, 1e-4) << "pixel " << u << "," << v;
                EXPECT_EQ(r.object_id(v, u), hit.object_id);
                // Room surfaces by hand: plane y = 0 / 2.8, x = +-2.2, z = +-2.2. With the
                // camera-frame direction (x, y, 1) the ray parameter is the z-depth.
                const Eigen::Vector3d o = pose.translation();
                double plane_z = -1;
                switch (static_cast<Obj>(r.object_id(v, u))) {
                    case Obj::kFloor:
                        plane_z = (0.0 - o.y()) / d_w.y();
                        break;
                    case Obj::kCeiling:
                        plane_z = (2.8 - o.y()) / d_w.y();
                        break;
                    case Obj::kWallXMin:
                        plane_z = (-2.2 - o.x()) / d_w.x();
                        break;
                    case Obj::kWallXMax:
                        plane_z = (2.2 - o.x()) / d_w.x();
                        break;
                    case Obj::kWallZMin:
                        plane_z = (-2.2 - o.z()) / d_w.z();
                        break;
                    case Obj::kWallZMax:
                        plane_z = (2.2 - o.z()) / d_w.z();
                        break;
                    default:
                        break;
                }
                if (plane_z >= 0) {
                    EXPECT_NEAR(r.depth_m(v, u), plane_z, 1e-5) << "pixel " << u << "," << v;
                    ++room_pixels;
                }
                // The oracle does not depend on the direction's length.
                EXPECT_NEAR(scene.RayDistance(pose.translation(), 3.0 * d_w), hit.distance_m,
                            1e-12);
                // Normals: unit, facing the camera, equal to the oracle's (rotated to camera).
                const cv::Vec3f n = r.normal_in_cam(v, u);
                const Eigen::Vector3d n_c(n[0], n[1], n[2]);
                EXPECT_NEAR(n_c.norm(), 1.0, 1e-5);
                EXPECT_LT(n_c.dot(d_c), 0.0);
                EXPECT_LT((pose.linear() * n_c - hit.normal_w).norm(), 1e-5);
            }
        }
    }
    EXPECT_GT(room_pixels, 2000);
}

TEST(SyntheticScene, HandComputedWallTableAndSphereDepths) {
    const SyntheticScene scene = SyntheticScene::CreateDefault(1);
    // Standing at z = 1 m looking at the wall z = +2.2 m: every pixel is at exactly 1.2 m.
    {
        const PinholeIntrinsics K = SyntheticScene::Intrinsics(64, 48);
        const Pose pose = LookAt({0, 1.5, 1.0}, {0, 1.5, 3.0});
        const SynthRender r = scene.RenderGroundTruth(K, pose);
        for (int v = 0; v < K.height; ++v) {
            for (int u = 0; u < K.width; ++u) {
                ASSERT_EQ(r.depth_m(v, u), static_cast<float>(2.2 - 1.0)) << u << "," << v;
                ASSERT_EQ(r.object_id(v, u), Id(Obj::kWallZMax));
                const cv::Vec3f n = r.normal_in_cam(v, u);
                ASSERT_NEAR(n[2], -1.f, 1e-6);  // fronto-parallel
            }
        }
    }
    // Odd image size: the centre pixel's ray is the optical axis.
    const PinholeIntrinsics K = SyntheticScene::Intrinsics(65, 49);
    ASSERT_EQ(K.cx, 32.f);
    ASSERT_EQ(K.cy, 24.f);
    auto centre = [&](const Pose& pose, float* depth, std::uint8_t* id) {
        const SynthRender r = scene.RenderGroundTruth(K, pose);
        *depth = r.depth_m(24, 32);
        *id = r.object_id(24, 32);
    };
    float z = 0;
    std::uint8_t id = 0;
    // Looking straight down on a free spot of the table top (y = 0.75).
    centre(LookAt({-0.4, 1.5, -0.25}, {-0.4, 0.0, -0.25}, Eigen::Vector3d::UnitX()), &z, &id);
    EXPECT_NEAR(z, 0.75, 1e-6);
    EXPECT_EQ(id, Id(Obj::kTable));
    // Straight down onto the table sphere (centre (0.25, 0.9, -0.1), r = 0.15).
    centre(LookAt({0.25, 1.7, -0.1}, {0.25, 0.9, -0.1}, Eigen::Vector3d::UnitX()), &z, &id);
    EXPECT_NEAR(z, 0.8 - 0.15, 1e-6);
    EXPECT_EQ(id, Id(Obj::kTableSphere));
    // Oblique view of the floor sphere centre (0.35, 0.25, 0.85), r = 0.25.
    const Eigen::Vector3d c(0.35, 0.25, 0.85), eye(1.3, 1.2, 1.6);
    centre(LookAt(eye, c), &z, &id);
    EXPECT_NEAR(z, (c - eye).norm() - 0.25, 1e-6);
    EXPECT_EQ(id, Id(Obj::kFloorSphere));
    // Down onto the can's axis (centre (-0.25, 0.83, 0.12), r = 0.08).
    centre(LookAt({-0.25, 1.5, 0.12}, {-0.25, 0.0, 0.12}, Eigen::Vector3d::UnitX()), &z, &id);
    EXPECT_NEAR(z, 1.5 - 0.83 - 0.08, 1e-6);
    EXPECT_EQ(id, Id(Obj::kCan));
    // The oracle on its own: along -y from above the table top, and a miss out of the room.
    EXPECT_NEAR(scene.RayDistance({-0.4, 1.5, -0.25}, {0, -2, 0}), 0.75, 1e-12);
    EXPECT_TRUE(std::isinf(scene.RayDistance({0, 1, 5}, {0, 0, 1})));
    EXPECT_EQ(scene.CastRay({0, 1, 5}, {0, 0, 1}).object_id, 0);
}

TEST(SyntheticScene, ColourMarksObjectsAndIsLit) {
    const SyntheticScene scene = SyntheticScene::CreateDefault(1);
    const PinholeIntrinsics K = SyntheticScene::Intrinsics(160, 120);
    const SynthRender r = scene.RenderGroundTruth(K, scene.CameraAt(kSynthEpochNs));
    // Mean colour per object: distinct objects have clearly distinct mean colours.
    std::vector<cv::Vec3d> sum(static_cast<int>(Obj::kCount));
    std::vector<int> count(static_cast<int>(Obj::kCount), 0);
    for (int v = 0; v < K.height; ++v) {
        for (int u = 0; u < K.width; ++u) {
            const int id = r.object_id(v, u);
            sum[id] += cv::Vec3d(r.color(v, u));
            ++count[id];
        }
    }
    int visible = 0;
    for (int a = 1; a < static_cast<int>(Obj::kCount); ++a) {
        if (count[a] < 20) continue;
        ++visible;
        for (int b = a + 1; b < static_cast<int>(Obj::kCount); ++b) {
            if (count[b] < 20) continue;
            EXPECT_GT(cv::norm(sum[a] / count[a] - sum[b] / count[b]), 8.0) << a << " vs " << b;
        }
    }
    EXPECT_GE(visible, 6);
}

// ------------------------------------------------------------------------------------------
// Mesh.

struct PlyMesh {
    std::vector<Eigen::Vector3d> vertices;
    std::vector<std::array<int, 3>> faces;
};

// Minimal reader for exactly the binary layout WriteGroundTruthMesh documents.
PlyMesh ReadPly(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    EXPECT_TRUE(in.good()) << path;
    std::string line;
    std::vector<std::string> header;
    while (std::getline(in, line) && line != "end_header") header.push_back(line);
    EXPECT_EQ(header.at(0), "ply");
    EXPECT_EQ(header.at(1), "format binary_little_endian 1.0");
    std::size_t nv = 0, nf = 0;
    std::vector<std::string> props;
    for (const std::string& h : header) {
        std::istringstream is(h);
        std::string a, b;
        is >> a >> b;
        if (a == "element" && b == "vertex") is >> nv;
        if (a == "element" && b == "face") is >> nf;
        if (a == "property") props.push_back(h);
    }
    const std::vector<std::string> expected = {"property float x",
                                               "property float y",
                                               "property float z",
                                               "property uchar red",
                                               "property uchar green",
                                               "property uchar blue",
                                               "property list uchar int vertex_indices"};
    EXPECT_EQ(props, expected);
    PlyMesh m;
    m.vertices.resize(nv);
    for (std::size_t i = 0; i < nv; ++i) {
        unsigned char rec[15];
        in.read(reinterpret_cast<char*>(rec), 15);
        for (int k = 0; k < 3; ++k) {
            std::uint32_t bits = rec[4 * k] | (rec[4 * k + 1] << 8) | (rec[4 * k + 2] << 16) |
                                 (static_cast<std::uint32_t>(rec[4 * k + 3]) << 24);
            float f;
            std::memcpy(&f, &bits, 4);
            m.vertices[i][k] = f;
        }
    }
    m.faces.resize(nf);
    for (std::size_t i = 0; i < nf; ++i) {
        unsigned char rec[13];
        in.read(reinterpret_cast<char*>(rec), 13);
        EXPECT_EQ(rec[0], 3);
        for (int k = 0; k < 3; ++k) {
            const unsigned char* b = rec + 1 + 4 * k;
            m.faces[i][k] = static_cast<int>(b[0] | (b[1] << 8) | (b[2] << 16) |
                                             (static_cast<std::uint32_t>(b[3]) << 24));
        }
    }
    EXPECT_TRUE(in.good());
    in.peek();
    EXPECT_TRUE(in.eof()) << "trailing bytes";
    return m;
}

// A triangle prepared for Moller-Trumbore (plain doubles: fast in unoptimised builds too).
struct Triangle {
    double a[3], e1[3], e2[3];
};

Triangle MakeTriangle(const Eigen::Vector3d& a,
                      const Eigen::Vector3d& b,
                      const Eigen::Vector3d& c) {
    Triangle t;
    for (int k = 0; k < 3; ++k) {
        t.a[k] = a[k];
        t.e1[k] = b[k] - a[k];
        t.e2[k] = c[k] - a[k];
    }
    return t;
}

// Moller-Trumbore, two-sided; returns t (units of |d|) or +inf.
double IntersectTriangle(const double o[3], const double d[3], const Triangle& tri) {
    auto cross = [](const double x[3], const double y[3], double out[3]) {
        out[0] = x[1] * y[2] - x[2] * y[1];
        out[1] = x[2] * y[0] - x[0] * y[2];
        out[2] = x[0] * y[1] - x[1] * y[0];
    };
    auto dot = [](const double x[3], const double y[3]) {
        return x[0] * y[0] + x[1] * y[1] + x[2] * y[2];
    };
    double p[3], q[3];
    cross(d, tri.e2, p);
    const double det = dot(tri.e1, p);
    if (std::abs(det) < 1e-18) return INFINITY;
    const double inv = 1.0 / det;
    const double s[3] = {o[0] - tri.a[0], o[1] - tri.a[1], o[2] - tri.a[2]};
    const double u = dot(s, p) * inv;
    if (u < -1e-9 || u > 1 + 1e-9) return INFINITY;
    cross(s, tri.e1, q);
    const double v = dot(d, q) * inv;
    if (v < -1e-9 || u + v > 1 + 1e-9) return INFINITY;
    const double t = dot(tri.e2, q) * inv;
    return t > 1e-9 ? t : INFINITY;
}

TEST(SyntheticScene, MeshMatchesGroundTruthDepth) {
    testing::TempDir dir;
    const SyntheticScene scene = SyntheticScene::CreateDefault(4);
    const double eps = SyntheticScene::kDefaultMeshChordErrorM;
    scene.WriteGroundTruthMesh(dir.file("mesh.ply"));
    const SynthMesh ref = scene.GroundTruthMesh();
    EXPECT_LE(ref.max_chord_error_m, eps);
    EXPECT_GT(ref.max_chord_error_m, 0.0);
    const PlyMesh mesh = ReadPly(dir.file("mesh.ply"));
    ASSERT_EQ(mesh.vertices.size(), ref.vertices_w.size());
    ASSERT_EQ(mesh.faces.size(), ref.faces.size());
    for (const auto& f : mesh.faces) {
        for (int k : f) ASSERT_TRUE(k >= 0 && k < static_cast<int>(mesh.vertices.size()));
    }
    const auto& prims = scene.description().primitives;
    std::vector<Triangle> tris;
    for (const auto& f : mesh.faces) {
        tris.push_back(MakeTriangle(mesh.vertices[f[0]], mesh.vertices[f[1]], mesh.vertices[f[2]]));
    }

    const PinholeIntrinsics K = SyntheticScene::Intrinsics(40, 30);
    int tested = 0;
    for (int i = 0; i < 4; ++i) {
        const Pose pose = scene.CameraAt(kSynthEpochNs + i * 4'000'000'000LL);
        const SynthRender r = scene.RenderGroundTruth(K, pose);
        const Eigen::Vector3d o = pose.translation();
        // Brute force, but skip triangles whose projection cannot contain the pixel: bin them
        // by the image rows of their projected bounding box (1 px margin); a triangle with a
        // vertex near or behind the camera plane goes into every row.
        std::vector<std::vector<int>> row_tris(K.height);
        std::vector<std::array<int, 2>> cols(tris.size());
        const Pose cam_from_world = pose.inverse();
        for (std::size_t k = 0; k < mesh.faces.size(); ++k) {
            double u0 = 1e9, u1 = -1e9, v0 = 1e9, v1 = -1e9;
            bool behind = false;
            for (int c = 0; c < 3; ++c) {
                const Eigen::Vector3d p = cam_from_world * mesh.vertices[mesh.faces[k][c]];
                if (p.z() < 1e-3) {
                    behind = true;
                    break;
                }
                const double pu = K.fx * p.x() / p.z() + K.cx, pv = K.fy * p.y() / p.z() + K.cy;
                u0 = std::min(u0, pu);
                u1 = std::max(u1, pu);
                v0 = std::min(v0, pv);
                v1 = std::max(v1, pv);
            }
            if (behind) {
                u0 = v0 = -1e9;
                u1 = v1 = 1e9;
            }
            cols[k] = {static_cast<int>(std::max(-1e9, std::floor(u0) - 1)),
                       static_cast<int>(std::min(1e9, std::ceil(u1) + 1))};
            const int r0 = static_cast<int>(std::max(0.0, std::floor(v0) - 1));
            const int r1 = static_cast<int>(std::min(K.height - 1.0, std::ceil(v1) + 1));
            for (int row = r0; row <= r1; ++row) row_tris[row].push_back(static_cast<int>(k));
        }
        for (int v = 0; v < K.height; ++v) {
            for (int u = 0; u < K.width; ++u) {
                const Eigen::Vector3d d_c = PixelRay(K, u, v);
                const cv::Vec3f n = r.normal_in_cam(v, u);
                const double cos_theta =
                    std::abs(Eigen::Vector3d(n[0], n[1], n[2]).dot(d_c.normalized()));
                // The mesh lies inside convex curved surfaces by <= eps, so along a ray at
                // incidence theta the hit moves by <= ~eps / cos(theta): test cos >= 0.5.
                if (cos_theta < 0.5) continue;
                const Eigen::Vector3d d_w = pose.linear() * d_c;
                const SynthRayHit hit = scene.CastRay(o, d_w);
                // Near a cylinder rim the inscribed prism leaves a sliver of width <= eps where
                // the ray can pass the mesh: skip hits within 3 eps of a rim.
                const SynthPrimitive& prim = prims[hit.primitive_index];
                if (prim.shape == SynthShape::kCylinder) {
                    const Eigen::Vector3d p_l =
                        prim.world_from_local.inverse() * (o + hit.distance_m * d_w.normalized());
                    const double radial = std::hypot(p_l.x(), p_l.y());
                    if (prim.size_m.x() - radial < 3 * eps &&
                        prim.size_m.z() - std::abs(p_l.z()) < 3 * eps) {
                        continue;
                    }
                }
                double best = INFINITY;
                const double od[3] = {o.x(), o.y(), o.z()}, dd[3] = {d_w.x(), d_w.y(), d_w.z()};
                for (const int k : row_tris[v]) {
                    if (u < cols[k][0] || u > cols[k][1]) continue;
                    best = std::min(best, IntersectTriangle(od, dd, tris[k]));
                }
                ASSERT_TRUE(std::isfinite(best)) << "mesh miss at " << u << "," << v;
                // t along d_c (z = 1) is the z-depth; float vertices add < 1e-6 m.
                EXPECT_NEAR(best, r.depth_m(v, u), 2.5 * eps + 1e-6)
                    << "pixel " << u << "," << v << " object " << int(r.object_id(v, u));
                ++tested;
            }
        }
    }
    EXPECT_GT(tested, 3000);
}

TEST(SyntheticScene, MeshTessellationHonoursTheChordError) {
    const SyntheticScene scene = SyntheticScene::CreateDefault(1);
    for (double eps : {4e-3, 1e-3}) {
        const SynthMesh mesh = scene.GroundTruthMesh(eps);
        EXPECT_LE(mesh.max_chord_error_m, eps);
        // Every vertex of a sphere lies on it; every face centroid lies within eps inside.
        const auto& prims = scene.description().primitives;
        for (const SynthPrimitive& p : prims) {
            if (p.shape != SynthShape::kSphere) continue;
            const Eigen::Vector3d c = p.world_from_local.translation();
            const double r = p.size_m.x();
            int on_sphere = 0;
            for (const auto& v : mesh.vertices_w) on_sphere += std::abs((v - c).norm() - r) < 1e-9;
            EXPECT_GT(on_sphere, 20);
            for (const auto& f : mesh.faces) {
                const Eigen::Vector3d g =
                    (mesh.vertices_w[f[0]] + mesh.vertices_w[f[1]] + mesh.vertices_w[f[2]]) / 3.0;
                const double dist = (g - c).norm();
                if (std::abs(dist - r) < 2 * eps) {
                    EXPECT_GE(dist, r - eps - 1e-12);
                }
            }
        }
    }
    EXPECT_THROW(scene.GroundTruthMesh(0.0), InvalidArgument);
}

// ------------------------------------------------------------------------------------------
// Sensor model.

TEST(SensorModel, NoiseStdMatchesSigmaOfDepth) {
    const PinholeIntrinsics K = CroppedKinect(160, 120);
    for (double z : {1.0, 2.0, 3.5}) {
        const SyntheticScene scene = WallScene(z);
        const SynthRender gt = scene.RenderGroundTruth(K, Pose::Identity());
        SensorModelOptions s = QuietSensor();
        s.noise_sigma0_m = 0.0012f;
        s.noise_sigma2 = 0.0019f;
        const DepthImage m = scene.ApplySensorModel(gt, K, s, 11);
        std::vector<double> err;
        for (int v = 0; v < K.height; ++v) {
            for (int u = 0; u < K.width; ++u) {
                ASSERT_GT(m(v, u), 0.f);
                err.push_back(m(v, u) - gt.depth_m(v, u));
            }
        }
        const double sigma = 0.0012 + 0.0019 * (z - 0.4) * (z - 0.4);
        EXPECT_NEAR(StdDev(err), sigma, 0.1 * sigma) << "z = " << z;
        EXPECT_NEAR(Mean(err), 0.0, 4.0 * sigma / std::sqrt(err.size())) << "z = " << z;
        EXPECT_FLOAT_EQ(s.NoiseSigma(static_cast<float>(z)), static_cast<float>(sigma));
    }
}

TEST(SensorModel, QuantizationStepIsTheNativeSensorsAtAnyImageSize) {
    // A 64x48 render quantizes like the 640-wide sensor it models, not like a 58 px camera.
    const double z = 2.0;
    const SyntheticScene scene = WallScene(z);
    SensorModelOptions s = QuietSensor();
    s.disparity_step_px = 0.125f;
    const PinholeIntrinsics small = SyntheticScene::Intrinsics(64, 48);
    const DepthImage m = scene.ApplySensorModel(scene.RenderGroundTruth(small, Pose::Identity()),
                                                small, s, 1);
    const double fb = 580.0 * static_cast<double>(s.baseline_m);
    const double step_z = z * z / fb * s.disparity_step_px;  // ~1.15 cm, not ~11 cm
    for (int v = 0; v < m.rows; ++v) {
        for (int u = 0; u < m.cols; ++u) {
            ASSERT_NEAR(m(v, u), z, 0.5 * step_z + 1e-6);
        }
    }
    s.quantization_focal_px = 0.f;  // the rendered camera's focal: a coarse lattice
    const DepthImage coarse = scene.ApplySensorModel(
            scene.RenderGroundTruth(small, Pose::Identity()), small, s, 1);
    const double k = small.fx * static_cast<double>(s.baseline_m) / coarse(10, 10) / 0.125;
    EXPECT_NEAR(k, std::round(k), 1e-3);
}

TEST(SensorModel, DisparityQuantizationLattice) {
    const PinholeIntrinsics K = CroppedKinect(160, 120);
    const double z = 2.0;
    const SyntheticScene scene = WallScene(z);
    const SynthRender gt = scene.RenderGroundTruth(K, Pose::Identity());
    SensorModelOptions s = QuietSensor();
    s.noise_sigma0_m = 0.0012f;
    s.noise_sigma2 = 0.0019f;
    s.disparity_step_px = 0.125f;
    const DepthImage m = scene.ApplySensorModel(gt, K, s, 5);
    const double fb = s.quantization_focal_px * static_cast<double>(s.baseline_m);
    const double step_z = z * z / fb * s.disparity_step_px;  // depth step at z, ~1.2 cm
    std::vector<double> err;
    for (int v = 0; v < K.height; ++v) {
        for (int u = 0; u < K.width; ++u) {
            ASSERT_GT(m(v, u), 0.f);
            const double k = fb / m(v, u) / s.disparity_step_px;  // an integer disparity level
            ASSERT_NEAR(k, std::round(k), 1e-3);
            err.push_back(m(v, u) - z);
        }
    }
    // Noise (sigma 3.6 mm) spread over a lattice of ~1.2 cm: the mean stays within half a step
    // and the spread is set by the lattice, not the noise alone.
    EXPECT_LT(std::abs(Mean(err)), 0.5 * step_z);
    EXPECT_GT(StdDev(err), 0.0036);
    EXPECT_LT(StdDev(err), step_z);
}

TEST(SensorModel, RangeLimitsGiveZero) {
    const PinholeIntrinsics K = CroppedKinect(64, 48);
    for (double z : {0.3, 0.45, 4.2, 6.0}) {
        const SyntheticScene scene = WallScene(z);
        const DepthImage m = scene.ApplySensorModel(scene.RenderGroundTruth(K, Pose::Identity()), K,
                                                    SensorModelOptions{}, 1);
        EXPECT_EQ(cv::countNonZero(m), 0) << "z = " << z;
    }
    // Default room: every measurement lies inside the range; far GT pixels are 0.
    const SyntheticScene scene = SyntheticScene::CreateDefault(1);
    const SensorModelOptions s;
    int far = 0;
    for (int i = 0; i < 6; ++i) {
        const Pose pose = scene.CameraAt(kSynthEpochNs + i * 3'000'000'000LL);
        const SynthRender gt = scene.RenderGroundTruth(CroppedKinect(160, 120), pose);
        const DepthImage m = scene.ApplySensorModel(gt, CroppedKinect(160, 120), s, i);
        for (int v = 0; v < m.rows; ++v) {
            for (int u = 0; u < m.cols; ++u) {
                if (m(v, u) != 0.f) {
                    ASSERT_GE(m(v, u), s.min_depth_m);
                    ASSERT_LE(m(v, u), s.max_depth_m);
                }
                if (gt.depth_m(v, u) > s.max_depth_m + 0.3f) {
                    ++far;
                    ASSERT_EQ(m(v, u), 0.f);
                }
            }
        }
    }
    SUCCEED() << far << " far pixels";
}

TEST(SensorModel, IrAbsorbingObjectHasNoDepth) {
    const SyntheticScene scene = SyntheticScene::CreateDefault(1);
    const PinholeIntrinsics K = CroppedKinect(160, 120);
    const Pose pose = LookAt({1.1, 1.45, 1.2}, {0.3, 0.85, 0.25});
    const SynthRender gt = scene.RenderGroundTruth(K, pose);
    SensorModelOptions s;
    s.edge_dropout_prob = 0.f;
    const DepthImage m = scene.ApplySensorModel(gt, K, s, 3);
    int on_box = 0, measured_elsewhere = 0;
    for (int v = 0; v < K.height; ++v) {
        for (int u = 0; u < K.width; ++u) {
            if (gt.object_id(v, u) == Id(Obj::kIrBox)) {
                ++on_box;
                EXPECT_EQ(m(v, u), 0.f);
            } else {
                measured_elsewhere += m(v, u) > 0.f;
            }
        }
    }
    EXPECT_GT(on_box, 1000);
    EXPECT_GT(measured_elsewhere, 3000);
    EXPECT_TRUE(scene.description().objects[Id(Obj::kIrBox)].ir_absorbing);
}

TEST(SensorModel, GrazingAngleDropout) {
    // A plane through (0, 0, 2) whose normal is turned 60 deg about y: the incidence angle
    // runs from ~31 deg to ~89 deg across the image.
    const double beta = 60.0 * kPi / 180.0;
    const Eigen::Vector3d normal(-std::sin(beta), 0, -std::cos(beta));  // towards the camera
    SynthSceneDescription d = EmptyDescription(2);
    const Eigen::Matrix3d r =
        Eigen::AngleAxisd(beta, Eigen::Vector3d::UnitY()).toRotationMatrix();  // z -> -normal
    d.primitives.push_back(Rect({0, 0, 2}, r, 1000, 1000, 1));
    const SyntheticScene scene(d, 9);
    const PinholeIntrinsics K = SyntheticScene::Intrinsics(160, 120);
    const SynthRender gt = scene.RenderGroundTruth(K, Pose::Identity());
    SensorModelOptions s = QuietSensor();
    s.grazing_angle_deg = 75.f;
    s.grazing_ramp_deg = 10.f;
    const DepthImage m = scene.ApplySensorModel(gt, K, s, 2);
    double ramp_expected = 0;
    int ramp_n = 0, ramp_dropped = 0, below = 0, beyond = 0;
    for (int v = 0; v < K.height; ++v) {
        for (int u = 0; u < K.width; ++u) {
            ASSERT_GT(gt.depth_m(v, u), 0.f);
            const double theta =
                std::acos(std::abs(normal.dot(PixelRay(K, u, v).normalized()))) * 180.0 / kPi;
            if (std::abs(theta - 65.0) < 0.01 || std::abs(theta - 75.0) < 0.01) continue;
            if (theta < 65.0) {
                ++below;
                EXPECT_EQ(m(v, u), gt.depth_m(v, u));
            } else if (theta > 75.0) {
                ++beyond;
                EXPECT_EQ(m(v, u), 0.f);
            } else {
                ++ramp_n;
                ramp_dropped += m(v, u) == 0.f;
                ramp_expected += (theta - 65.0) / 10.0;
            }
        }
    }
    ASSERT_GT(below, 2000);
    ASSERT_GT(beyond, 2000);
    ASSERT_GT(ramp_n, 2000);
    EXPECT_NEAR(static_cast<double>(ramp_dropped) / ramp_n, ramp_expected / ramp_n, 0.04);
    EXPECT_FLOAT_EQ(s.GrazingDropoutProbability(70.f), 0.5f);
    EXPECT_FLOAT_EQ(s.GrazingDropoutProbability(75.f), 1.f);
    EXPECT_FLOAT_EQ(s.GrazingDropoutProbability(64.f), 0.f);
    s.grazing_ramp_deg = 0.f;
    EXPECT_FLOAT_EQ(s.GrazingDropoutProbability(74.9f), 0.f);
    EXPECT_FLOAT_EQ(s.GrazingDropoutProbability(75.f), 1.f);
}

TEST(SensorModel, EdgeDropoutAtConfiguredProbability) {
    // Wall at 3 m, eight 10 cm strips at 1.5 m: sixteen vertical depth jumps.
    SynthSceneDescription d = EmptyDescription(3);
    d.primitives.push_back(Rect({0, 0, 3}, Eigen::Matrix3d::Identity(), 100, 100, 1));
    for (int i = 0; i < 8; ++i) {
        d.primitives.push_back(
            Rect({-0.75 + 0.2 * i, 0, 1.5}, Eigen::Matrix3d::Identity(), 0.05, 10, 2));
    }
    const SyntheticScene scene(d, 4);
    const PinholeIntrinsics K = SyntheticScene::Intrinsics(320, 120);
    const SynthRender gt = scene.RenderGroundTruth(K, Pose::Identity());
    for (float prob : {0.f, 0.3f, 0.5f, 1.f}) {
        SensorModelOptions s = QuietSensor();
        s.edge_dropout_prob = prob;
        s.edge_jump_m = 0.05f;
        const DepthImage m = scene.ApplySensorModel(gt, K, s, 8);
        int edges = 0, dropped = 0;
        for (int v = 0; v < K.height; ++v) {
            for (int u = 0; u < K.width; ++u) {
                const float z = gt.depth_m(v, u);
                auto jump = [&](int uu, int vv) {
                    if (uu < 0 || vv < 0 || uu >= K.width || vv >= K.height) return false;
                    return std::abs(gt.depth_m(vv, uu) - z) > 0.05f;
                };
                const bool edge =
                    jump(u - 1, v) || jump(u + 1, v) || jump(u, v - 1) || jump(u, v + 1);
                if (edge) {
                    ++edges;
                    dropped += m(v, u) == 0.f;
                    if (m(v, u) != 0.f) {
                        ASSERT_EQ(m(v, u), z);
                    }
                } else {
                    ASSERT_EQ(m(v, u), z) << "non-edge pixel " << u << "," << v;
                }
            }
        }
        ASSERT_EQ(edges, 16 * 2 * K.height);  // both sides of each jump
        EXPECT_NEAR(static_cast<double>(dropped) / edges, prob, 0.04) << "prob " << prob;
    }
}

TEST(SensorModel, DisabledGivesGroundTruthExactly) {
    const SyntheticScene scene = SyntheticScene::CreateDefault(1);
    const PinholeIntrinsics K = SyntheticScene::Intrinsics(80, 60);
    const SynthRender gt = scene.RenderGroundTruth(K, scene.CameraAt(kSynthEpochNs));
    SensorModelOptions s;
    s.enabled = false;
    const DepthImage m = scene.ApplySensorModel(gt, K, s, 1);
    EXPECT_TRUE(SameMat(m, gt.depth_m));
    EXPECT_NE(m.data, gt.depth_m.data);  // a copy, not a view
}

// ------------------------------------------------------------------------------------------
// Determinism.

TEST(SyntheticScene, DeterministicFromSeeds) {
    const PinholeIntrinsics K = SyntheticScene::Intrinsics(64, 48);
    const SensorModelOptions s;
    const Timestamp t = kSynthEpochNs + 1'234'567'890LL;
    const SyntheticScene a = SyntheticScene::CreateDefault(7), b = SyntheticScene::CreateDefault(7);
    const SyntheticScene c = SyntheticScene::CreateDefault(8);
    EXPECT_TRUE(a.CameraAt(t).isApprox(b.CameraAt(t), 0.0));
    EXPECT_FALSE(a.CameraAt(t).isApprox(c.CameraAt(t), 1e-6));
    const SynthRender ra = a.RenderGroundTruth(K, a.CameraAt(t));
    const SynthRender rb = b.RenderGroundTruth(K, a.CameraAt(t));
    EXPECT_TRUE(SameMat(ra.depth_m, rb.depth_m));
    EXPECT_TRUE(SameMat(ra.color, rb.color));
    EXPECT_TRUE(SameMat(ra.object_id, rb.object_id));
    EXPECT_TRUE(SameMat(ra.normal_in_cam, rb.normal_in_cam));
    EXPECT_TRUE(SameMat(a.ApplySensorModel(ra, K, s, 3), b.ApplySensorModel(ra, K, s, 3)));
    // Another frame seed or another scene seed changes the noise.
    EXPECT_FALSE(SameMat(a.ApplySensorModel(ra, K, s, 3), a.ApplySensorModel(ra, K, s, 4)));
    EXPECT_FALSE(SameMat(a.ApplySensorModel(ra, K, s, 3), c.ApplySensorModel(ra, K, s, 3)));
    // The geometry does not depend on the seed (only path, textures and noise do).
    const SynthRender rc = c.RenderGroundTruth(K, a.CameraAt(t));
    EXPECT_TRUE(SameMat(ra.depth_m, rc.depth_m));
    EXPECT_FALSE(SameMat(ra.color, rc.color));
}

TEST(SyntheticScene, ResultsIndependentOfThreadCount) {
    const SyntheticScene scene = SyntheticScene::CreateDefault(3);
    const PinholeIntrinsics K = SyntheticScene::Intrinsics(160, 120);
    const Pose pose = scene.CameraAt(kSynthEpochNs + 500'000'000LL);
    SynthRender r1, r2;
    DepthImage m1, m2;
    {
        tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
        r1 = scene.RenderGroundTruth(K, pose);
        m1 = scene.ApplySensorModel(r1, K, SensorModelOptions{}, 17);
    }
    {
        tbb::global_control two(tbb::global_control::max_allowed_parallelism, 2);
        r2 = scene.RenderGroundTruth(K, pose);
        m2 = scene.ApplySensorModel(r2, K, SensorModelOptions{}, 17);
    }
    EXPECT_TRUE(SameMat(r1.depth_m, r2.depth_m));
    EXPECT_TRUE(SameMat(r1.color, r2.color));
    EXPECT_TRUE(SameMat(r1.object_id, r2.object_id));
    EXPECT_TRUE(SameMat(r1.normal_in_cam, r2.normal_in_cam));
    EXPECT_TRUE(SameMat(m1, m2));
}

TEST(SynthRandom, UniformAndNormalMoments) {
    std::vector<double> u, n;
    for (std::uint64_t i = 0; i < 200000; ++i) {
        u.push_back(internal::UniformFromHash(internal::Hash(1, 2, i)));
        n.push_back(internal::NormalFromHashes(internal::Hash(1, 3, i), internal::Hash(1, 4, i)));
        ASSERT_GE(u.back(), 0.0);
        ASSERT_LT(u.back(), 1.0);
        ASSERT_TRUE(std::isfinite(n.back()));
    }
    EXPECT_NEAR(Mean(u), 0.5, 0.003);
    EXPECT_NEAR(StdDev(u), std::sqrt(1.0 / 12.0), 0.003);
    EXPECT_NEAR(Mean(n), 0.0, 0.01);
    EXPECT_NEAR(StdDev(n), 1.0, 0.01);
    for (double x : {0.0, 0.3, 7.9, -3.2}) {
        const double a = internal::ValueNoise2(5, x, 1.5);
        EXPECT_GE(a, 0.0);
        EXPECT_LT(a, 1.0);
        EXPECT_NEAR(internal::ValueNoise2(5, x + 1e-7, 1.5), a, 1e-5);  // continuous
    }
}

// ------------------------------------------------------------------------------------------
// Moving primitives.

constexpr Timestamp kMoveT = kSynthEpochNs + 700'000'000LL;

// Identity camera (world = camera frame): a wall at z = 3 m behind a sphere of radius 0.5 m at
// (0, 0, 2) that jumps to (1, 0, 2) at kMoveT (both in view).
SynthSceneDescription SphereJumpsInFrontOfWall() {
    SynthSceneDescription d = EmptyDescription(3);
    d.primitives.push_back(Rect({0, 0, 3}, Eigen::Matrix3d::Identity(), 100, 100, 1));
    SynthPrimitive ball;
    ball.shape = SynthShape::kSphere;
    ball.size_m = Eigen::Vector3d(0.5, 0.5, 0.5);
    ball.object_id = 2;
    ball.world_from_local.translation() = Eigen::Vector3d(0, 0, 2);
    ball.world_from_local_after = Pose(Eigen::Translation3d(1.0, 0, 2));
    ball.moved_at_ns = kMoveT;
    d.primitives.push_back(ball);
    return d;
}

// Analytic z-depth of the ray t * d (camera-frame direction with d.z() = 1) on a sphere.
double SphereDepth(const Eigen::Vector3d& d, const Eigen::Vector3d& centre, double r) {
    const double a = d.squaredNorm(), b = d.dot(centre), c = centre.squaredNorm() - r * r;
    return (b - std::sqrt(b * b - a * c)) / a;
}

TEST(SyntheticScene, MovedPrimitiveChangesDepthExactlyAtTheMoveTime) {
    const SyntheticScene scene(SphereJumpsInFrontOfWall(), 5);
    const PinholeIntrinsics K = SyntheticScene::Intrinsics(64, 48);
    const Pose cam = Pose::Identity();
    const int u = 33, v = 22;  // near the centre: on the old place only
    const Eigen::Vector3d d = PixelRay(K, u, v);
    const double on_ball = SphereDepth(d, {0, 0, 2}, 0.5);
    ASSERT_GT(on_ball, 1.5);
    ASSERT_LT(on_ball, 1.6);

    for (const Timestamp t : {kSynthEpochNs, kMoveT - 1}) {
        const SynthRender r = scene.RenderGroundTruth(K, cam, t);
        EXPECT_NEAR(r.depth_m(v, u), on_ball, 1e-6) << t;
        EXPECT_EQ(r.object_id(v, u), 2);
        const SynthRayHit hit = scene.CastRay(Eigen::Vector3d::Zero(), d, t);
        EXPECT_EQ(hit.object_id, 2);
        EXPECT_NEAR(hit.distance_m, on_ball * d.norm(), 1e-12);
    }
    for (const Timestamp t : {kMoveT, kMoveT + 1, std::numeric_limits<Timestamp>::max()}) {
        const SynthRender r = scene.RenderGroundTruth(K, cam, t);
        EXPECT_EQ(r.depth_m(v, u), 3.f) << t;  // the wall behind, exactly
        EXPECT_EQ(r.object_id(v, u), 1);
        const SynthRayHit hit = scene.CastRay(Eigen::Vector3d::Zero(), d, t);
        EXPECT_EQ(hit.object_id, 1);
        EXPECT_NEAR(hit.distance_m, 3.0 * d.norm(), 1e-12);
        // The normal on the ball after the move is the moved sphere's (about its new centre).
        const int u_new = static_cast<int>(std::lround(K.fx * 1.0 / 2.0 + K.cx));
        const Eigen::Vector3d d_new = PixelRay(K, u_new, v);
        const SynthRayHit moved = scene.CastRay(Eigen::Vector3d::Zero(), d_new, t);
        ASSERT_EQ(moved.object_id, 2);
        const double z_new = SphereDepth(d_new, {1.0, 0, 2}, 0.5);
        EXPECT_NEAR(moved.distance_m, z_new * d_new.norm(), 1e-12);
        const Eigen::Vector3d n_ref = (z_new * d_new - Eigen::Vector3d(1.0, 0, 2)) / 0.5;
        EXPECT_LT((moved.normal_w - n_ref).norm(), 1e-9);
        EXPECT_NEAR(r.depth_m(v, u_new), z_new, 1e-6);
    }
    // The start overloads are the scene before the move.
    EXPECT_TRUE(SameMat(scene.RenderGroundTruth(K, cam).depth_m,
                        scene.RenderGroundTruth(K, cam, kMoveT - 1).depth_m));
    EXPECT_EQ(scene.CastRay(Eigen::Vector3d::Zero(), d).object_id, 2);
    // Whole images: before the move the ball covers the old place, after it the new one.
    const SynthRender before = scene.RenderGroundTruth(K, cam, kMoveT - 1);
    const SynthRender after = scene.RenderGroundTruth(K, cam, kMoveT);
    int changed = 0;
    for (int y = 0; y < K.height; ++y) {
        for (int x = 0; x < K.width; ++x) {
            if (before.object_id(y, x) == after.object_id(y, x)) {
                // The wall stays; where both balls cover the pixel the depths differ.
                if (before.object_id(y, x) == 1) {
                    EXPECT_EQ(after.depth_m(y, x), 3.f);
                }
                continue;
            }
            ++changed;
            // Every changed pixel goes from ball to wall or from wall to ball.
            const float wall =
                before.object_id(y, x) == 1 ? before.depth_m(y, x) : after.depth_m(y, x);
            EXPECT_EQ(wall, 3.f);
        }
    }
    EXPECT_GT(changed, 100);
}

TEST(SyntheticScene, StaticSceneRendersIdenticallyThroughBothOverloads) {
    const SyntheticScene scene = SyntheticScene::CreateDefault(4);
    const PinholeIntrinsics K = SyntheticScene::Intrinsics(80, 60);
    const Timestamp times[] = {kSynthEpochNs, kSynthEpochNs + 1'500'000'000LL,
                               std::numeric_limits<Timestamp>::min(),
                               std::numeric_limits<Timestamp>::max()};
    for (const Timestamp t : times) {
        const Pose pose = scene.CameraAt(std::clamp(t, kSynthEpochNs, times[1]));
        const SynthRender a = scene.RenderGroundTruth(K, pose);
        const SynthRender b = scene.RenderGroundTruth(K, pose, t);
        EXPECT_TRUE(SameMat(a.depth_m, b.depth_m)) << t;
        EXPECT_TRUE(SameMat(a.color, b.color)) << t;
        EXPECT_TRUE(SameMat(a.object_id, b.object_id)) << t;
        EXPECT_TRUE(SameMat(a.normal_in_cam, b.normal_in_cam)) << t;
        const Eigen::Vector3d dir = pose.linear() * PixelRay(K, 17, 41);
        const SynthRayHit h0 = scene.CastRay(pose.translation(), dir);
        const SynthRayHit h1 = scene.CastRay(pose.translation(), dir, t);
        EXPECT_EQ(h0.distance_m, h1.distance_m);
        EXPECT_EQ(h0.primitive_index, h1.primitive_index);
        EXPECT_EQ(h0.normal_w, h1.normal_w);
    }
}

TEST(SyntheticScene, GroundTruthMeshIsTheFinalState) {
    const SyntheticScene scene(SphereJumpsInFrontOfWall(), 5);
    const SynthMesh mesh = scene.GroundTruthMesh(1e-3);
    // Wall: 4 vertices; then the ball, every vertex on the sphere about its final centre.
    ASSERT_GT(mesh.vertices_w.size(), 4u);
    for (std::size_t i = 4; i < mesh.vertices_w.size(); ++i) {
        EXPECT_NEAR((mesh.vertices_w[i] - Eigen::Vector3d(1.0, 0, 2)).norm(), 0.5, 1e-9) << i;
    }
}

// ------------------------------------------------------------------------------------------
// Writer.

SynthOptions SmallOptions() {
    SynthOptions o;
    o.seed = 7;
    o.num_color_frames = 12;
    o.width = 64;
    o.height = 48;
    return o;
}

TEST(WriteSyntheticSequence, TumFolderLayoutAndTimestamps) {
    testing::TempDir dir;
    const SynthOptions o = SmallOptions();
    const std::string root = dir.file("seq");  // created by the writer
    const SynthSummary sum = WriteSyntheticSequence(o, root);
    EXPECT_EQ(sum.num_color_frames, 12);
    EXPECT_EQ(sum.num_depth_frames, 4);  // 0.02, 0.12, 0.22, 0.32 s <= 11 / 30 s
    EXPECT_EQ(sum.num_poses, 16);
    EXPECT_GT(sum.valid_fraction, 0.5);
    EXPECT_LT(sum.valid_fraction, 1.0);
    EXPECT_EQ(sum.K, SyntheticScene::Intrinsics(64, 48));

    namespace fs = std::filesystem;
    for (const char* f : {"rgb.txt", "depth.txt", "depth_gt.txt", "groundtruth.txt", "camera.json",
                          "mesh_gt.ply", "synth.json"}) {
        EXPECT_TRUE(fs::is_regular_file(fs::path(root) / f)) << f;
    }
    // rgb.txt: three comment lines, then "<t> rgb/<t>.png".
    const std::vector<std::string> rgb_all = ReadLines(root + "/rgb.txt");
    ASSERT_EQ(rgb_all.size(), 15u);
    for (int i = 0; i < 3; ++i) EXPECT_EQ(rgb_all[i][0], '#');
    const std::vector<std::string> rgb = DataLines(root + "/rgb.txt");
    EXPECT_EQ(rgb[0], "1000000000.000000000 rgb/1000000000.000000000.png");
    EXPECT_EQ(rgb[1], "1000000000.033333333 rgb/1000000000.033333333.png");
    EXPECT_EQ(rgb[3], "1000000000.100000000 rgb/1000000000.100000000.png");
    const std::vector<std::string> depth = DataLines(root + "/depth.txt");
    ASSERT_EQ(depth.size(), 4u);
    EXPECT_EQ(depth[0], "1000000000.020000000 depth/1000000000.020000000.png");
    EXPECT_EQ(depth[3], "1000000000.320000000 depth/1000000000.320000000.png");
    const std::vector<std::string> gt = DataLines(root + "/depth_gt.txt");
    ASSERT_EQ(gt.size(), 12u);
    EXPECT_EQ(gt[1], "1000000000.033333333 depth_gt/1000000000.033333333.tiff");
    for (const auto* list : {&rgb, &depth, &gt}) {
        for (const std::string& l : *list) {
            EXPECT_TRUE(fs::is_regular_file(fs::path(root) / l.substr(l.find(' ') + 1))) << l;
        }
    }
    // Depth is delayed by 20 ms and three times sparser than colour.
    ASSERT_EQ(sum.color_timestamps.size(), 12u);
    ASSERT_EQ(sum.depth_timestamps.size(), 4u);
    for (int k = 0; k < 4; ++k) {
        EXPECT_EQ(sum.depth_timestamps[k] - sum.color_timestamps[3 * k], 20'000'000);
    }
    // groundtruth.txt: the sorted union of both streams, each pose exactly CameraAt(t).
    const SyntheticScene scene = SyntheticScene::CreateDefault(o.seed);
    std::vector<Timestamp> all = sum.color_timestamps;
    all.insert(all.end(), sum.depth_timestamps.begin(), sum.depth_timestamps.end());
    std::sort(all.begin(), all.end());
    const std::vector<std::string> poses = DataLines(root + "/groundtruth.txt");
    ASSERT_EQ(poses.size(), all.size());
    EXPECT_EQ(ReadLines(root + "/groundtruth.txt").size(), all.size() + 3);
    for (std::size_t i = 0; i < poses.size(); ++i) {
        std::istringstream is(poses[i]);
        std::string ts;
        double tx, ty, tz, qx, qy, qz, qw;
        is >> ts >> tx >> ty >> tz >> qx >> qy >> qz >> qw;
        ASSERT_FALSE(is.fail()) << poses[i];
        EXPECT_EQ(ts, FormatTimestampSeconds(all[i]));
        const Pose ref = scene.CameraAt(all[i]);
        EXPECT_LT((ref.translation() - Eigen::Vector3d(tx, ty, tz)).norm(), 1e-11);
        const Eigen::Quaterniond q(qw, qx, qy, qz);
        EXPECT_GE(qw, 0.0);
        EXPECT_NEAR(q.norm(), 1.0, 1e-11);
        EXPECT_LT(Eigen::AngleAxisd(ref.linear().transpose() * q.toRotationMatrix()).angle(),
                  1e-10);
    }
    // camera.json (Open3D, column-major).
    std::ifstream cam(root + "/camera.json");
    const std::string json((std::istreambuf_iterator<char>(cam)), std::istreambuf_iterator<char>());
    EXPECT_NE(json.find("\"width\": 64"), std::string::npos);
    EXPECT_NE(json.find("\"height\": 48"), std::string::npos);
    const std::size_t at = json.find("\"intrinsic_matrix\": [");
    ASSERT_NE(at, std::string::npos);
    double m[9];
    std::istringstream ms(json.substr(json.find('[', at) + 1));
    for (double& x : m) {
        ms >> x;
        ms.ignore(1);
    }
    EXPECT_EQ(static_cast<float>(m[0]), sum.K.fx);
    EXPECT_EQ(static_cast<float>(m[4]), sum.K.fy);
    EXPECT_EQ(static_cast<float>(m[6]), sum.K.cx);
    EXPECT_EQ(static_cast<float>(m[7]), sum.K.cy);
    EXPECT_EQ(m[8], 1.0);
    EXPECT_EQ(m[1], 0.0);
    // synth.json echoes the options.
    std::ifstream sj(root + "/synth.json");
    const std::string synth((std::istreambuf_iterator<char>(sj)), std::istreambuf_iterator<char>());
    EXPECT_NE(synth.find("\"seed\": 7"), std::string::npos);
    EXPECT_NE(synth.find("\"depth_delay_s\": 0.02,\n"), std::string::npos);
    EXPECT_NE(synth.find("\"noise_sigma0_m\": 0.0012,\n"), std::string::npos);
    EXPECT_NE(synth.find("\"edge_jump_m\": 0.05\n"), std::string::npos);

    // Images decode to the renders: colour exactly, GT depth exactly, measured depth in range.
    DepthEncoding tiff;
    tiff.kind = DepthEncoding::Kind::kFloatMeters;
    DepthEncoding tum;
    tum.units_per_m = 5000.0;
    for (std::size_t i = 0; i < 12; i += 5) {
        const Timestamp t = sum.color_timestamps[i];
        const SynthRender r = scene.RenderGroundTruth(sum.K, scene.CameraAt(t));
        const std::string name = FormatTimestampSeconds(t);
        EXPECT_TRUE(SameMat(ReadColorImage(root + "/rgb/" + name + ".png"), r.color));
        EXPECT_TRUE(SameMat(ReadDepthImage(root + "/depth_gt/" + name + ".tiff", tiff), r.depth_m));
    }
    for (std::size_t k = 0; k < 4; ++k) {
        const DepthImage d = ReadDepthImage(
            root + "/depth/" + FormatTimestampSeconds(sum.depth_timestamps[k]) + ".png", tum);
        for (int v = 0; v < d.rows; ++v) {
            for (int u = 0; u < d.cols; ++u) {
                if (d(v, u) == 0.f) continue;
                EXPECT_GE(d(v, u), o.sensor.min_depth_m - 1e-4f);
                EXPECT_LE(d(v, u), o.sensor.max_depth_m + 1e-4f);
            }
        }
    }
}

TEST(WriteSyntheticSequence, DepthPngDecodesToGroundTruthWithinQuantization) {
    testing::TempDir dir;
    SynthOptions o = SmallOptions();
    o.num_color_frames = 7;
    o.sensor.enabled = false;
    const SynthSummary sum = WriteSyntheticSequence(o, dir.file("seq"));
    ASSERT_EQ(sum.num_depth_frames, 2);
    EXPECT_DOUBLE_EQ(sum.valid_fraction, 1.0);
    const SyntheticScene scene = SyntheticScene::CreateDefault(o.seed);
    DepthEncoding tum;
    tum.units_per_m = 5000.0;
    for (const Timestamp t : sum.depth_timestamps) {
        // The depth image shows the scene at its own timestamp (not at a colour frame's).
        const SynthRender r = scene.RenderGroundTruth(sum.K, scene.CameraAt(t));
        const DepthImage d =
            ReadDepthImage(dir.file("seq/depth/" + FormatTimestampSeconds(t) + ".png"), tum);
        ASSERT_EQ(d.size(), r.depth_m.size());
        double max_err = 0;
        for (int v = 0; v < d.rows; ++v) {
            for (int u = 0; u < d.cols; ++u) {
                max_err = std::max(max_err, std::abs(double(d(v, u)) - r.depth_m(v, u)));
            }
        }
        EXPECT_LE(max_err, 0.5 / 5000.0 + 1e-6);
        // ... and differs from the colour frame rendered 20 ms earlier (the camera moves).
        const SynthRender c = scene.RenderGroundTruth(sum.K, scene.CameraAt(t - 20'000'000));
        EXPECT_GT(cv::norm(c.depth_m, r.depth_m, cv::NORM_INF), 1e-3);
    }
}

TEST(WriteSyntheticSequence, MovedObjectFramesFollowTheMoveRule) {
    testing::TempDir dir;
    SynthOptions o = SmallOptions();
    o.moved_object = true;
    o.sensor.enabled = false;  // depth PNGs = GT depth within the PNG quantization
    const std::string root = dir.file("seq");
    const SynthSummary sum = WriteSyntheticSequence(o, root);
    ASSERT_EQ(sum.num_color_frames, 12);
    const Timestamp moved_at = sum.color_timestamps[6];  // the middle colour frame

    // The scene: the floor sphere, and only it, moves by the documented offset at moved_at.
    const SyntheticScene scene = SynthSequenceScene(o);
    const SyntheticScene still = SyntheticScene::CreateDefault(o.seed);
    const auto& prims = scene.description().primitives;
    ASSERT_EQ(prims.size(), still.description().primitives.size());
    int moving = 0;
    for (std::size_t i = 0; i < prims.size(); ++i) {
        if (prims[i].object_id != Id(kSynthMovedObject)) {
            EXPECT_FALSE(prims[i].moves()) << i;
            continue;
        }
        ++moving;
        ASSERT_TRUE(prims[i].moves());
        EXPECT_EQ(prims[i].moved_at_ns, moved_at);
        EXPECT_TRUE(prims[i].world_from_local.isApprox(
            still.description().primitives[i].world_from_local, 0.0));
        const Eigen::Vector3d shift = prims[i].world_from_local_after->translation() -
                                      prims[i].world_from_local.translation();
        EXPECT_LT((shift - SynthMovedObjectOffsetW()).norm(), 1e-15);
        EXPECT_GT(shift.norm(), 0.6);
        EXPECT_LT(shift.norm(), 1.0);
        EXPECT_TRUE(prims[i].world_from_local_after->linear().isApprox(
            prims[i].world_from_local.linear(), 0.0));
    }
    EXPECT_EQ(moving, 1);

    // Colour and GT depth of each colour frame: the scene at the frame's own time. Before the
    // move that is the still room; from it on, the old place shows what lies behind the ball.
    DepthEncoding tiff;
    tiff.kind = DepthEncoding::Kind::kFloatMeters;
    for (std::size_t i = 0; i < sum.color_timestamps.size(); ++i) {
        const Timestamp t = sum.color_timestamps[i];
        const std::string name = FormatTimestampSeconds(t);
        const DepthImage gt = ReadDepthImage(root + "/depth_gt/" + name + ".tiff", tiff);
        const ColorImage rgb = ReadColorImage(root + "/rgb/" + name + ".png");
        const SynthRender now = scene.RenderGroundTruth(sum.K, scene.CameraAt(t), t);
        const SynthRender start = still.RenderGroundTruth(sum.K, scene.CameraAt(t));
        EXPECT_TRUE(SameMat(gt, now.depth_m)) << i;
        EXPECT_TRUE(SameMat(rgb, now.color)) << i;
        if (t < moved_at) {
            EXPECT_TRUE(SameMat(gt, start.depth_m)) << i;
            EXPECT_TRUE(SameMat(rgb, start.color)) << i;
            continue;
        }
        int revealed = 0, far_behind = 0;
        for (int v = 0; v < gt.rows; ++v) {
            for (int u = 0; u < gt.cols; ++u) {
                if (start.object_id(v, u) != Id(kSynthMovedObject) ||
                    now.object_id(v, u) == Id(kSynthMovedObject)) {
                    continue;
                }
                // The old place: the background behind the ball, farther than the ball was
                // (by little only next to where the ball touched the table).
                ++revealed;
                EXPECT_GT(gt(v, u), start.depth_m(v, u)) << i << " " << u << "," << v;
                far_behind += gt(v, u) > start.depth_m(v, u) + 0.05f;
                const Eigen::Vector3d dir = scene.CameraAt(t).linear() * PixelRay(sum.K, u, v);
                const SynthRayHit hit = scene.CastRay(scene.CameraAt(t).translation(), dir, t);
                EXPECT_NEAR(gt(v, u), hit.distance_m / dir.norm(), 1e-5);
            }
        }
        EXPECT_GT(revealed, 20) << i;  // the old place stays in view after the move
        EXPECT_GT(far_behind, revealed / 2) << i;
    }

    // Depth frames, at their own timestamps (the one at 0.22 s is the first after 0.2 s).
    DepthEncoding tum;
    tum.units_per_m = 5000.0;
    int before = 0, after = 0;
    for (const Timestamp t : sum.depth_timestamps) {
        const DepthImage d =
            ReadDepthImage(root + "/depth/" + FormatTimestampSeconds(t) + ".png", tum);
        const SynthRender now = scene.RenderGroundTruth(sum.K, scene.CameraAt(t), t);
        const SynthRender start = still.RenderGroundTruth(sum.K, scene.CameraAt(t));
        EXPECT_LE(cv::norm(d, now.depth_m, cv::NORM_INF), 0.5 / 5000.0 + 1e-6);
        const double vs_start = cv::norm(d, start.depth_m, cv::NORM_INF);
        if (t < moved_at) {
            ++before;
            EXPECT_LE(vs_start, 0.5 / 5000.0 + 1e-6);
        } else {
            ++after;
            EXPECT_GT(vs_start, 0.1);  // the ghost-free view differs by far more than PNG steps
        }
    }
    EXPECT_EQ(before, 2);
    EXPECT_EQ(after, 2);

    // synth.json records the move.
    std::ifstream sj(root + "/synth.json");
    const std::string synth((std::istreambuf_iterator<char>(sj)), std::istreambuf_iterator<char>());
    EXPECT_NE(synth.find("\"moved_object\": true,\n"), std::string::npos) << synth;
    EXPECT_NE(synth.find("\"object\": \"table_sphere\""), std::string::npos) << synth;
    EXPECT_NE(synth.find("\"moved_at_ns\": " + std::to_string(moved_at) + ","), std::string::npos);
    EXPECT_NE(synth.find("\"moved_at\": \"" + FormatTimestampSeconds(moved_at) + "\""),
              std::string::npos);
    EXPECT_NE(synth.find("\"world_from_local_before\": {\"translation_m\": [0.250000000000, "
                         "0.900000000000, -0.100000000000], \"quaternion_xyzw\": ["),
              std::string::npos)
        << synth;
    EXPECT_NE(synth.find("\"world_from_local_after\": {\"translation_m\": [-0.350000000000, "
                         "0.900000000000, -0.200000000000]"),
              std::string::npos)
        << synth;

    // Without the option nothing moves and synth.json says so.
    SynthOptions plain = SmallOptions();
    plain.num_color_frames = 2;
    WriteSyntheticSequence(plain, dir.file("plain"));
    std::ifstream pj(dir.file("plain/synth.json"));
    const std::string pjs((std::istreambuf_iterator<char>(pj)), std::istreambuf_iterator<char>());
    EXPECT_NE(pjs.find("\"moved_object\": false,\n  \"moves\": []\n}"), std::string::npos) << pjs;
}

TEST(WriteSyntheticSequence, TimestampsHelpers) {
    EXPECT_EQ(FormatTimestampSeconds(kSynthEpochNs + 5), "1000000000.000000005");
    EXPECT_EQ(FormatTimestampSeconds(1'500'000'000), "1.500000000");
    EXPECT_EQ(FormatTimestampSeconds(0), "0.000000000");
    EXPECT_EQ(FormatTimestampSeconds(-1'500'000'000), "-1.500000000");
    SynthOptions o;
    o.num_color_frames = 90;
    const std::vector<Timestamp> c = SynthColorTimestamps(o), d = SynthDepthTimestamps(o);
    EXPECT_EQ(c.size(), 90u);
    EXPECT_EQ(d.size(), 30u);  // 0.02 ... 2.92 s <= 89 / 30 s
    EXPECT_EQ(c[30], kSynthEpochNs + kNanosPerSecond);
    EXPECT_EQ(d[29], kSynthEpochNs + 2'920'000'000LL);
    o.depth_delay_s = 5.0;  // later than every colour frame: one depth frame anyway
    EXPECT_EQ(SynthDepthTimestamps(o).size(), 1u);
}

// ------------------------------------------------------------------------------------------
// Options validation.

TEST(SynthOptions, ValidateRejectsBadFields) {
    EXPECT_NO_THROW(SensorModelOptions{}.Validate());
    EXPECT_NO_THROW(SynthOptions{}.Validate());
    auto bad_sensor = [](auto mutate) {
        SensorModelOptions s;
        mutate(s);
        EXPECT_THROW(s.Validate(), InvalidArgument);
        SynthOptions o;
        o.sensor = s;
        EXPECT_THROW(o.Validate(), InvalidArgument);
    };
    bad_sensor([](SensorModelOptions& s) { s.min_depth_m = 0.f; });
    bad_sensor([](SensorModelOptions& s) { s.max_depth_m = 0.4f; });
    bad_sensor([](SensorModelOptions& s) { s.max_depth_m = NAN; });
    bad_sensor([](SensorModelOptions& s) { s.noise_sigma0_m = -1e-3f; });
    bad_sensor([](SensorModelOptions& s) { s.noise_sigma2 = -1.f; });
    bad_sensor([](SensorModelOptions& s) { s.noise_z0_m = INFINITY; });
    bad_sensor([](SensorModelOptions& s) { s.disparity_step_px = -0.1f; });
    bad_sensor([](SensorModelOptions& s) { s.baseline_m = 0.f; });
    bad_sensor([](SensorModelOptions& s) { s.quantization_focal_px = -1.f; });
    bad_sensor([](SensorModelOptions& s) { s.grazing_angle_deg = 95.f; });
    bad_sensor([](SensorModelOptions& s) { s.grazing_angle_deg = 0.f; });
    bad_sensor([](SensorModelOptions& s) { s.grazing_ramp_deg = 80.f; });
    bad_sensor([](SensorModelOptions& s) { s.grazing_ramp_deg = -1.f; });
    bad_sensor([](SensorModelOptions& s) { s.edge_dropout_prob = 1.5f; });
    bad_sensor([](SensorModelOptions& s) { s.edge_jump_m = 0.f; });

    auto bad = [](auto mutate) {
        SynthOptions o;
        mutate(o);
        EXPECT_THROW(o.Validate(), InvalidArgument);
        testing::TempDir dir;
        EXPECT_THROW(WriteSyntheticSequence(o, dir.file("x")), InvalidArgument);
        EXPECT_FALSE(std::filesystem::exists(dir.file("x")));  // nothing written
    };
    bad([](SynthOptions& o) { o.num_color_frames = 0; });
    bad([](SynthOptions& o) { o.width = 0; });
    bad([](SynthOptions& o) { o.height = 1; });
    bad([](SynthOptions& o) { o.color_hz = 0; });
    bad([](SynthOptions& o) { o.depth_hz = -10; });
    bad([](SynthOptions& o) { o.depth_hz = NAN; });
    bad([](SynthOptions& o) { o.depth_delay_s = -0.01; });
    bad([](SynthOptions& o) { o.sensor.edge_dropout_prob = -0.1f; });
}

TEST(SynthOptions, SceneAndCallArgumentsAreChecked) {
    SynthSceneDescription d = SyntheticScene::DefaultDescription();
    EXPECT_NO_THROW(d.Validate());
    auto bad = [&](auto mutate) {
        SynthSceneDescription b = d;
        mutate(b);
        EXPECT_THROW(b.Validate(), InvalidArgument);
        EXPECT_THROW(SyntheticScene(b, 1), InvalidArgument);
    };
    bad([](SynthSceneDescription& b) { b.primitives[3].object_id = 0; });
    bad([](SynthSceneDescription& b) { b.primitives[3].object_id = 200; });
    bad([](SynthSceneDescription& b) { b.primitives[0].size_m.x() = -1; });
    bad([](SynthSceneDescription& b) { b.primitives[0].material.period_m = 0; });
    bad([](SynthSceneDescription& b) { b.primitives[0].material.base_rgb.x() = 2; });
    bad([](SynthSceneDescription& b) { b.primitives[0].world_from_local.linear() *= 1.1; });
    bad([](SynthSceneDescription& b) { b.objects.clear(); });
    bad([](SynthSceneDescription& b) { b.ambient = 1.5; });
    bad([](SynthSceneDescription& b) { b.path.orbit_radius_m = 0.1; });  // can pass above target
    bad([](SynthSceneDescription& b) { b.path.shake_rotation_rad = -1; });

    // Move fields: each bad one names itself and the primitive.
    auto bad_move = [&](const char* field, auto mutate) {
        SynthSceneDescription b = d;
        mutate(b.primitives[11]);
        try {
            b.Validate();
            ADD_FAILURE() << field << " accepted";
        } catch (const InvalidArgument& e) {
            const std::string what = e.what();
            EXPECT_NE(what.find(field), std::string::npos) << what;
            EXPECT_NE(what.find("primitives[11]"), std::string::npos) << what;
        }
        EXPECT_THROW(SyntheticScene(b, 1), InvalidArgument);
    };
    bad_move("moved_at_ns", [](SynthPrimitive& p) { p.moved_at_ns = 5; });  // no second pose
    bad_move("world_from_local_after", [](SynthPrimitive& p) {
        Pose scaled = p.world_from_local;
        scaled.linear() *= 1.1;  // not rigid
        p.world_from_local_after = scaled;
    });
    bad_move("world_from_local_after", [](SynthPrimitive& p) {
        Pose nan = p.world_from_local;
        nan.translation().x() = NAN;
        p.world_from_local_after = nan;
    });
    SynthSceneDescription good_move = d;
    good_move.primitives[11].world_from_local_after = Pose::Identity();
    good_move.primitives[11].moved_at_ns = -3;  // any time, before the epoch too
    EXPECT_NO_THROW(good_move.Validate());

    const SyntheticScene scene(d, 1);
    PinholeIntrinsics K = SyntheticScene::Intrinsics(32, 24);
    Pose not_rigid = Pose::Identity();
    not_rigid.linear() *= 2.0;
    EXPECT_THROW(scene.RenderGroundTruth(K, not_rigid), InvalidArgument);
    PinholeIntrinsics bad_k = K;
    bad_k.fx = 0;
    EXPECT_THROW(scene.RenderGroundTruth(bad_k, scene.CameraAt(kSynthEpochNs)), InvalidArgument);
    const SynthRender r = scene.RenderGroundTruth(K, scene.CameraAt(kSynthEpochNs));
    EXPECT_THROW(scene.ApplySensorModel(r, SyntheticScene::Intrinsics(33, 24), {}, 0),
                 InvalidArgument);
    SensorModelOptions bad_s;
    bad_s.baseline_m = -1;
    EXPECT_THROW(scene.ApplySensorModel(r, K, bad_s, 0), InvalidArgument);
    EXPECT_THROW(scene.CastRay({0, 1, 0}, {0, 0, 0}), InvalidArgument);
}

}  // namespace
}  // namespace vantage
