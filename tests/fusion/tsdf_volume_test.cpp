#include "fusion/tsdf_volume.h"

#include <limits>
#include <map>
#include <random>
#include <set>
#include <string>

#include <gtest/gtest.h>
#include <openvdb/io/File.h>
#include <tbb/global_control.h>

#include "fusion/internal/depth_range.h"
#include "fusion/internal/tsdf_update.h"
#include "fusion/mesh.h"
#include "fusion/packed_color.h"
#include "tests/support/analytic_scenes.h"
#include "tests/support/temp_dir.h"

namespace vantage {
namespace {

using openvdb::Coord;
using testing::AnalyticScene;
using testing::LookAt;

FusionOptions Options(double voxel = 0.01) {
    FusionOptions o;
    o.voxel_size_m = voxel;
    o.trunc_voxels = 4;
    o.integrate_color = false;
    return o;
}

DepthFrame Frame(const AnalyticScene& scene, const PinholeIntrinsics& K, const Pose& pose) {
    DepthFrame f;
    f.K = K;
    f.world_from_cam = pose;
    f.depth = scene.Render(K, pose);
    return f;
}

AnalyticScene WallScene(double z = 1.5) {
    AnalyticScene s;
    s.planes.push_back({Eigen::Vector3d(0, 0, -1), -z});  // z = 1.5, facing the camera at 0
    return s;
}

AnalyticScene SphereScene() {
    AnalyticScene s;
    s.spheres.push_back({Eigen::Vector3d(0.02, -0.01, 1.2), 0.3});
    return s;
}

std::vector<Pose> Orbit(const Eigen::Vector3d& centre, double radius, int n, double elevation = 0.3) {
    std::vector<Pose> poses;
    for (int i = 0; i < n; ++i) {
        const double a = 2 * M_PI * i / n;
        const Eigen::Vector3d eye = centre + Eigen::Vector3d(radius * std::sin(a),
                                                             elevation * std::cos(3 * a),
                                                             -radius * std::cos(a));
        poses.push_back(LookAt(eye, centre));
    }
    return poses;
}

/// Every active voxel as (ijk -> tsdf, weight).
std::map<std::tuple<int, int, int>, std::pair<float, float>> Dump(const TsdfVolume& v) {
    std::map<std::tuple<int, int, int>, std::pair<float, float>> out;
    auto wacc = v.weight().getConstAccessor();
    for (auto it = v.tsdf().cbeginValueOn(); it; ++it) {
        const auto c = it.getCoord();
        out[{c.x(), c.y(), c.z()}] = {*it, wacc.getValue(c)};
    }
    return out;
}

TEST(TsdfUpdate, WeightsAndRunningAverage) {
    EXPECT_EQ(internal::ObservationWeight(Weighting::kConstant, -0.03f, 0.04f), 1.f);
    EXPECT_EQ(internal::ObservationWeight(Weighting::kConstant, -0.05f, 0.04f), 0.f);
    EXPECT_EQ(internal::ObservationWeight(Weighting::kLinearBehind, 0.01f, 0.04f), 1.f);
    EXPECT_FLOAT_EQ(internal::ObservationWeight(Weighting::kLinearBehind, -0.03f, 0.04f), 0.25f);
    const auto u = internal::FuseVoxel(0.02f, 3.f, -0.02f, 1.f, 0.f);
    EXPECT_FLOAT_EQ(u.tsdf, 0.01f);
    EXPECT_FLOAT_EQ(u.weight, 4.f);
    EXPECT_FLOAT_EQ(internal::FuseVoxel(0.f, 10.f, 0.f, 1.f, 5.f).weight, 5.f);
}

TEST(PackedColor, EncodeDecodeRoundTripsAtAQuarterLevel) {
    // Every multiple of kColorStep in [0, 255], 8-bit levels included, is exact in every channel,
    // and the channels do not bleed into each other.
    for (std::int32_t q = 0; q <= kColorCodeMax; ++q) {
        const float v = static_cast<float>(q) * kColorStep;
        const Eigen::Vector3f bgr(v, 255.f - v, static_cast<float>((q * 7) % 1021) * kColorStep);
        const std::int32_t p = EncodeColor(bgr);
        ASSERT_GE(p, 0);
        ASSERT_EQ(DecodeColor(p), bgr) << q;
        ASSERT_EQ(ColorCode(p, 0), q);
    }
    // Anything else in range comes back to within half a step; out of range is clamped.
    std::mt19937 rng(3);
    std::uniform_real_distribution<float> level(0.f, 255.f);
    float worst = 0;
    for (int i = 0; i < 100000; ++i) {
        const Eigen::Vector3f bgr(level(rng), level(rng), level(rng));
        worst = std::max(worst, (DecodeColor(EncodeColor(bgr)) - bgr).cwiseAbs().maxCoeff());
    }
    EXPECT_LE(worst, 0.5f * kColorStep);
    EXPECT_GT(worst, 0.45f * kColorStep);  // the claimed precision, not a finer one
    EXPECT_EQ(DecodeColor(EncodeColor(Eigen::Vector3f(-3.f, 300.f, std::nanf("")))),
              Eigen::Vector3f(0.f, 255.f, 0.f));
    EXPECT_EQ(EncodeColor(Eigen::Vector3f::Zero()), 0);  // the grid's background is black
}

/// The colour of one voxel fused from obs[0], obs[1], ... with weight 1 each, by the packed
/// update (frames 0, 1, ...) and in float; returns (packed, float) of channel B.
std::pair<float, float> FuseChannel(const openvdb::Coord& ijk, const std::vector<float>& obs) {
    std::int32_t packed = 0;
    float ref = 0.f;
    const Coord leaf = ijk & ~7;
    const openvdb::Index offset = openvdb::FloatTree::LeafNodeType::coordToOffset(ijk);
    for (std::size_t f = 0; f < obs.size(); ++f) {
        const float alpha = 1.f / static_cast<float>(f + 1);
        const float x[3] = {obs[f], 0.f, 255.f};
        const std::uint32_t dither =
            internal::VoxelColorDither(internal::LeafColorDither(leaf, f), offset);
        packed = internal::FuseColor(packed, x, alpha, dither);
        ref += (obs[f] - ref) * alpha;
    }
    return {DecodeColor(packed).x(), ref};
}

TEST(ColorUpdate, AverageOfManyFramesDoesNotStall) {
    // One frame of 0, then N of 100.3: the mean is 100.3 N / (N + 1). Rounding each update to
    // the nearest code stalls once an increment falls under half a step (at 97 for 1/4 steps,
    // 93 for 8-bit codes); the dithered average must stay within two steps of the mean, for
    // voxels of every seed and for long runs too. The golden-ratio dither leads a colour that
    // drifts one way for hundreds of frames by up to a third of a step on average (independent
    // random dither has no such lead, but spreads wider: 1.5 units at worst when simulated here).
    for (const int n : {200, 2000}) {
        std::vector<float> obs(static_cast<std::size_t>(n) + 1, 100.3f);
        obs[0] = 0.f;
        const double mean = 100.3 * n / (n + 1.0);
        double sum_err = 0, worst = 0;
        constexpr int kVoxels = 500;
        for (int i = 0; i < kVoxels; ++i) {
            const auto [packed, ref] = FuseChannel(Coord(i, -3 * i, 7), obs);
            ASSERT_NEAR(ref, mean, 1e-3);
            sum_err += packed - mean;
            worst = std::max(worst, std::abs(packed - mean));
        }
        EXPECT_LT(worst, 2 * kColorStep) << n;                        // measured 0.45 / 0.25
        EXPECT_LT(std::abs(sum_err / kVoxels), kColorStep / 2) << n;  // measured +0.08 / +0.05
    }
    // The oracle of the failure: nearest rounding at the same precision stalls.
    float q = 0.f;
    for (int f = 1; f <= 200; ++f) {
        q = std::round((q + (100.3f - q) / (f + 1.f)) / kColorStep) * kColorStep;
    }
    EXPECT_LE(q, 97.f);
}

TEST(ColorUpdate, AverageOfNoisyEightBitObservationsStaysNearTheFloatAverage) {
    std::mt19937 rng(11);
    std::normal_distribution<float> noise(0.f, 5.f);
    std::uniform_real_distribution<float> level(20.f, 235.f);
    double sum_abs = 0, sum = 0;
    constexpr int kVoxels = 1000;
    for (int i = 0; i < kVoxels; ++i) {
        const float mu = level(rng);
        std::vector<float> obs(100);
        for (float& x : obs) x = std::clamp(std::round(mu + noise(rng)), 0.f, 255.f);
        const auto [packed, ref] = FuseChannel(Coord(5 * i, i, -i), obs);
        sum_abs += std::abs(packed - ref);
        sum += packed - ref;
    }
    EXPECT_LT(sum_abs / kVoxels, 0.5);         // measured 0.33 units
    EXPECT_LT(std::abs(sum / kVoxels), 0.05);  // unbiased
}

TEST(ColorUpdate, EightBitAndFloatObservationsAgree) {
    // The kernel's 8-bit path and the float one the tests above use are the same arithmetic.
    std::mt19937 rng(9);
    for (int i = 0; i < 100000; ++i) {
        const auto p = PackColorCodes(static_cast<std::int32_t>(rng() % 1021),
                                      static_cast<std::int32_t>(rng() % 1021),
                                      static_cast<std::int32_t>(rng() % 1021));
        const unsigned char x8[3] = {static_cast<unsigned char>(rng()),
                                     static_cast<unsigned char>(rng()),
                                     static_cast<unsigned char>(rng())};
        const float xf[3] = {static_cast<float>(x8[0]), static_cast<float>(x8[1]),
                             static_cast<float>(x8[2])};
        const float alpha = i % 2 ? 1.f / static_cast<float>(1 + rng() % 5000)
                                  : static_cast<float>(rng() % 1000 + 1) / 1000.f;
        const auto dither = static_cast<std::uint32_t>(rng());
        ASSERT_EQ(internal::FuseColor(p, x8, alpha, dither),
                  internal::FuseColor(p, xf, alpha, dither));
    }
}

TEST(ColorUpdate, AConstantColourStaysExactlyOnItsCode) {
    std::mt19937 rng(5);
    for (int v = 0; v <= 255; ++v) {
        const float x[3] = {static_cast<float>(v), static_cast<float>(255 - v), 128.f};
        const std::int32_t p = EncodeColor(Eigen::Vector3f(x[0], x[1], x[2]));
        for (int i = 0; i < 200; ++i) {
            const float alpha = i == 0 ? 1.f : 1.f / static_cast<float>(1 + rng() % 1000);
            ASSERT_EQ(internal::FuseColor(p, x, alpha, static_cast<std::uint32_t>(rng())), p) << v;
        }
        // The extreme thresholds.
        ASSERT_EQ(internal::FuseColor(p, x, 0.5f, 0u), p);
        ASSERT_EQ(internal::FuseColor(p, x, 0.5f, ~0u), p);
    }
    // The first observation of a voxel (alpha 1) is the observation, whatever was there.
    const float x[3] = {12.f, 34.f, 56.f};
    const std::int32_t before = EncodeColor(Eigen::Vector3f(255, 0, 9));
    EXPECT_EQ(DecodeColor(internal::FuseColor(before, x, 1.f, ~0u)), Eigen::Vector3f(12, 34, 56));
}

TEST(TsdfVolume, PlaneSdfWithinHalfAVoxel) {
    const AnalyticScene scene = WallScene(1.5);
    TsdfVolume vol(Options());
    vol.SetOrigin(Eigen::Vector3d::Zero());
    const auto K = testing::SmallCamera();
    const auto stats = vol.Integrate(Frame(scene, K, Pose::Identity()));
    EXPECT_EQ(stats.valid_pixels, static_cast<std::size_t>(K.width * K.height));
    EXPECT_GT(stats.voxels_updated, 0u);
    int checked = 0;
    for (auto it = vol.tsdf().cbeginValueOn(); it; ++it) {
        const double z = it.getCoord().z() * 0.01;
        const double expected = std::min(1.5 - z, 0.04);
        ASSERT_NEAR(*it, expected, 0.005) << "z = " << z;
        ++checked;
    }
    EXPECT_GT(checked, 1000);
    // Nothing in free space before the band is allocated.
    for (auto it = vol.tsdf().tree().cbeginLeaf(); it; ++it) {
        EXPECT_GE(it->origin().z() * 0.01 + 0.08, 1.5 - 0.04 - 1e-9);
    }
}

TEST(TsdfVolume, SphereMeshWithinQuarterVoxelAndWatertight) {
    const AnalyticScene scene = SphereScene();
    const Eigen::Vector3d c = scene.spheres[0].centre;
    FusionOptions o = Options();
    TsdfVolume vol(o);
    const auto K = testing::SmallCamera(200, 150);
    for (const Pose& p : Orbit(c, 1.0, 12)) vol.Integrate(Frame(scene, K, p));
    for (const Pose& p : Orbit(c, 0.7, 8, 0.7)) vol.Integrate(Frame(scene, K, p));
    for (const Pose& p : Orbit(c, 0.7, 8, -0.7)) vol.Integrate(Frame(scene, K, p));
    // Top and bottom views close the poles.
    vol.Integrate(Frame(scene, K, LookAt(c + Eigen::Vector3d(0, 1.0, 0.01), c)));
    vol.Integrate(Frame(scene, K, LookAt(c + Eigen::Vector3d(0, -1.0, 0.01), c)));
    const TriangleMesh mesh = ExtractMesh(vol);
    ASSERT_GT(mesh.triangles.size(), 1000u);
    std::vector<double> err;
    for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
        err.push_back(std::abs((mesh.World(i) - c).norm() - 0.3));
    }
    std::sort(err.begin(), err.end());
    EXPECT_LT(err[err.size() / 2], 0.0025);        // median
    EXPECT_LT(err[err.size() * 95 / 100], 0.005);  // p95 within half a voxel
    // Closed surface: every edge has two triangles, Euler characteristic 2.
    std::map<std::pair<int, int>, int> edges;
    for (const auto& t : mesh.triangles) {
        for (int k = 0; k < 3; ++k) {
            const int a = t[k], b = t[(k + 1) % 3];
            edges[{std::min(a, b), std::max(a, b)}]++;
        }
    }
    int boundary = 0;
    for (const auto& [e, n] : edges) boundary += n != 2;
    EXPECT_EQ(boundary, 0);
    const long chi = static_cast<long>(mesh.vertices.size()) - static_cast<long>(edges.size()) +
                     static_cast<long>(mesh.triangles.size());
    EXPECT_EQ(chi, 2);
    // Normals point out of the sphere (to free space).
    int outward = 0;
    for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
        outward += mesh.normals[i].cast<double>().dot(mesh.World(i) - c) > 0;
    }
    EXPECT_EQ(outward, static_cast<int>(mesh.vertices.size()));
}

