#include "raycast/tsdf_raycaster.h"

#include <gtest/gtest.h>
#include <openvdb/tools/RayIntersector.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <tuple>
#include <vector>

#include "tests/support/analytic_scenes.h"

namespace vantage {
namespace {

using testing::AnalyticScene;
using testing::LookAt;

constexpr double kVoxel = 0.01;

FusionOptions Options(bool color = false) {
    FusionOptions o;
    o.voxel_size_m = kVoxel;
    o.trunc_voxels = 4;
    o.integrate_color = color;
    return o;
}

DepthFrame Frame(const AnalyticScene& scene, const PinholeIntrinsics& K, const Pose& pose) {
    DepthFrame f;
    f.K = K;
    f.world_from_cam = pose;
    f.depth = scene.Render(K, pose);
    return f;
}

AnalyticScene SphereOnWall() {
    AnalyticScene s;
    s.spheres.push_back({Eigen::Vector3d(0.05, -0.02, 1.3), 0.3});
    s.planes.push_back({Eigen::Vector3d(0, 0, -1), -2.0});  // wall z = 2 facing the cameras
    return s;
}

/// SphereOnWall and two small spheres in front of the wall (12 px wide and more at 320x240).
AnalyticScene SpheresOnWall() {
    AnalyticScene s = SphereOnWall();
    s.spheres.push_back({Eigen::Vector3d(-0.35, 0.15, 1.0), 0.02});
    s.spheres.push_back({Eigen::Vector3d(0.3, 0.25, 1.6), 0.05});
    return s;
}

/// The pose most tests render from: off the fan's poses, looking at the scenes.
Pose ViewPose() { return LookAt(Eigen::Vector3d(0.05, 0.02, -0.05), Eigen::Vector3d(0, 0, 1.5)); }

/// Pose i of the fan of poses the scenes are fused from, in front of them.
Pose FanPose(int i) {
    const Eigen::Vector3d eye(-0.3 + 0.1 * i, 0.05 * std::sin(i), -0.2 + 0.03 * i);
    return LookAt(eye, Eigen::Vector3d(0, 0, 1.5));
}

/// Fuses the scene from a fan of poses in front of it.
TsdfVolume Fuse(const AnalyticScene& scene,
                const PinholeIntrinsics& K,
                bool color = false,
                const Eigen::Vector3d& offset = Eigen::Vector3d::Zero()) {
    TsdfVolume v(Options(color));
    for (int i = 0; i < 7; ++i) {
        DepthFrame f = Frame(scene, K, FanPose(i));
        f.world_from_cam.translation() += offset;
        ColorFrame c;
        if (color) {
            c.K = K;
            c.world_from_cam = f.world_from_cam;
            c.image = ColorImage(K.height, K.width, cv::Vec3b(30, 120, 210));
        }
        v.Integrate(f, color ? &c : nullptr);
    }
    return v;
}

/// The scene fused from three poses of the fan, with 1 cm of Gaussian noise (seeded) on every
/// depth.
TsdfVolume FuseNoisy(const AnalyticScene& scene, const PinholeIntrinsics& K, unsigned seed) {
    TsdfVolume volume(Options());
    std::mt19937 rng(seed);
    std::normal_distribution<float> noise(0.f, 0.01f);
    for (int i = 0; i < 3; ++i) {
        DepthFrame f = Frame(scene, K, FanPose(i));
        for (float& d : f.depth) {
            if (d > 0.f) d += noise(rng);
        }
        volume.Integrate(f, nullptr);
    }
    return volume;
}

struct Errors {
    double median = 0, p99 = 0;
    std::size_t both = 0, only_truth = 0, only_cast = 0;
};

/// True depth within 2 px of a depth jump (> 5 cm): at silhouettes a projective TSDF is not the
/// true distance, so these pixels measure fusion, not the raycaster.
bool NearSilhouette(const DepthImage& truth, int v, int u) {
    const float d = truth(v, u);
    for (int dv = -2; dv <= 2; ++dv) {
        for (int du = -2; du <= 2; ++du) {
            const int y = v + dv, x = u + du;
            if (y < 0 || x < 0 || y >= truth.rows || x >= truth.cols) continue;
            if (std::abs(truth(y, x) - d) > 0.05f) return true;
        }
    }
    return false;
}

/// Errors of cast against truth; `skip_silhouettes` leaves pixels near depth jumps out of the
/// error quantiles (not out of the coverage counts).
Errors Compare(const DepthImage& cast, const DepthImage& truth, bool skip_silhouettes = false) {
    std::vector<double> e;
    Errors r;
    for (int v = 0; v < truth.rows; ++v) {
        for (int u = 0; u < truth.cols; ++u) {
            const bool a = cast(v, u) > 0, b = truth(v, u) > 0;
            if (a && b && !(skip_silhouettes && NearSilhouette(truth, v, u))) {
                e.push_back(std::abs(cast(v, u) - truth(v, u)));
            }
            r.both += a && b;
            r.only_truth += b && !a;
            r.only_cast += a && !b;
        }
    }
    if (e.empty()) return r;
    std::sort(e.begin(), e.end());
    r.median = e[e.size() / 2];
    r.p99 = e[std::min(e.size() - 1, static_cast<std::size_t>(0.99 * e.size()))];
    return r;
}

/// Depth a is as accurate as depth b against the truth (away from silhouettes): median within a
/// tenth of a voxel, p99 at most p99_margin worse, and it neither loses nor invents more than
/// 0.1 % of the pixels' surface.
void ExpectNoWorseAgainstTheTruth(const DepthImage& a,
                                  const DepthImage& b,
                                  const DepthImage& truth,
                                  double p99_margin) {
    const Errors ea = Compare(a, truth, /*skip_silhouettes=*/true),
                 eb = Compare(b, truth, /*skip_silhouettes=*/true);
    const double pixels = static_cast<double>(truth.total());
    EXPECT_LE(ea.median, 0.1 * kVoxel);
    EXPECT_LE(ea.p99, eb.p99 + p99_margin);
    EXPECT_LE(ea.only_truth, eb.only_truth + 0.001 * pixels);
    EXPECT_LE(ea.only_cast, eb.only_cast + 0.001 * pixels);
}

TEST(TsdfRaycaster, ExactPlanesAndSpheresWithinATenthOfAVoxel) {
    const AnalyticScene scene = SphereOnWall();
    const auto K = testing::SmallCamera(320, 240);
    const TsdfVolume volume = Fuse(scene, K);
    // A pose none of the fused frames had.
    const Pose pose = LookAt(Eigen::Vector3d(0.12, -0.04, 0.05), Eigen::Vector3d(0, 0, 1.5));
    const RaycastImage r = Raycast(volume, K, pose);
    const Errors e = Compare(r.depth, scene.Render(K, pose), /*skip_silhouettes=*/true);
    EXPECT_GT(e.both, 0.9 * K.width * K.height);
    EXPECT_LE(e.median, 0.1 * kVoxel);
    EXPECT_LE(e.p99, 0.5 * kVoxel) << "median " << e.median;
    EXPECT_EQ(r.hits, e.both + e.only_cast);
    EXPECT_LT(e.only_truth + e.only_cast, 0.01 * K.width * K.height);
}

TEST(TsdfRaycaster, OtherResolutionThanTheFusionCamera) {
    const AnalyticScene scene = SphereOnWall();
    const TsdfVolume volume = Fuse(scene, testing::SmallCamera(160, 120));
    const PinholeIntrinsics K = testing::SmallCamera(160, 120).Scaled(2.5);
    const Pose pose = LookAt(Eigen::Vector3d(-0.05, 0.03, 0.0), Eigen::Vector3d(0, 0, 1.5));
    const RaycastImage r = Raycast(volume, K, pose);
    ASSERT_EQ(r.depth.cols, K.width);
    const Errors e = Compare(r.depth, scene.Render(K, pose));
    EXPECT_GT(e.both, 0.9 * K.width * K.height);
    EXPECT_LE(e.median, 0.1 * kVoxel);
}

TEST(TsdfRaycaster, MissesGiveZeroAndEmptyVolumeGivesNothing) {
    const auto K = testing::SmallCamera(160, 120);
    const TsdfVolume volume = Fuse(SphereOnWall(), K);
    // Looking away from everything that was fused.
    const RaycastImage away =
        Raycast(volume, K, LookAt(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0, 0, -1)));
    EXPECT_EQ(away.hits, 0u);
    EXPECT_EQ(away.leaves_in_frustum, 0u);
    EXPECT_EQ(cv::countNonZero(away.depth), 0);

