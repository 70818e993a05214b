#include "raycast/mesh_renderer.h"

#include <gtest/gtest.h>

#include <cmath>

#include "raycast/tsdf_raycaster.h"
#include "tests/support/analytic_scenes.h"

namespace vantage {
namespace {

using testing::AnalyticScene;
using testing::LookAt;

/// A square wall z = z_m in a frame placed at `origin` (world), two triangles; vertices are
/// stored relative to origin, as marching cubes stores them.
TriangleMesh Wall(double z_m,
                  double half,
                  const Eigen::Vector3d& origin = Eigen::Vector3d::Zero()) {
    TriangleMesh m;
    m.origin_m = origin;
    for (int i = 0; i < 4; ++i) {
        m.vertices.emplace_back((i & 1) ? half : -half, (i & 2) ? half : -half, z_m);
        m.colors.push_back({static_cast<std::uint8_t>(200), static_cast<std::uint8_t>(100),
                            static_cast<std::uint8_t>(50)});
    }
    m.triangles = {{0, 1, 2}, {1, 3, 2}};
    return m;
}

TEST(GlProjection, MapsPixelCentresToWindowCentres) {
    const PinholeIntrinsics K{500.f, 510.f, 317.2f, 243.9f, 640, 480};
    const Eigen::Matrix4f P = GlProjectionFromIntrinsics(K, 0.1f, 10.f);
    for (const auto& uvz : {Eigen::Vector3f(0, 0, 1), Eigen::Vector3f(639, 479, 3),
                            Eigen::Vector3f(100.25f, 7.5f, 0.1f), Eigen::Vector3f(320, 240, 10)}) {
        const Eigen::Vector3f p = K.Unproject(uvz.x(), uvz.y(), uvz.z());
        const Eigen::Vector4f clip = P * p.homogeneous();
        const float x_win = (clip.x() / clip.w() + 1) * 0.5f * K.width;
        const float y_win = (clip.y() / clip.w() + 1) * 0.5f * K.height;
        EXPECT_NEAR(x_win, uvz.x() + 0.5f, 1e-3);
        EXPECT_NEAR(y_win, uvz.y() + 0.5f, 1e-3);
    }
    // Near and far planes map to -1 and +1.
    const Eigen::Vector4f n = P * Eigen::Vector4f(0, 0, 0.1f, 1),
                          f = P * Eigen::Vector4f(0, 0, 10, 1);
    EXPECT_NEAR(n.z() / n.w(), -1.f, 1e-5);
    EXPECT_NEAR(f.z() / f.w(), 1.f, 1e-5);
    EXPECT_THROW(GlProjectionFromIntrinsics(K, 1.f, 0.5f), InvalidArgument);
}

TEST(MeshRenderer, TiltedWallHasExactDepthAndColour) {
    MeshRenderer r;
    const Eigen::Vector3d far_origin(5e3, -2e3, 1e4);  // vertices relative to a far origin
    r.SetMesh(Wall(2.0, 3.0, far_origin));
    const PinholeIntrinsics K = testing::SmallCamera(160, 120);
    const Pose pose = LookAt(Eigen::Vector3d(0.3, -0.2, 0.1), Eigen::Vector3d(0, 0, 2));
    Pose far_pose = pose;  // the same view of the wall, 10 km from the world origin
    far_pose.translation() += far_origin;
    const MeshRenderImage img = r.Render(K, far_pose);
    AnalyticScene truth;
    truth.planes.push_back({Eigen::Vector3d(0, 0, -1), -2.0});
    const DepthImage d = truth.Render(K, pose);
    double worst = 0;
    for (int v = 0; v < K.height; ++v) {
        for (int u = 0; u < K.width; ++u) {
            ASSERT_GT(img.depth(v, u), 0.f) << u << "," << v;
            worst = std::max(worst, std::abs(double(img.depth(v, u)) - d(v, u)));
            ASSERT_EQ(img.color(v, u), cv::Vec3b(50, 100, 200));  // BGR of RGB (200, 100, 50)
        }
    }
    EXPECT_LT(worst, 1e-4);  // 0.1 mm at ~2 m: interpolated z is exact up to float rounding
}

TEST(MeshRenderer, EmptyMeshAndMissesGiveZero) {
    MeshRenderer r;
    const PinholeIntrinsics K = testing::SmallCamera(64, 48);
    EXPECT_EQ(cv::countNonZero(r.Render(K, Pose::Identity()).depth), 0);
    r.SetMesh(Wall(2.0, 1.0));
    const MeshRenderImage away =
        r.Render(K, LookAt(Eigen::Vector3d::Zero(), Eigen::Vector3d(0, 0, -1)));
    EXPECT_EQ(cv::countNonZero(away.depth), 0);
    TriangleMesh bad = Wall(2.0, 1.0);
    bad.triangles.push_back({0, 1, 7});
    EXPECT_THROW(r.SetMesh(bad), InvalidArgument);
    MeshRenderOptions o;
    o.far_m = 0.01f;
    EXPECT_THROW(r.Render(K, Pose::Identity(), o), InvalidArgument);
}

TEST(MeshRenderer, AgreesWithTheRaycasterWithinHalfAVoxel) {
    AnalyticScene scene;
    scene.spheres.push_back({Eigen::Vector3d(0.05, -0.02, 1.3), 0.3});
    scene.planes.push_back({Eigen::Vector3d(0, 0, -1), -2.0});
    FusionOptions fo;
    fo.voxel_size_m = 0.01;
    fo.integrate_color = false;
    TsdfVolume volume(fo);
    const PinholeIntrinsics K = testing::SmallCamera(320, 240);
    for (int i = 0; i < 5; ++i) {
        DepthFrame f;
        f.K = K;
        f.world_from_cam =
            LookAt(Eigen::Vector3d(-0.2 + 0.1 * i, 0.03 * i, 0), Eigen::Vector3d(0, 0, 1.5));
        f.depth = scene.Render(K, f.world_from_cam);
        volume.Integrate(f);
    }
    const Pose pose = LookAt(Eigen::Vector3d(0.07, 0.02, 0.05), Eigen::Vector3d(0, 0, 1.5));
    const RaycastImage cast = Raycast(volume, K, pose);
    MeshRenderer r;
    r.SetMesh(ExtractMesh(volume));
    const MeshRenderImage drawn = r.Render(K, pose);
    std::size_t both = 0, close = 0;
    for (int v = 0; v < K.height; ++v) {
        for (int u = 0; u < K.width; ++u) {
            if (cast.depth(v, u) > 0 && drawn.depth(v, u) > 0) {
                ++both;
                close += std::abs(cast.depth(v, u) - drawn.depth(v, u)) <= 0.5 * fo.voxel_size_m;
            }
        }
    }
    EXPECT_GT(both, 0.9 * K.width * K.height);
    EXPECT_GE(close, 0.99 * both);
}

}  // namespace
}  // namespace vantage