TEST(TsdfVolume, SameFrameTwiceDoublesWeightKeepsTsdf) {
    const AnalyticScene scene = SphereScene();
    const auto K = testing::SmallCamera();
    const DepthFrame f = Frame(scene, K, LookAt(Eigen::Vector3d(0.1, 0.1, 0), scene.spheres[0].centre));
    TsdfVolume once(Options()), twice(Options());
    once.Integrate(f);
    twice.Integrate(f);
    twice.Integrate(f);
    const auto a = Dump(once), b = Dump(twice);
    ASSERT_EQ(a.size(), b.size());
    for (const auto& [k, v] : a) {
        const auto& w = b.at(k);
        ASSERT_NEAR(w.first, v.first, 1e-6f);
        ASSERT_EQ(w.second, 2 * v.second);
    }
}

TEST(TsdfVolume, ConstantWeightsAreOrderIndependent) {
    const AnalyticScene scene = SphereScene();
    const auto K = testing::SmallCamera();
    const auto poses = Orbit(scene.spheres[0].centre, 1.0, 6);
    TsdfVolume fwd(Options()), rev(Options());
    fwd.SetOrigin(Eigen::Vector3d::Zero());
    rev.SetOrigin(Eigen::Vector3d::Zero());
    for (std::size_t i = 0; i < 3; ++i) fwd.Integrate(Frame(scene, K, poses[i]));
    for (std::size_t i = 3; i-- > 0;) rev.Integrate(Frame(scene, K, poses[i]));
    const auto a = Dump(fwd), b = Dump(rev);
    ASSERT_EQ(a.size(), b.size());
    for (const auto& [k, v] : a) {
        ASSERT_NEAR(b.at(k).first, v.first, 1e-6f);
        ASSERT_EQ(b.at(k).second, v.second);
    }
}