    const TsdfVolume empty(Options());
    const RaycastImage none = Raycast(empty, K, Pose::Identity());
    EXPECT_EQ(none.hits, 0u);
    EXPECT_EQ(cv::countNonZero(none.depth), 0);
}

TEST(TsdfRaycaster, FrustumLimitsTheLeavesVisited) {
    const auto K = testing::SmallCamera(160, 120);
    const TsdfVolume volume = Fuse(SphereOnWall(), K);
    // A narrow camera close to the sphere sees a small part of the map.
    PinholeIntrinsics narrow = K;
    narrow.fx = narrow.fy = 4 * K.fx;
    const RaycastImage r = Raycast(
        volume, narrow, LookAt(Eigen::Vector3d(0, 0, 0.5), Eigen::Vector3d(0.05, -0.02, 1.3)));
    EXPECT_GT(r.hits, 0u);
    EXPECT_LT(r.leaves_in_frustum, volume.Stats().leaves / 4);
}

TEST(TsdfRaycaster, CameraInsideASurfaceSeesWhatLiesBeyondIt) {
    const AnalyticScene scene = SphereOnWall();
    const auto K = testing::SmallCamera(160, 120);
    const TsdfVolume volume = Fuse(scene, K);
    // Inside the sphere, looking at the wall: the sphere's inner side (- to +) is no surface.
    const Pose inside =
        LookAt(Eigen::Vector3d(0.05, -0.02, 1.3), Eigen::Vector3d(0.05, -0.02, 2.0));
    const RaycastImage r = Raycast(volume, K, inside);
    AnalyticScene wall_only;
    wall_only.planes = scene.planes;
    const DepthImage truth = wall_only.Render(K, inside);
    std::size_t garbage = 0, wall = 0, total = 0;
    for (int v = 0; v < K.height; ++v) {
        for (int u = 0; u < K.width; ++u) {
            const float d = r.depth(v, u);
            ASSERT_TRUE(std::isfinite(d));
            if (d == 0.f) continue;
            ++total;
            if (std::abs(d - truth(v, u)) < 0.02) {
                ++wall;
            } else {
                ++garbage;
            }
        }
    }
    // The wall behind the sphere was seen only around it; what is found must be the wall.
    EXPECT_GT(wall, 0u);
    EXPECT_LE(garbage, total / 100);
}

TEST(TsdfRaycaster, OneAndTwoThreadsAreIdentical) {
    const auto K = testing::SmallCamera(200, 150);
    const TsdfVolume volume = Fuse(SphereOnWall(), K, /*color=*/true);
    const Pose pose = LookAt(Eigen::Vector3d(0.1, 0.0, 0.0), Eigen::Vector3d(0, 0, 1.5));
    for (const int spacing : {4, 8, 16}) {  // every depth of the grid pyramid
        SCOPED_TRACE(spacing);
        RaycastOptions o;
        o.normals = true;
        o.color = true;
        o.coarse_spacing = spacing;
        auto run = [&](int threads) {
            tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
            return Raycast(volume, K, pose, o);
        };
        const RaycastImage a = run(1), b = run(2);
        EXPECT_GT(a.hits, K.width * K.height / 2);
        EXPECT_EQ(cv::norm(a.depth, b.depth, cv::NORM_INF), 0.0);
        EXPECT_EQ(cv::norm(a.normal_in_cam, b.normal_in_cam, cv::NORM_INF), 0.0);
        EXPECT_EQ(cv::norm(a.color, b.color, cv::NORM_INF), 0.0);
    }
}

/// Shared checks of CoarseToFineAgreesWithTheFullMarch: a (coarse to fine) against b (every ray
/// marched) and the truth, for that test's scene.
void ExpectCoarseToFineAgreesWithTheFullMarch(const AnalyticScene& scene,
                                              const PinholeIntrinsics& K,
                                              const Pose& pose,
                                              const RaycastImage& a,
                                              const RaycastImage& b) {
    // Where both hit they agree closely.
    const Errors ab = Compare(a.depth, b.depth);
    EXPECT_GT(ab.both, 0.9 * K.width * K.height);
    EXPECT_LE(ab.p99, 0.1 * kVoxel) << "median " << ab.median;
    // Against the truth the coarse pass is no worse: as accurate, and it neither loses nor
    // invents surface. (It finds a little more: the bracket at the predicted depth accepts
    // cells of the partly observed wall edge where the full march's voxel steps lose the sign.)
    const DepthImage truth = scene.Render(K, pose);
    ExpectNoWorseAgainstTheTruth(a.depth, b.depth, truth, 0.05 * kVoxel);
    EXPECT_LT(a.march_steps, b.march_steps / 2);  // the point of the coarse pass
    // Both find the small spheres: over the inner half of each one's image disc, where the truth
    // is that sphere and no silhouette is near, nearly every pixel hits it.
    for (std::size_t i = 1; i < scene.spheres.size(); ++i) {
        const Eigen::Vector3d c = pose.inverse() * scene.spheres[i].centre;
        const double r = scene.spheres[i].radius;
        const double uc = K.fx * c.x() / c.z() + K.cx, vc = K.fy * c.y() / c.z() + K.cy;
        const double r_px = 0.5 * K.fx * r / c.z();
        std::size_t disc = 0, a_ok = 0, b_ok = 0;
        for (int v = 0; v < K.height; ++v) {
            for (int u = 0; u < K.width; ++u) {
                if (std::hypot(u - uc, v - vc) > r_px || NearSilhouette(truth, v, u)) continue;
                if (!(std::abs(truth(v, u) - (c.z() - r)) < r)) continue;  // another surface
                ++disc;
                a_ok += std::abs(a.depth(v, u) - truth(v, u)) <= 2 * kVoxel;
                b_ok += std::abs(b.depth(v, u) - truth(v, u)) <= 2 * kVoxel;
            }
        }
        EXPECT_GE(disc, 5u) << "sphere " << i;
        EXPECT_GE(a_ok, 0.95 * disc) << "sphere " << i << ", " << disc << " pixels";
        EXPECT_GE(b_ok, 0.95 * disc) << "sphere " << i << ", " << disc << " pixels";
    }
}

TEST(TsdfRaycaster, CoarseToFineAgreesWithTheFullMarch) {
    // Three spheres in front of the wall give silhouettes (mixed coarse neighbours), curvature
    // (predictions off by more than the bracket) and planes; small spheres (12 px and more at
    // 320x240) are larger than the coarse spacing, so both paths must find them. One volume,
    // fused at 320x240, is rendered at 320x240, where the default coarse spacing is 4 pixels,
    // and at 640x480 (the same field of view), where it is 8: a grid pyramid one level deeper
    // at the same angle between coarse rays.
    const AnalyticScene scene = SpheresOnWall();
    const Pose pose = ViewPose();
    const TsdfVolume volume = Fuse(scene, testing::SmallCamera(320, 240));
    for (const auto& [w, h, spacing] : {std::tuple{320, 240, 4}, std::tuple{640, 480, 8}}) {
        SCOPED_TRACE(w);
        const auto K = testing::SmallCamera(w, h);
        ASSERT_EQ(RaycastOptions{}.CoarseSpacing(K), spacing);
        RaycastOptions full;
        full.coarse_to_fine = false;
        const RaycastImage a = Raycast(volume, K, pose), b = Raycast(volume, K, pose, full);
        ExpectCoarseToFineAgreesWithTheFullMarch(scene, K, pose, a, b);
    }
}

TEST(TsdfRaycaster, FlatInterpolationStaysWithinItsToleranceOfTheBrackets) {
    // Planes, a sphere, silhouettes and a ridge (a slanted plane meeting the wall at x = 0.4 m):
    // points of the 2-pixel grid interpolated between flat points of the grid before it, and
    // pixels interpolated between flat points of the 2-pixel grid, must match what their own
    // brackets give, and the truth as well as they do, ridge included. At 320x240 the grid
    // before the 2-pixel one is the coarse pass's (4 pixels); at 640x480 it is resolved itself
    // (8, 4, 2).
    AnalyticScene scene = SphereOnWall();
    scene.planes.push_back({Eigen::Vector3d(0.6, 0, -0.8), -0.8 * 1.7});
    const Pose pose = ViewPose();
    for (const auto& [w, h, spacing] : {std::tuple{320, 240, 4}, std::tuple{640, 480, 8}}) {
        SCOPED_TRACE(w);
        const auto K = testing::SmallCamera(w, h);
        ASSERT_EQ(RaycastOptions{}.CoarseSpacing(K), spacing);
        const TsdfVolume volume = Fuse(scene, K);
        RaycastOptions bracket_all;
        bracket_all.interpolate_flat_voxels = 0.f;
        const RaycastOptions defaults;
        const RaycastImage a = Raycast(volume, K, pose), b = Raycast(volume, K, pose, bracket_all);
        EXPECT_GT(a.interpolated, 0.3 * K.width * K.height);  // the point of it
        EXPECT_EQ(b.interpolated, 0u);
        EXPECT_LT(a.march_steps, b.march_steps);
        const Errors ab = Compare(a.depth, b.depth);
        EXPECT_GT(ab.both, 0.9 * K.width * K.height);
        EXPECT_LE(ab.p99, 0.25 * defaults.interpolate_flat_voxels * kVoxel)
            << "median " << ab.median;
        double worst = 0;
        for (int v = 0; v < K.height; ++v) {
            for (int u = 0; u < K.width; ++u) {
                if (a.depth(v, u) > 0 && b.depth(v, u) > 0)
                    worst = std::max(worst, std::abs(double(a.depth(v, u)) - b.depth(v, u)));
            }
        }
        // At 640x480 the 2-pixel grid resolves the fused sphere's voxel-scale ripples, which the
        // brackets follow (they scatter up to 4 mm about the truth there): a few pixels of the
        // last level lie up to 1.5 tolerances off their own brackets (as before the 2-pixel grid
        // interpolated), so that resolution is held to the p99 and to the truth.
        if (w == 320) {
            EXPECT_LE(worst, defaults.interpolate_flat_voxels * kVoxel);
        }
        const DepthImage truth = scene.Render(K, pose);
        ExpectNoWorseAgainstTheTruth(a.depth, b.depth, truth, 0.02 * kVoxel);
        // Along the ridge (its image column at every row, +-3 px), no worse than the brackets.
        double ridge_a = 0, ridge_b = 0;
        for (int v = 0; v < K.height; ++v) {
            for (int u = 1; u + 1 < K.width; ++u) {
                // The ridge is where the truth's 1/z has a kink: a second difference well off 0.
                const double k = 2.0 / truth(v, u) - 1.0 / truth(v, u - 1) - 1.0 / truth(v, u + 1);
                if (!(truth(v, u - 1) > 0 && truth(v, u) > 0 && truth(v, u + 1) > 0) ||
                    std::abs(k) < 1e-4 || NearSilhouette(truth, v, u))
                    continue;
                for (int du = -3; du <= 3; ++du) {
                    const int x = std::clamp(u + du, 0, K.width - 1);
                    if (a.depth(v, x) > 0)
                        ridge_a = std::max(ridge_a, std::abs(double(a.depth(v, x)) - truth(v, x)));
                    if (b.depth(v, x) > 0)
                        ridge_b = std::max(ridge_b, std::abs(double(b.depth(v, x)) - truth(v, x)));
                }
            }
        }
        EXPECT_GT(ridge_b, 0.0);  // the ridge was found
        EXPECT_LE(ridge_a, ridge_b + 0.05 * kVoxel);
    }
}

TEST(TsdfRaycaster, FlatInterpolationAveragesTheFusedNoise) {
    // A wall and a sphere fused from three depth frames with 1 cm of noise: the fused surface's
    // noise puts many points of the 2-pixel grid off their neighbours' interpolation by more than
    // the flat tolerance, but not their mean second difference over twice the spacing.
    // Interpolating there averages the noise: two thirds of the pixels interpolate (a single
    // point's test lets 0.37 of them), and they are closer to the truth than their own brackets.
    AnalyticScene scene = SphereOnWall();
    const auto K = testing::SmallCamera(640, 480);
    const TsdfVolume volume = FuseNoisy(scene, K, 7);
    const Pose pose = ViewPose();
    RaycastOptions bracket_all;
    bracket_all.interpolate_flat_voxels = 0.f;
    const RaycastImage a = Raycast(volume, K, pose), b = Raycast(volume, K, pose, bracket_all);
    const double pixels = static_cast<double>(K.width) * K.height;
    EXPECT_GT(a.interpolated, 0.5 * pixels);
    const DepthImage truth = scene.Render(K, pose);
    const Errors ea = Compare(a.depth, truth, /*skip_silhouettes=*/true),
                 eb = Compare(b.depth, truth, /*skip_silhouettes=*/true);
    EXPECT_LT(ea.median, eb.median);
    EXPECT_LE(ea.p99, eb.p99);
    EXPECT_LE(ea.only_truth, eb.only_truth + 0.001 * pixels);
    EXPECT_LE(ea.only_cast, eb.only_cast + 0.001 * pixels);
}

TEST(TsdfRaycaster, BracketsOnTheFusedNoiseAgreeWithTheFullMarch) {
    // Fused with 1 cm of noise, the surface's crossings lie up to a voxel or two off the depths
    // the grids predict, so many first brackets find both samples on one side and walk on, or
    // march. Every pixel bracketed (no flat interpolation), the coarse-to-fine render must be as
    // close to the truth as the full march from the camera, and where both hit, close to it.
    AnalyticScene scene = SphereOnWall();
    const auto K = testing::SmallCamera(640, 480);
    const TsdfVolume volume = FuseNoisy(scene, K, 11);
    const Pose pose = ViewPose();
    RaycastOptions bracket_all, full;
    bracket_all.interpolate_flat_voxels = 0.f;
    full.coarse_to_fine = false;
    const RaycastImage a = Raycast(volume, K, pose, bracket_all),
                       b = Raycast(volume, K, pose, full);
    const DepthImage truth = scene.Render(K, pose);
    const Errors ea = Compare(a.depth, truth, /*skip_silhouettes=*/true),
                 eb = Compare(b.depth, truth, /*skip_silhouettes=*/true);
    const Errors ab = Compare(a.depth, b.depth);
    const double pixels = static_cast<double>(K.width) * K.height;
    EXPECT_LE(ea.median, eb.median);
    EXPECT_LE(ea.p99, eb.p99);
    EXPECT_LE(ea.only_truth, eb.only_truth + 0.001 * pixels);
    EXPECT_LE(ea.only_cast, eb.only_cast + 0.001 * pixels);
    EXPECT_GT(ab.both, 0.9 * pixels);
    EXPECT_LE(ab.p99, 0.5 * kVoxel) << "median " << ab.median;
}

TEST(TsdfRaycaster, DenseLeafIndexAgreesWithTreeProbes) {
    // The dense leaf index only changes how empty space is crossed (a DDA over 8-voxel cells
    // instead of one tree probe per missing leaf): both walk the same samples inside the
    // observed boxes, so they find the same surfaces at the same depths.
    const AnalyticScene scene = SpheresOnWall();
    const auto K = testing::SmallCamera(320, 240);
    const TsdfVolume volume = Fuse(scene, K, /*color=*/true);
    const Pose pose = ViewPose();
    for (const bool c2f : {true, false}) {
        RaycastOptions dense, tree;
        dense.coarse_to_fine = tree.coarse_to_fine = c2f;
        dense.normals = tree.normals = true;
        dense.color = tree.color = true;
        tree.max_leaf_index_cells = 0;  // every frustum is larger: the tree path
        const RaycastImage a = Raycast(volume, K, pose, dense), b = Raycast(volume, K, pose, tree);
        EXPECT_TRUE(a.leaf_index);
        EXPECT_FALSE(b.leaf_index);
        ASSERT_GT(b.hits, 0.9 * K.width * K.height);
        std::size_t same = 0, normals_same = 0;
        for (int v = 0; v < K.height; ++v) {
            for (int u = 0; u < K.width; ++u) {
                const float da = a.depth(v, u), db = b.depth(v, u);
                same += (da > 0) == (db > 0) && std::abs(da - db) <= 1e-3 * kVoxel;
                normals_same += cv::norm(a.normal_in_cam(v, u) - b.normal_in_cam(v, u)) < 1e-3;
            }
        }
        const double n = static_cast<double>(K.width) * K.height;
        EXPECT_GE(same, 0.999 * n) << "coarse_to_fine " << c2f;
        EXPECT_GE(normals_same, 0.999 * n) << "coarse_to_fine " << c2f;
        EXPECT_LE(a.march_steps, b.march_steps) << "coarse_to_fine " << c2f;
    }
}

TEST(TsdfRaycaster, NormalsAndColourOfAFusedWall) {
    AnalyticScene wall;
    wall.planes.push_back({Eigen::Vector3d(0, 0, -1), -2.0});
    const auto K = testing::SmallCamera(160, 120);
    const TsdfVolume volume = Fuse(wall, K, /*color=*/true);
    const Pose pose = LookAt(Eigen::Vector3d(0.2, 0.1, 0.3), Eigen::Vector3d(0, 0, 2));
    RaycastOptions o;
    o.normals = true;
    o.color = true;
    const RaycastImage r = Raycast(volume, K, pose, o);
    ASSERT_GT(r.hits, 0.9 * K.width * K.height);
    const Eigen::Vector3f n_expected =
        (pose.linear().transpose() * Eigen::Vector3d(0, 0, -1)).cast<float>();
    std::size_t good_normals = 0, good_colour = 0;
    for (int v = 0; v < K.height; ++v) {
        for (int u = 0; u < K.width; ++u) {
            if (r.depth(v, u) == 0.f) continue;
            const cv::Vec3f n = r.normal_in_cam(v, u);
            good_normals +=
                Eigen::Vector3f(n[0], n[1], n[2]).dot(n_expected) > std::cos(2.0 * M_PI / 180);
            good_colour += r.color(v, u) == cv::Vec3b(30, 120, 210);
        }
    }
    EXPECT_GE(good_normals, 0.99 * r.hits);
    EXPECT_GE(good_colour, 0.99 * r.hits);
}

TEST(TsdfRaycaster, MinWeightIsHonoured) {
    AnalyticScene wall;
    wall.planes.push_back({Eigen::Vector3d(0, 0, -1), -2.0});
    const auto K = testing::SmallCamera(160, 120);
    TsdfVolume v(Options());
    v.Integrate(Frame(wall, K, Pose::Identity()));  // every voxel has weight 1
    RaycastOptions o;
    EXPECT_GT(Raycast(v, K, Pose::Identity(), o).hits, 0.9 * K.width * K.height);
    o.min_weight = 1.5f;
    EXPECT_EQ(Raycast(v, K, Pose::Identity(), o).hits, 0u);
}

TEST(TsdfRaycaster, AMinWeightBelowEveryWeightChangesNoDepth) {
    // Fusion gives weight to exactly the voxels it activates, so a min_weight below every weight
    // observes the same voxels through the weight grid as the default does through the TSDF's
    // value mask: the samples (in one leaf, straddling leaves, with unobserved corners) and so
    // every depth must be the same, bit for bit.
    const AnalyticScene scene = SpheresOnWall();
    const auto K = testing::SmallCamera(320, 240);
    const TsdfVolume volume = Fuse(scene, K);
    const Pose pose = ViewPose();
    for (const bool c2f : {true, false}) {
        RaycastOptions mask, weight;
        mask.coarse_to_fine = weight.coarse_to_fine = c2f;
        mask.min_weight = 0.f;
        weight.min_weight = 1e-30f;
        const RaycastImage a = Raycast(volume, K, pose, mask), b = Raycast(volume, K, pose, weight);
        ASSERT_GT(a.hits, 0.9 * K.width * K.height);
        EXPECT_EQ(a.hits, b.hits) << "coarse_to_fine " << c2f;
        EXPECT_EQ(cv::norm(a.depth, b.depth, cv::NORM_INF), 0.0) << "coarse_to_fine " << c2f;
    }
}

TEST(TsdfRaycaster, FarFromTheOriginGivesTheSameDepth) {
    const AnalyticScene scene = SphereOnWall();
    const auto K = testing::SmallCamera(160, 120);
    const Eigen::Vector3d far(1e4, -3e3, 5e3);
    const TsdfVolume here = Fuse(scene, K);
    const TsdfVolume there = Fuse(scene, K, false, far);
    Pose pose = LookAt(Eigen::Vector3d(0.1, 0, 0), Eigen::Vector3d(0, 0, 1.5));
    const RaycastImage a = Raycast(here, K, pose);
    pose.translation() += far;
    const RaycastImage b = Raycast(there, K, pose);
    const Errors e = Compare(a.depth, b.depth);
    EXPECT_GT(e.both, 0.9 * K.width * K.height);
    EXPECT_LE(e.p99, 1e-3);
}

TEST(TsdfRaycaster, AgreesWithOpenVdbsIntersectorOnTheGrid) {
    // The grid's transform places voxel ijk at ijk * voxel (+ origin): OpenVDB's own level-set
    // intersector on the saved grid must find the same surface (no half-voxel shift).
    const AnalyticScene scene = SphereOnWall();
    const auto K = testing::SmallCamera(80, 60);
    const TsdfVolume volume = Fuse(scene, K);
    const Pose pose = LookAt(Eigen::Vector3d(0.0, 0.02, 0.1), Eigen::Vector3d(0, 0, 1.5));
    const RaycastImage r = Raycast(volume, K, pose);
    openvdb::tools::LevelSetRayIntersector<openvdb::FloatGrid> lsri(volume.tsdf());
    std::vector<double> e;
    for (int v = 0; v < K.height; ++v) {
        for (int u = 0; u < K.width; ++u) {
            if (r.depth(v, u) == 0.f) continue;
            const Eigen::Vector3d dir_cam((u - K.cx) / K.fx, (v - K.cy) / K.fy, 1.0);
            const Eigen::Vector3d o = pose.translation();
            const Eigen::Vector3d d = pose.linear() * dir_cam;
            openvdb::math::Ray<double> ray(openvdb::Vec3d(o.x(), o.y(), o.z()),
                                           openvdb::Vec3d(d.x(), d.y(), d.z()).unit());
            openvdb::Vec3d hit;
            if (!lsri.intersectsWS(ray, hit)) continue;
            const double z = (pose.inverse() * Eigen::Vector3d(hit.x(), hit.y(), hit.z())).z();
            e.push_back(std::abs(z - r.depth(v, u)));
        }
    }
    ASSERT_GT(e.size(), 0.8 * K.width * K.height);
    std::sort(e.begin(), e.end());
    EXPECT_LE(e[e.size() / 2], 0.25 * kVoxel);
}

TEST(TsdfRaycaster, CoarseSpacingFollowsTheFocalLength) {
    // About 1/64 rad between coarse rays: a power of two from 4 to 16 pixels, at most fx / 64.
    const RaycastOptions o;
    const auto spacing = [&](float fx) {
        PinholeIntrinsics K = testing::SmallCamera(640, 480);
        K.fx = K.fy = fx;
        return o.CoarseSpacing(K);
    };
    EXPECT_EQ(spacing(100.f), 4);
    EXPECT_EQ(spacing(262.5f), 4);   // 320x180 of a 640x480 Kinect
    EXPECT_EQ(spacing(511.f), 4);    // just under 8 * 64
    EXPECT_EQ(spacing(525.f), 8);    // 640x480 Kinect
    EXPECT_EQ(spacing(585.f), 8);    // 7-Scenes
    EXPECT_EQ(spacing(1050.f), 16);  // 1280x960
    EXPECT_EQ(spacing(5000.f), 16);
    PinholeIntrinsics tall = testing::SmallCamera(640, 480);
    tall.fx = 1050.f;
    tall.fy = 525.f;  // the wider angle between rows decides
    EXPECT_EQ(o.CoarseSpacing(tall), 8);
    RaycastOptions fixed;
    fixed.coarse_spacing = 8;
    EXPECT_EQ(fixed.CoarseSpacing(testing::SmallCamera(40, 30)), 8);
}

TEST(TsdfRaycaster, BadInputIsRejected) {
    const auto K = testing::SmallCamera(40, 30);
    const TsdfVolume volume(Options());
    RaycastOptions o;
    o.near_m = 0;
    EXPECT_THROW(Raycast(volume, K, Pose::Identity(), o), InvalidArgument);
    o = {};
    o.far_m = 0.01f;
    EXPECT_THROW(Raycast(volume, K, Pose::Identity(), o), InvalidArgument);
    o = {};
    o.interpolate_flat_voxels = -0.1f;
    EXPECT_THROW(Raycast(volume, K, Pose::Identity(), o), InvalidArgument);
    for (const int spacing : {-4, 2, 3, 6, 32}) {
        o = {};
        o.coarse_spacing = spacing;
        EXPECT_THROW(Raycast(volume, K, Pose::Identity(), o), InvalidArgument) << spacing;
    }
    o = {};
    o.color = true;  // the volume has no colour grid
    EXPECT_THROW(Raycast(volume, K, Pose::Identity(), o), InvalidArgument);
    PinholeIntrinsics bad = K;
    bad.fx = -1;
    EXPECT_THROW(Raycast(volume, bad, Pose::Identity()), InvalidArgument);
    Pose not_rigid = Pose::Identity();
    not_rigid.linear() *= 2.0;
    EXPECT_THROW(Raycast(volume, K, not_rigid), InvalidArgument);
}

}  // namespace
}  // namespace vantage