TEST(TsdfVolume, OneAndTwoThreadsAreIdentical) {
    const AnalyticScene scene = SphereScene();
    const auto K = testing::SmallCamera(320, 240);
    const auto poses = Orbit(scene.spheres[0].centre, 1.0, 4);
    auto run = [&](int threads) {
        tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
        FusionOptions o = Options();
        o.carve = true;
        TsdfVolume v(o);
        for (const auto& p : poses) v.Integrate(Frame(scene, K, p));
        return std::make_pair(Dump(v), ExtractMesh(v));
    };
    const auto [a, ma] = run(1);
    const auto [b, mb] = run(2);
    EXPECT_TRUE(a == b);
    ASSERT_EQ(ma.vertices.size(), mb.vertices.size());
    ASSERT_EQ(ma.triangles.size(), mb.triangles.size());
    for (std::size_t i = 0; i < ma.vertices.size(); ++i) ASSERT_EQ(ma.vertices[i], mb.vertices[i]);
    for (std::size_t i = 0; i < ma.triangles.size(); ++i) ASSERT_EQ(ma.triangles[i], mb.triangles[i]);
}

void ExpectSameStats(const IntegrationStats& a, const IntegrationStats& b) {
    EXPECT_EQ(a.valid_pixels, b.valid_pixels);
    EXPECT_EQ(a.leaves_allocated, b.leaves_allocated);
    EXPECT_EQ(a.leaves_updated, b.leaves_updated);
    EXPECT_EQ(a.voxels_updated, b.voxels_updated);
    EXPECT_EQ(a.voxels_carved, b.voxels_carved);
    EXPECT_EQ(a.voxels_visited, b.voxels_visited);
    EXPECT_EQ(a.leaves_refused, b.leaves_refused);
}

TEST(TsdfVolume, PreparedFramesFuseBitForBitAsUnpreparedOnes) {
    AnalyticScene scene = WallScene(1.8);
    scene.spheres.push_back({Eigen::Vector3d(0.05, 0, 1.3), 0.2});
    const auto K = testing::SmallCamera(200, 150);
    std::vector<DepthFrame> frames;
    for (const Pose& p : Orbit(Eigen::Vector3d(0, 0, 1.4), 0.3, 6, 0.1)) {
        frames.push_back(Frame(scene, K, p));
    }
    for (const bool carve : {false, true}) {
        FusionOptions o = Options();
        o.carve = carve;
        TsdfVolume plain(o), prepared(o);
        // As a pipeline runs it: frame k + 1 is prepared before frame k is fused.
        PreparedDepthFrame next = prepared.Prepare(frames[0]);
        EXPECT_FALSE(next.ready());  // no origin yet: the first Integrate fixes it
        for (std::size_t k = 0; k < frames.size(); ++k) {
            PreparedDepthFrame now = std::move(next);
            if (k + 1 < frames.size()) {
                next = prepared.Prepare(frames[k + 1]);
                EXPECT_EQ(next.ready(), k > 0) << k;  // the origin is fixed by frame 0
            }
            const IntegrationStats a = plain.Integrate(frames[k]);
            const IntegrationStats b = prepared.Integrate(frames[k], nullptr, now);
            ExpectSameStats(a, b);
        }
        EXPECT_TRUE(Dump(plain) == Dump(prepared)) << "carve " << carve;
        EXPECT_EQ(plain.Stats().leaves, prepared.Stats().leaves);
    }
}

TEST(TsdfVolume, APreparationForAnotherFrameIsIgnored) {
    const AnalyticScene scene = SphereScene();
    const auto K = testing::SmallCamera();
    const auto poses = Orbit(scene.spheres[0].centre, 1.0, 4);
    const DepthFrame f0 = Frame(scene, K, poses[0]), f1 = Frame(scene, K, poses[1]);
    TsdfVolume plain(Options()), other(Options());
    plain.SetOrigin(Eigen::Vector3d::Zero());
    other.SetOrigin(Eigen::Vector3d::Zero());
    const PreparedDepthFrame p0 = other.Prepare(f0);
    ASSERT_TRUE(p0.ready());
    // Another frame's pose, another depth buffer with the same pixels, another volume's origin.
    DepthFrame f1_copy = f1;
    f1_copy.depth = f1.depth.clone();
    const PreparedDepthFrame p1 = other.Prepare(f1);
    TsdfVolume shifted(Options());
    shifted.SetOrigin(Eigen::Vector3d(0.05, 0, 0));
    const PreparedDepthFrame p1_shifted = shifted.Prepare(f1);
    ExpectSameStats(plain.Integrate(f1), other.Integrate(f1, nullptr, p0));
    EXPECT_TRUE(Dump(plain) == Dump(other));
    ExpectSameStats(plain.Integrate(f1), other.Integrate(f1_copy, nullptr, p1));
    EXPECT_TRUE(Dump(plain) == Dump(other));
    ExpectSameStats(plain.Integrate(f1), other.Integrate(f1, nullptr, p1_shifted));
    EXPECT_TRUE(Dump(plain) == Dump(other));
    // An empty preparation (moved from) is ignored too.
    PreparedDepthFrame moved = other.Prepare(f0);
    PreparedDepthFrame taken = std::move(moved);
    ExpectSameStats(plain.Integrate(f0), other.Integrate(f0, nullptr, moved));
    EXPECT_TRUE(Dump(plain) == Dump(other));
    EXPECT_TRUE(taken.ready());
    // Prepare checks the frame as Integrate does.
    DepthFrame bad = f0;
    bad.K.width += 1;
    EXPECT_THROW(other.Prepare(bad), InvalidArgument);
}

TEST(TsdfVolume, EveryAllocatedLeafHoldsObservedVoxelsAndEveryNodeALeaf) {
    // The band's leaf test is conservative: most new leaves it names receive nothing. Those
    // must never enter the grids, and no internal node may be left without a leaf.
    AnalyticScene scene = WallScene(2.5);
    scene.spheres.push_back({Eigen::Vector3d(-0.1, 0.05, 1.2), 0.25});
    const auto K = testing::SmallCamera(200, 150);
    FusionOptions o = Options();
    o.integrate_color = true;
    TsdfVolume v(o);
    std::size_t allocated = 0;
    for (const Pose& p : Orbit(Eigen::Vector3d(0, 0, 1.6), 0.4, 5, 0.1)) {
        ColorFrame c;
        c.K = K;
        c.world_from_cam = p;
        c.image = ColorImage(K.height, K.width, cv::Vec3b(10, 200, 30));
        allocated += v.Integrate(Frame(scene, K, p), &c).leaves_allocated;
    }
    const auto& tree = v.tsdf().tree();
    EXPECT_EQ(tree.leafCount(), allocated);
    EXPECT_EQ(v.weight().tree().leafCount(), allocated);
    EXPECT_EQ(v.color()->tree().leafCount(), allocated);
    for (auto it = tree.cbeginLeaf(); it; ++it) {
        EXPECT_FALSE(it->isEmpty()) << it->origin();
        EXPECT_TRUE(v.weight().tree().probeConstLeaf(it->origin()) != nullptr);
        EXPECT_TRUE(v.color()->tree().probeConstLeaf(it->origin()) != nullptr);
    }
    using Node1 = openvdb::FloatGrid::TreeType::RootNodeType::ChildNodeType::ChildNodeType;
    std::vector<const Node1*> nodes;
    tree.getNodes(nodes);
    for (const Node1* n : nodes) EXPECT_FALSE(n->getChildMask().isOff());
}

TEST(TsdfVolume, CarvingRemovesAGhostWithoutAllocatingFreeSpace) {
    AnalyticScene with_ball = WallScene(2.0);
    with_ball.spheres.push_back({Eigen::Vector3d(0, 0, 1.4), 0.15});
    const AnalyticScene without = WallScene(2.0);
    const auto K = testing::SmallCamera(200, 150);
    std::vector<Pose> poses;
    for (int i = 0; i < 5; ++i) {
        poses.push_back(LookAt(Eigen::Vector3d(-0.1 + 0.05 * i, 0.02 * i, 0), Eigen::Vector3d(0, 0, 1.6)));
    }
    auto ghost_triangles = [&](bool carve, std::size_t* leaves_before, std::size_t* leaves_after) {
        FusionOptions o = Options();
        o.carve = carve;
        TsdfVolume v(o);
        for (const auto& p : poses) v.Integrate(Frame(with_ball, K, p));
        *leaves_before = v.Stats().leaves;
        for (int rep = 0; rep < 3; ++rep) {
            for (const auto& p : poses) v.Integrate(Frame(without, K, p));
        }
        *leaves_after = v.Stats().leaves;
        const TriangleMesh m = ExtractMesh(v);
        int near_ball = 0;
        for (std::size_t i = 0; i < m.vertices.size(); ++i) {
            near_ball += (m.World(i) - Eigen::Vector3d(0, 0, 1.4)).norm() < 0.2;
        }
        return near_ball;
    };
    std::size_t b0 = 0, a0 = 0, b1 = 0, a1 = 0;
    EXPECT_GT(ghost_triangles(false, &b0, &a0), 100);
    EXPECT_EQ(ghost_triangles(true, &b1, &a1), 0);
    // Carving never allocates: the leaves after are those the wall's band needs anyway.
    EXPECT_LE(a1, a0);
}

TEST(TsdfVolume, FarFromTheOriginGivesTheSameMesh) {
    const AnalyticScene scene = SphereScene();
    const auto K = testing::SmallCamera();
    const auto poses = Orbit(scene.spheres[0].centre, 1.0, 6);
    AnalyticScene far = scene;
    const Eigen::Vector3d shift(10000.0, -2500.0, 7000.0);
    far.spheres[0].centre += shift;
    TsdfVolume a(Options()), b(Options());
    for (const auto& p : poses) {
        a.Integrate(Frame(scene, K, p));
        Pose q = p;
        q.translation() += shift;
        b.Integrate(Frame(far, K, q));
    }
    const TriangleMesh ma = ExtractMesh(a), mb = ExtractMesh(b);
    ASSERT_EQ(ma.vertices.size(), mb.vertices.size());
    double worst = 0;
    for (std::size_t i = 0; i < ma.vertices.size(); ++i) {
        worst = std::max(worst, (mb.World(i) - shift - ma.World(i)).norm());
    }
    EXPECT_LT(worst, 0.001);
}

TEST(TsdfVolume, SaveLoadRoundTripGivesTheIdenticalMesh) {
    testing::TempDir dir;
    const AnalyticScene scene = SphereScene();
    const auto K = testing::SmallCamera();
    FusionOptions o = Options();
    o.integrate_color = true;
    o.max_weight = 50;
    o.weighting = Weighting::kLinearBehind;
    TsdfVolume vol(o);
    ColorFrame col;
    col.K = K;
    col.image = ColorImage(K.height, K.width, cv::Vec3b(10, 100, 200));
    for (const auto& p : Orbit(scene.spheres[0].centre, 1.0, 4)) {
        col.world_from_cam = p;
        vol.Integrate(Frame(scene, K, p), &col);
    }
    vol.Save(dir.file("v.vdb"));
    const TsdfVolume back = TsdfVolume::Load(dir.file("v.vdb"));
    EXPECT_EQ(back.options().weighting, Weighting::kLinearBehind);
    EXPECT_EQ(back.options().max_weight, 50.f);
    EXPECT_EQ(back.origin_m(), vol.origin_m());
    EXPECT_EQ(back.frames_integrated(), 4u);
    const TriangleMesh m0 = ExtractMesh(vol), m1 = ExtractMesh(back);
    ASSERT_EQ(m0.vertices.size(), m1.vertices.size());
    ASSERT_EQ(m0.triangles.size(), m1.triangles.size());
    for (std::size_t i = 0; i < m0.vertices.size(); ++i) {
        ASSERT_EQ(m0.vertices[i], m1.vertices[i]);
        ASSERT_EQ(m0.colors[i], m1.colors[i]);
    }
    ASSERT_FALSE(m0.colors.empty());
    EXPECT_EQ(m0.colors[0], (Eigen::Matrix<std::uint8_t, 3, 1>(200, 100, 10)));  // RGB of BGR
    EXPECT_THROW(TsdfVolume::Load(dir.file("missing.vdb")), IoError);
    testing::WriteFile(dir.file("junk.vdb"), "not a vdb");
    EXPECT_THROW(TsdfVolume::Load(dir.file("junk.vdb")), IoError);
}

/// Every voxel value of the colour grid, inactive ones included (ijk -> packed).
std::map<std::tuple<int, int, int>, std::int32_t> DumpColor(const ColorGrid& grid) {
    std::map<std::tuple<int, int, int>, std::int32_t> out;
    for (auto leaf = grid.tree().cbeginLeaf(); leaf; ++leaf) {
        for (auto it = leaf->cbeginValueAll(); it; ++it) {
            const auto c = it.getCoord();
            out[{c.x(), c.y(), c.z()}] = *it;
        }
    }
    return out;
}

/// A colour image of seeded random pixels.
ColorImage NoiseImage(const PinholeIntrinsics& K, unsigned seed) {
    std::mt19937 rng(seed);
    ColorImage img(K.height, K.width);
    for (int v = 0; v < K.height; ++v) {
        for (int u = 0; u < K.width; ++u) {
            img(v, u) = cv::Vec3b(static_cast<uchar>(rng()), static_cast<uchar>(rng()),
                                  static_cast<uchar>(rng()));
        }
    }
    return img;
}

/// A volume fused with colour from `poses` around the sphere, noise colour per frame.
TsdfVolume FuseColoredSphere(const FusionOptions& o, int n_poses, int width = 160) {
    const AnalyticScene scene = SphereScene();
    const auto K = testing::SmallCamera(width, width * 3 / 4);
    TsdfVolume v(o);
    unsigned seed = 1;
    for (const auto& p : Orbit(scene.spheres[0].centre, 1.0, n_poses)) {
        ColorFrame col;
        col.K = K;
        col.world_from_cam = p;
        col.image = NoiseImage(K, seed++);
        v.Integrate(Frame(scene, K, p), &col);
    }
    return v;
}

TEST(TsdfVolume, ColourOfManyFramesApproachesTheMean) {
    // One black frame, then 200 of one colour from the same pose: every voxel's colour is the
    // mean c (W - 1) / W of its W observations (all from the same camera), to within the
    // dither's spread (nearest rounding stalls 2.75 units below it for B = 100, 6.5 with 8-bit
    // codes).
    const AnalyticScene scene = WallScene(1.0);
    const auto K = testing::SmallCamera(64, 48);
    const Pose pose = LookAt(Eigen::Vector3d(0.05, -0.02, 0), Eigen::Vector3d(0.1, 0, 1.0));
    FusionOptions o = Options();
    o.integrate_color = true;
    TsdfVolume vol(o);
    const DepthFrame f = Frame(scene, K, pose);
    ColorFrame col;
    col.K = K;
    col.world_from_cam = pose;
    col.image = ColorImage(K.height, K.width, cv::Vec3b(0, 0, 0));
    vol.Integrate(f, &col);
    const Eigen::Vector3f c(100.f, 37.f, 251.f);
    col.image = ColorImage(K.height, K.width, cv::Vec3b(100, 37, 251));
    for (int i = 0; i < 200; ++i) vol.Integrate(f, &col);
    auto cacc = vol.color()->getConstAccessor();
    double worst = 0, sum_err = 0, sum_abs = 0;
    std::size_t n = 0;
    for (auto it = vol.weight().cbeginValueOn(); it; ++it) {
        ASSERT_EQ(*it, 201.f);
        const Eigen::Vector3f mean = c * (200.f / 201.f);
        const Eigen::Vector3f err = DecodeColor(cacc.getValue(it.getCoord())) - mean;
        worst = std::max(worst, static_cast<double>(err.cwiseAbs().maxCoeff()));
        sum_err += err.sum();
        sum_abs += err.cwiseAbs().sum();
        n += 3;
    }
    ASSERT_GT(n, 3000u);
    EXPECT_LT(worst, 3 * kColorStep);                  // measured 0.50
    EXPECT_LT(sum_abs / n, kColorStep);                // measured 0.12
    EXPECT_LT(std::abs(sum_err / n), kColorStep / 2);  // measured +0.07
}

TEST(TsdfVolume, OneAndTwoThreadsGiveIdenticalColours) {
    auto run = [&](int threads) {
        tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
        FusionOptions o = Options();
        o.integrate_color = true;
        o.weighting = Weighting::kLinearBehind;
        const TsdfVolume v = FuseColoredSphere(o, 5, 320);
        return std::make_pair(DumpColor(*v.color()), ExtractMesh(v).colors);
    };
    const auto [a, ca] = run(1);
    const auto [b, cb] = run(2);
    ASSERT_GT(a.size(), 10000u);
    EXPECT_TRUE(a == b);
    ASSERT_FALSE(ca.empty());
    EXPECT_TRUE(ca == cb);
}

TEST(TsdfVolume, SaveLoadKeepsTheColourGridAndConvertsTheFloatOne) {
    testing::TempDir dir;
    FusionOptions o = Options();
    o.integrate_color = true;
    const TsdfVolume vol = FuseColoredSphere(o, 4);
    const auto codes = DumpColor(*vol.color());
    vol.Save(dir.file("v.vdb"));
    EXPECT_TRUE(DumpColor(*TsdfVolume::Load(dir.file("v.vdb")).color()) == codes);

    // The same file with its colour replaced: by float BGR (Vec3s, the earlier format), by int32
    // codes of an unknown encoding, by a grid of the wrong type.
    openvdb::GridPtrVecPtr grids;
    {
        openvdb::io::File file(dir.file("v.vdb"));
        file.open();
        grids = file.getGrids();
        file.close();
    }
    const auto rewrite = [&](const std::string& name, const openvdb::GridBase::Ptr& color) {
        openvdb::GridPtrVec out;
        for (const auto& g : *grids) out.push_back(g->getName() == "color" ? color : g);
        openvdb::io::File file(dir.file(name));
        file.write(out);
        file.close();
        return dir.file(name);
    };
    auto floats = openvdb::Vec3SGrid::create(openvdb::Vec3s(0.f));
    floats->setTree(std::make_shared<openvdb::Vec3STree>(vol.color()->tree(), openvdb::Vec3s(0.f),
                                                         openvdb::TopologyCopy()));
    for (auto it = floats->tree().beginValueAll(); it; ++it) {
        const Eigen::Vector3f c = DecodeColor(vol.color()->tree().getValue(it.getCoord()));
        it.setValue(openvdb::Vec3s(c.x(), c.y(), c.z()));
    }
    floats->setName("color");
    const TsdfVolume old = TsdfVolume::Load(rewrite("float.vdb", floats));
    EXPECT_TRUE(DumpColor(*old.color()) == codes);  // decoded codes convert back exactly
    EXPECT_EQ(old.color()->tree().leafCount(), old.tsdf().tree().leafCount());
    EXPECT_EQ(old.color()->activeVoxelCount(), vol.color()->activeVoxelCount());
    const TriangleMesh m0 = ExtractMesh(vol), m1 = ExtractMesh(old);
    ASSERT_FALSE(m0.colors.empty());
    EXPECT_TRUE(m0.colors == m1.colors);

    auto unknown = vol.color()->deepCopy();
    EXPECT_THROW(TsdfVolume::Load(rewrite("unknown.vdb", unknown)), IoError);
    unknown->insertMeta("vantage_color_encoding", openvdb::StringMetadata("rgb565"));
    EXPECT_THROW(TsdfVolume::Load(rewrite("unknown2.vdb", unknown)), IoError);
    auto wrong = openvdb::FloatGrid::create(0.f);
    wrong->setName("color");
    EXPECT_THROW(TsdfVolume::Load(rewrite("wrong.vdb", wrong)), IoError);
}

TEST(TsdfVolume, TheColourGridCostsFourBytesAVoxel) {
    FusionOptions o = Options();
    const std::size_t without = TsdfVolume(o).BytesPerLeaf();
    o.integrate_color = true;
    const TsdfVolume vol = FuseColoredSphere(o, 2);
    constexpr std::size_t kVoxels = openvdb::FloatTree::LeafNodeType::SIZE;
    using ColorLeaf = ColorGrid::TreeType::LeafNodeType;
    EXPECT_EQ(vol.BytesPerLeaf(), without + sizeof(ColorLeaf) + 4 * kVoxels);
    EXPECT_EQ(vol.BytesPerLeaf(), without * 3 / 2);  // three 4-byte grids of one topology
    const VolumeStats s = vol.Stats();
    EXPECT_EQ(s.bytes, vol.tsdf().memUsage() + vol.weight().memUsage() + vol.color()->memUsage());
    EXPECT_EQ(vol.color()->memUsage(), vol.weight().memUsage());
}

TEST(DepthRangePyramid, QueriesBoundTheUsableDepthOfEveryRectangle) {
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> depth(0.2f, 5.f), unit(0.f, 1.f);
    DepthImage d(23, 37);
    for (int v = 0; v < d.rows; ++v) {
        for (int u = 0; u < d.cols; ++u) {
            const float r = unit(rng);
            d(v, u) = r < 0.1f ? 0.f : r < 0.15f ? std::numeric_limits<float>::quiet_NaN() : depth(rng);
        }
    }
    const float dmin = 0.5f, dmax = 4.f;
    internal::DepthRangePyramid pyr;
    for (int pass = 0; pass < 2; ++pass) {  // a rebuild reuses the buffers
        std::size_t usable = 0;
        for (int v = 0; v < d.rows; ++v) {
            for (int u = 0; u < d.cols; ++u) {
                const bool ok = d(v, u) >= dmin && d(v, u) <= dmax;
                usable += ok;
                const float expect = ok ? d(v, u) : -std::numeric_limits<float>::infinity();
                if (pass == 1) {
                    ASSERT_EQ(pyr.usable()[v * d.cols + u], expect);
                }
            }
        }
        EXPECT_EQ(pyr.Build(d, dmin, dmax), usable);
    }
    EXPECT_EQ(pyr.usable()[pyr.sentinel()], -std::numeric_limits<float>::infinity());
    std::uniform_int_distribution<int> uu(-3, d.cols + 2), vv(-3, d.rows + 2);
    for (int trial = 0; trial < 2000; ++trial) {
        int u0 = uu(rng), u1 = uu(rng), v0 = vv(rng), v1 = vv(rng);
        if (u0 > u1) std::swap(u0, u1);
        if (v0 > v1) std::swap(v0, v1);
        internal::DepthRange oracle;  // brute force over the clamped rectangle
        for (int v = std::max(v0, 0); v <= std::min(v1, d.rows - 1); ++v) {
            for (int u = std::max(u0, 0); u <= std::min(u1, d.cols - 1); ++u) {
                if (d(v, u) >= dmin && d(v, u) <= dmax) oracle.Add({d(v, u), d(v, u)});
            }
        }
        const internal::DepthRange q = pyr.Query(u0, v0, u1, v1);
        if (oracle.empty()) continue;
        ASSERT_FALSE(q.empty());
        EXPECT_LE(q.lo, oracle.lo);
        EXPECT_GE(q.hi, oracle.hi);
        EXPECT_GE(q.lo, dmin);
        EXPECT_LE(q.hi, dmax);
    }
    // Tile-aligned rectangles are exact.
    const internal::DepthRange q = pyr.Query(4, 4, 11, 7);
    internal::DepthRange oracle;
    for (int v = 4; v <= 7; ++v) {
        for (int u = 4; u <= 11; ++u) {
            if (d(v, u) >= dmin && d(v, u) <= dmax) oracle.Add({d(v, u), d(v, u)});
        }
    }
    EXPECT_EQ(q.lo, oracle.lo);
    EXPECT_EQ(q.hi, oracle.hi);
}

// The optimized kernel (band leaves from tile bounds, voxels skipped per column) against a slow
// oracle that tests every voxel of a box around the scene in double precision: one frame, so
// that every band voxel holds its first observation.
TEST(TsdfVolume, FirstFrameMatchesABruteForceOracle) {
    AnalyticScene scene = WallScene(2.2);
    scene.planes.push_back({Eigen::Vector3d(0.6, 0, -0.8).normalized(), -1.2});  // oblique
    scene.spheres.push_back({Eigen::Vector3d(0.1, 0.05, 1.1), 0.25});           // depth edges
    const auto K = testing::SmallCamera(160, 120);
    const Pose pose = LookAt(Eigen::Vector3d(0.05, -0.1, 0.02), Eigen::Vector3d(0.1, 0.02, 1.5));
    const DepthFrame f = Frame(scene, K, pose);
    const FusionOptions o = Options();
    TsdfVolume vol(o);
    vol.SetOrigin(Eigen::Vector3d::Zero());
    vol.Integrate(f);
    const double voxel = o.voxel_size_m, trunc = o.trunc_m();
    const Pose cam_from_world = pose.inverse();
    auto tacc = vol.tsdf().getConstAccessor();
    auto wacc = vol.weight().getConstAccessor();
    std::size_t expected = 0, missing = 0, wrong = 0, borderline = 0;
    // The box: the frustum up to the farthest depth plus the truncation.
    double zmax = 0;
    for (int v = 0; v < f.depth.rows; ++v) {
        for (int u = 0; u < f.depth.cols; ++u) zmax = std::max(zmax, double{f.depth(v, u)});
    }
    zmax += trunc;
    Eigen::Vector3d lo = pose.translation(), hi = lo;
    for (const double u : {-0.5, K.width - 0.5}) {
        for (const double v : {-0.5, K.height - 0.5}) {
            const Eigen::Vector3d q =
                    pose * Eigen::Vector3d((u - K.cx) / K.fx * zmax, (v - K.cy) / K.fy * zmax, zmax);
            lo = lo.cwiseMin(q);
            hi = hi.cwiseMax(q);
        }
    }
    const Eigen::Vector3i ilo = (lo / voxel).array().floor().cast<int>() - 1;
    const Eigen::Vector3i ihi = (hi / voxel).array().ceil().cast<int>() + 1;
    std::set<std::tuple<int, int, int>> oracle;
    for (int i = ilo.x(); i <= ihi.x(); ++i) {
        for (int j = ilo.y(); j <= ihi.y(); ++j) {
            for (int k = ilo.z(); k <= ihi.z(); ++k) {
                const Eigen::Vector3d p = cam_from_world * (Eigen::Vector3d(i, j, k) * voxel);
                if (p.z() <= 0) continue;
                const double uh = K.fx * p.x() / p.z() + K.cx + 0.5;
                const double vh = K.fy * p.y() / p.z() + K.cy + 0.5;
                if (uh < 0 || vh < 0 || uh >= K.width || vh >= K.height) continue;
                const float d = f.depth(static_cast<int>(vh), static_cast<int>(uh));
                if (!(d >= o.depth_min_m && d <= o.depth_max_m)) continue;
                const double sdf = d - p.z();
                if (sdf < -trunc || sdf > trunc) continue;
                // Float rounding may flip voxels within 1e-4 of a pixel edge or band end.
                const bool edge = std::abs(uh - std::round(uh)) < 1e-4 ||
                                  std::abs(vh - std::round(vh)) < 1e-4 ||
                                  trunc - std::abs(sdf) < 1e-5;
                oracle.insert({i, j, k});
                ++expected;
                const Coord c(i, j, k);
                if (wacc.getValue(c) != 1.f) {
                    (edge ? borderline : missing) += 1;
                } else if (std::abs(tacc.getValue(c) - sdf) > 1e-4) {
                    (edge ? borderline : wrong) += 1;
                }
            }
        }
    }
    EXPECT_GT(expected, 20000u);
    EXPECT_EQ(missing, 0u);
    EXPECT_EQ(wrong, 0u);
    EXPECT_LE(borderline, expected / 1000);
    // And nothing the oracle does not update is active (up to the same rounding).
    std::size_t extra = 0;
    for (auto it = vol.weight().cbeginValueOn(); it; ++it) {
        const Coord c = it.getCoord();
        extra += oracle.count({c.x(), c.y(), c.z()}) == 0;
    }
    EXPECT_LE(extra, expected / 1000);
}

TEST(TsdfVolume, CarvingUpdatesOnlyObservedVoxels) {
    const AnalyticScene scene = SphereScene();
    const auto K = testing::SmallCamera(200, 150);
    const auto poses = Orbit(scene.spheres[0].centre, 1.0, 6);
    auto run = [&](bool carve, std::size_t* carved) {
        FusionOptions o = Options();
        o.carve = carve;
        TsdfVolume v(o);
        for (const auto& p : poses) *carved += v.Integrate(Frame(scene, K, p)).voxels_carved;
        return v;
    };
    std::size_t carved_plain = 0, carved = 0;
    const TsdfVolume plain = run(false, &carved_plain), carving = run(true, &carved);
    EXPECT_EQ(carved_plain, 0u);
    EXPECT_GT(carved, 0u);
    // Carving changes values, never topology: the same leaves and the same active voxels.
    EXPECT_EQ(plain.Stats().leaves, carving.Stats().leaves);
    const auto a = Dump(plain), b = Dump(carving);
    ASSERT_EQ(a.size(), b.size());
    std::size_t differ = 0;
    for (auto ia = a.begin(), ib = b.begin(); ia != a.end(); ++ia, ++ib) {
        ASSERT_EQ(ia->first, ib->first);
        differ += ia->second != ib->second;
    }
    EXPECT_GT(differ, 0u);
}

TEST(TsdfVolume, BadInputThrowsAndEmptyInputDoesNoHarm) {
    FusionOptions bad = Options();
    bad.voxel_size_m = 0;
    EXPECT_THROW(TsdfVolume{bad}, InvalidArgument);
    bad = Options();
    bad.depth_max_m = 0.4f;
    EXPECT_THROW(TsdfVolume{bad}, InvalidArgument);
    bad = Options();
    bad.trunc_voxels = 0.5f;
    EXPECT_THROW(TsdfVolume{bad}, InvalidArgument);

    TsdfVolume vol(Options());
    DepthFrame f;
    f.K = testing::SmallCamera();
    f.depth = DepthImage(10, 10, 1.f);
    EXPECT_THROW(vol.Integrate(f), InvalidArgument);  // size mismatch
    f.depth = DepthImage(f.K.height, f.K.width, 0.f);
    const auto s0 = vol.Integrate(f);                  // all invalid
    EXPECT_EQ(s0.valid_pixels, 0u);
    f.depth.setTo(std::numeric_limits<float>::quiet_NaN());
    vol.Integrate(f);
    f.depth.setTo(-1.f);
    vol.Integrate(f);
    f.depth.setTo(std::numeric_limits<float>::infinity());
    vol.Integrate(f);
    EXPECT_EQ(vol.Stats().leaves, 0u);
    EXPECT_TRUE(ExtractMesh(vol).empty());
    f.world_from_cam.linear() *= 2;
    EXPECT_THROW(vol.Integrate(f), InvalidArgument);
    EXPECT_THROW(vol.SetOrigin(Eigen::Vector3d::Zero()), InvalidArgument);

    // A colour image over 4 GiB (the kernel's pixel offsets are 32-bit): a header over a small
    // buffer, refused before any pixel is read.
    FusionOptions with_color = Options();
    with_color.integrate_color = true;
    TsdfVolume cvol(with_color);
    f.world_from_cam = Pose::Identity();
    f.depth.setTo(1.f);
    std::vector<cv::Vec3b> pixels(16);
    ColorFrame huge;
    huge.K = {30000.f, 30000.f, 20000.f, 20000.f, 40000, 40000};
    huge.image = ColorImage(40000, 40000, pixels.data());
    EXPECT_THROW(cvol.Integrate(f, &huge), InvalidArgument);
    EXPECT_EQ(cvol.frames_integrated(), 0u);

    // A depth image 2^15 pixels wide (the kernel's pixel coordinates are 16-bit): refused with
    // the size in the message, before any pixel is read.
    std::vector<float> depths(16, 1.f);
    DepthFrame wide;
    wide.K = {30000.f, 30000.f, 16384.f, 0.f, 1 << 15, 1};
    wide.depth = DepthImage(1, 1 << 15, depths.data());
    try {
        cvol.Integrate(wide);
        ADD_FAILURE() << "a 32768-pixel-wide depth image was accepted";
    } catch (const InvalidArgument& e) {
        EXPECT_NE(std::string(e.what()).find("32768x1"), std::string::npos) << e.what();
    }
    EXPECT_EQ(cvol.frames_integrated(), 0u);
}

// The memory cap: kError refuses the frame that would cross it and leaves the volume exactly as
// it was; kFreeze keeps refining the existing leaves and allocates none; both hold the cap.
TEST(TsdfVolume, MemoryCapErrorLeavesTheVolumeUnchanged) {
    const AnalyticScene scene = SphereScene();
    const auto K = testing::SmallCamera();
    const auto poses = Orbit(scene.spheres[0].centre, 1.0, 6);
    TsdfVolume probe(Options());
    probe.Integrate(Frame(scene, K, poses[0]));
    const std::size_t first = probe.Stats().leaves;
    ASSERT_GT(first, 10u);

    FusionOptions o = Options();
    o.max_voxels = (first + 2) * 512;  // room for the first frame only
    TsdfVolume v(o);
    EXPECT_EQ(v.MaxLeaves(), first + 2);
    v.Integrate(Frame(scene, K, poses[0]));
    const auto before = Dump(v);
    const TriangleMesh mesh_before = ExtractMesh(v);
    const std::size_t frames_before = v.frames_integrated();
    try {
        v.Integrate(Frame(scene, K, poses[2]));  // 120 degrees round: needs many new leaves
        FAIL() << "no ResourceLimit";
    } catch (const ResourceLimit& e) {
        EXPECT_NE(std::string(e.what()).find("max_voxels"), std::string::npos) << e.what();
    }
    EXPECT_TRUE(Dump(v) == before);
    EXPECT_EQ(v.frames_integrated(), frames_before);
    EXPECT_EQ(ExtractMesh(v).vertices.size(), mesh_before.vertices.size());
    // The same view again needs no new leaf: still accepted.
    EXPECT_EQ(v.Integrate(Frame(scene, K, poses[0])).leaves_allocated, 0u);
}

TEST(TsdfVolume, MemoryCapFreezeRefinesExistingLeavesOnly) {
    const AnalyticScene scene = SphereScene();
    const auto K = testing::SmallCamera();
    const auto poses = Orbit(scene.spheres[0].centre, 1.0, 6);
    FusionOptions o = Options();
    TsdfVolume probe(o);
    probe.Integrate(Frame(scene, K, poses[0]));
    const std::size_t first = probe.Stats().leaves;

    o.on_limit = LimitPolicy::kFreeze;
    o.max_bytes = first * probe.BytesPerLeaf();  // exactly the first frame's leaves
    TsdfVolume v(o);
    EXPECT_EQ(v.MaxLeaves(), first);
    v.Integrate(Frame(scene, K, poses[0]));
    ASSERT_EQ(v.Stats().leaves, first);
    const auto before = Dump(v);
    const IntegrationStats st = v.Integrate(Frame(scene, K, poses[1]));
    EXPECT_GT(st.leaves_refused, 0u);
    EXPECT_EQ(st.leaves_allocated, 0u);
    EXPECT_GT(st.voxels_updated, 0u);  // the overlap with the first view is still fused
    EXPECT_EQ(v.Stats().leaves, first);
    const auto after = Dump(v);
    std::size_t changed = 0;
    for (const auto& [k, val] : after) changed += !before.count(k) || before.at(k) != val;
    EXPECT_GT(changed, 0u);
    // Without a cap the same two frames allocate more: the cap did bind.
    TsdfVolume free_volume(Options());
    free_volume.Integrate(Frame(scene, K, poses[0]));
    free_volume.Integrate(Frame(scene, K, poses[1]));
    EXPECT_GT(free_volume.Stats().leaves, first);
}

TEST(TsdfVolume, MemoryCapOptionsAreValidated) {
    EXPECT_EQ(ParseLimitPolicy("error"), LimitPolicy::kError);
    EXPECT_EQ(ParseLimitPolicy("freeze"), LimitPolicy::kFreeze);
    EXPECT_THROW(ParseLimitPolicy("prune"), InvalidArgument);
    FusionOptions o = Options();
    o.on_limit = static_cast<LimitPolicy>(7);
    EXPECT_THROW(o.Validate(), InvalidArgument);
    TsdfVolume none(Options());
    EXPECT_EQ(none.MaxLeaves(), std::numeric_limits<std::size_t>::max());
    FusionOptions tiny = Options();
    tiny.max_voxels = 100;  // less than one leaf: nothing can be allocated
    TsdfVolume v(tiny);
    EXPECT_EQ(v.MaxLeaves(), 0u);
    const AnalyticScene scene = SphereScene();
    EXPECT_THROW(v.Integrate(Frame(scene, testing::SmallCamera(),
                                   LookAt(Eigen::Vector3d::Zero(), scene.spheres[0].centre))),
                 ResourceLimit);
    EXPECT_EQ(v.Stats().leaves, 0u);
    EXPECT_EQ(v.frames_integrated(), 0u);
}

}  // namespace
}  // namespace vantage
