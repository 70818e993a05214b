// Numerical stress suite across modules: hostile inputs (NaN, inf, negative and huge depths,
// degenerate cameras and poses, far-away poses, empty and tiny and large images, solver steps at
// the stability limit, zero weights, repeated frames, a camera inside geometry). Each case has a
// defined outcome, checked here: a correct result, or a clear typed vantage error naming the
// culprit; never a crash, a hang or a NaN in an output.

#include <cmath>
#include <limits>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "datasets/error.h"
#include "datasets/types.h"
#include "dibr/depth_mesh_warp.h"
#include "dibr/edge_weights.h"
#include "dibr/pipeline.h"
#include "dibr/tv_inpaint.h"
#include "dibr/viewpoint.h"
#include "fusion/mesh.h"
#include "fusion/tsdf_volume.h"
#include "raycast/depth_protocols.h"
#include "raycast/tsdf_raycaster.h"
#include "tests/support/analytic_scenes.h"

namespace vantage {
namespace {

using testing::AnalyticScene;
using testing::LookAt;
using testing::SmallCamera;

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr float kInf = std::numeric_limits<float>::infinity();

bool AllFinite(const cv::Mat& m) {
    if (m.empty()) return true;
    cv::Mat f;
    m.convertTo(f, CV_32F);
    return cv::checkRange(f.reshape(1), true, nullptr, -1e30, 1e30);
}

/// A wall 1.5 m ahead and a ball in front of it, seen from the origin.
AnalyticScene Scene() {
    AnalyticScene s;
    s.planes.push_back({Eigen::Vector3d(0, 0, -1), -1.5});
    s.spheres.push_back({Eigen::Vector3d(0.05, 0.0, 1.0), 0.15});
    return s;
}

FusionOptions Fusion() {
    FusionOptions o;
    o.voxel_size_m = 0.02;
    o.integrate_color = false;
    return o;
}

DepthFrame Frame(const PinholeIntrinsics& K, const Pose& pose, const AnalyticScene& s = Scene()) {
    DepthFrame f;
    f.K = K;
    f.world_from_cam = pose;
    f.depth = s.Render(K, pose);
    return f;
}

ColorImage Gray(const PinholeIntrinsics& K) {
    ColorImage c(K.height, K.width, cv::Vec3b(120, 130, 140));
    return c;
}

/// Active voxels' (tsdf, weight) in order, for equality checks.
std::vector<std::pair<float, float>> Voxels(const TsdfVolume& v) {
    std::vector<std::pair<float, float>> out;
    auto w = v.weight().getConstAccessor();
    for (auto it = v.tsdf().cbeginValueOn(); it; ++it) out.emplace_back(*it, w.getValue(it.getCoord()));
    return out;
}

bool GridsFinite(const TsdfVolume& v) {
    for (auto it = v.tsdf().cbeginValueOn(); it; ++it) {
        if (!std::isfinite(*it)) return false;
    }
    for (auto it = v.weight().cbeginValueOn(); it; ++it) {
        if (!std::isfinite(*it) || *it < 0) return false;
    }
    return true;
}

// --- Depth values ------------------------------------------------------------------------------

// NaN, +-inf, negative and huge depths are invalid pixels (STYLE: 0 = invalid): fusion ignores
// them exactly as if they were 0.
TEST(Stress, HostileDepthValuesAreIgnoredByFusion) {
    const auto K = SmallCamera(64, 48);
    DepthFrame clean = Frame(K, Pose::Identity());
    DepthFrame hostile = clean;
    hostile.depth = clean.depth.clone();
    const float bad[] = {kNaN, kInf, -kInf, -1.f, 1e30f, 1e6f, -0.f};
    int k = 0;
    for (int v = 0; v < K.height; v += 3) {
        for (int u = 0; u < K.width; u += 5) {
            hostile.depth(v, u) = bad[k++ % 7];
            clean.depth(v, u) = 0.f;
        }
    }
    TsdfVolume a(Fusion()), b(Fusion());
    a.Integrate(clean);
    b.Integrate(hostile);
    EXPECT_TRUE(GridsFinite(b));
    EXPECT_EQ(Voxels(a), Voxels(b));
}

TEST(Stress, HostileDepthValuesAreRejectedByRestorationWithTheirPixel) {
    DepthImage d(20, 30, 1.f);
    d(5, 7) = 0.f;  // a hole
    TvInpainter tv;
    d(11, 13) = kNaN;
    try {
        tv.RestoreDepth(d);
        FAIL() << "NaN accepted";
    } catch (const InvalidArgument& e) {
        EXPECT_NE(std::string(e.what()).find("13"), std::string::npos) << e.what();
    }
    d(11, 13) = kInf;
    EXPECT_THROW(tv.RestoreDepth(d), InvalidArgument);
    d(11, 13) = -2.f;  // negative = invalid (a hole), filled like any other
    const auto r = tv.RestoreDepth(d);
    EXPECT_TRUE(AllFinite(r.image));
    EXPECT_NEAR(r.image.at<float>(11, 13), 1.f, 1e-4);
}

TEST(Stress, HugeDepthsRestoreWithoutLossOfPrecision) {
    // 1e4 m (a sky): the solver works in the image's own scale.
    DepthImage d(40, 40, 1e4f);
    for (int v = 15; v < 25; ++v) {
        for (int u = 0; u < 40; ++u) d(v, u) = u < 20 ? 0.f : 1e4f + 10.f;
    }
    d(15, 25) = 0.f;
    TvInpainter tv;
    const auto r = tv.RestoreDepth(d);
    ASSERT_TRUE(AllFinite(r.image));
    for (int v = 0; v < 40; ++v) {
        for (int u = 0; u < 40; ++u) {
            const float x = r.image.at<float>(v, u);
            EXPECT_GE(x, 1e4f - 1e-3f);
            EXPECT_LE(x, 1e4f + 10.f + 1e-3f);
        }
    }
}

TEST(Stress, HugeAndNegativeDepthsNeverReachAWarpedView) {
    const auto K = SmallCamera(48, 36);
    DepthImage d = Scene().Render(K, Pose::Identity());
    d(3, 3) = 1e30f;
    d(4, 4) = -5.f;
    d(5, 5) = kInf;
    d(6, 6) = kNaN;
    DepthMeshWarper warper;
    Pose shift = Pose::Identity();
    shift.translation() = Eigen::Vector3d(0.02, 0, 0);
    const WarpResult w = warper.Warp(d, Gray(K), K, VirtualCamera{K, shift});
    EXPECT_TRUE(AllFinite(w.depth));
    double maxd = 0;
    cv::minMaxLoc(w.depth, nullptr, &maxd);
    EXPECT_LT(maxd, 10.0);
}

// --- Cameras and poses -------------------------------------------------------------------------

PinholeIntrinsics BadFocal(float fx) {
    PinholeIntrinsics K = SmallCamera(32, 24);
    K.fx = fx;
    return K;
}

TEST(Stress, ZeroNegativeOrNonFiniteFocalLengthsAreRejectedEverywhere) {
    for (const float f : {0.f, -100.f, kNaN, kInf}) {
        SCOPED_TRACE(f);
        const PinholeIntrinsics K = BadFocal(f);
        DepthFrame frame;
        frame.K = K;
        frame.depth = DepthImage(K.height, K.width, 1.f);
        TsdfVolume v(Fusion());
        EXPECT_THROW(v.Integrate(frame), InvalidArgument);
        EXPECT_EQ(v.frames_integrated(), 0u);
        EXPECT_THROW(Raycast(v, K, Pose::Identity()), InvalidArgument);
        DepthMeshWarper warper;
        const auto good = SmallCamera(32, 24);
        EXPECT_THROW(warper.Warp(frame.depth, Gray(K), K, VirtualCamera{good, Pose::Identity()}),
                     InvalidArgument);
        EXPECT_THROW(warper.Warp(frame.depth, Gray(good), good, VirtualCamera{K, Pose::Identity()}),
                     InvalidArgument);
        EXPECT_THROW(ReprojectDepth(frame.depth, K, Pose::Identity(), good), InvalidArgument);
    }
}

std::vector<Pose> BadPoses() {
    std::vector<Pose> out;
    Pose scaled = Pose::Identity();
    scaled.linear() *= 1.1;  // not orthonormal
    out.push_back(scaled);
    Pose sheared = Pose::Identity();
    sheared.linear()(0, 1) = 0.3;
    out.push_back(sheared);
    Pose mirrored = Pose::Identity();
    mirrored.linear()(2, 2) = -1;  // orthogonal but a reflection
    out.push_back(mirrored);
    Pose nan_t = Pose::Identity();
    nan_t.translation().x() = std::nan("");
    out.push_back(nan_t);
    Pose inf_r = Pose::Identity();
    inf_r.linear()(1, 1) = std::numeric_limits<double>::infinity();
    out.push_back(inf_r);
    return out;
}

TEST(Stress, NonRigidOrNonFinitePosesAreRejectedEverywhere) {
    const auto K = SmallCamera(32, 24);
    const DepthImage depth = Scene().Render(K, Pose::Identity());
    TsdfVolume v(Fusion());
    v.Integrate(Frame(K, Pose::Identity()));
    const auto before = Voxels(v);
    DepthMeshWarper warper;
    for (const Pose& p : BadPoses()) {
        DepthFrame f;
        f.K = K;
        f.depth = depth;
        f.world_from_cam = p;
        EXPECT_THROW(v.Integrate(f), InvalidArgument);
        EXPECT_THROW(Raycast(v, K, p), InvalidArgument);
        EXPECT_THROW(warper.Warp(depth, Gray(K), K, VirtualCamera{K, p}), InvalidArgument);
        EXPECT_THROW(ReprojectDepth(depth, K, p, K), InvalidArgument);
        EXPECT_THROW(ExplicitCamera(K, Pose::Identity(), p), InvalidArgument);
    }
    EXPECT_EQ(Voxels(v), before);  // nothing was half-applied
}

// 10 km from the world origin: the volume frame keeps float kernels near zero, so fusion and
// raycast give what they give at the origin.
TEST(Stress, PosesTenKilometresAwayGiveTheSameDepth) {
    const auto K = SmallCamera(80, 60);
    const Eigen::Vector3d far(1e4, -3e3, 7e3);
    AnalyticScene shifted = Scene();
    for (auto& pl : shifted.planes) pl.offset += pl.normal.dot(far);
    for (auto& sp : shifted.spheres) sp.centre += far;
    Pose at_far = Pose::Identity();
    at_far.translation() = far;
    TsdfVolume near_v(Fusion()), far_v(Fusion());
    near_v.Integrate(Frame(K, Pose::Identity()));
    far_v.Integrate(Frame(K, at_far, shifted));
    EXPECT_TRUE(GridsFinite(far_v));
    const RaycastImage a = Raycast(near_v, K, Pose::Identity());
    const RaycastImage b = Raycast(far_v, K, at_far);
    ASSERT_TRUE(AllFinite(b.depth));
    int both = 0, differ = 0;
    for (int v = 0; v < K.height; ++v) {
        for (int u = 0; u < K.width; ++u) {
            const float x = a.depth(v, u), y = b.depth(v, u);
            if (x > 0 && y > 0) {
                ++both;
                differ += std::abs(x - y) > 1e-3f;
            } else {
                differ += (x > 0) != (y > 0);
            }
        }
    }
    EXPECT_GT(both, K.width * K.height * 9 / 10);
    EXPECT_LE(differ, K.width * K.height / 100);
}

// --- Empty, tiny and large images --------------------------------------------------------------

TEST(Stress, AllInvalidDepthIsANoOpWithFiniteOutputs) {
    const auto K = SmallCamera(40, 30);
    DepthFrame f;
    f.K = K;
    f.depth = DepthImage(K.height, K.width, 0.f);
    TsdfVolume v(Fusion());
    const IntegrationStats st = v.Integrate(f);
    EXPECT_EQ(st.valid_pixels, 0u);
    EXPECT_EQ(v.Stats().leaves, 0u);
    const RaycastImage r = Raycast(v, K, Pose::Identity());
    EXPECT_EQ(cv::countNonZero(r.depth), 0);
    EXPECT_EQ(ExtractMesh(v).vertices.size(), 0u);
    TvInpainter tv;
    const auto restored = tv.RestoreDepth(f.depth);  // no known pixel: returned as is
    EXPECT_EQ(restored.unfilled_pixels, K.width * K.height);
    EXPECT_EQ(cv::countNonZero(restored.image), 0);
    ViewSynthesizer synth;
    const auto view = synth.Render(f.depth, Gray(K), K,
                                   ScreenViewCamera(ScreenModel{}, Eigen::Vector3d(0, 0, 0.15)));
    EXPECT_TRUE(AllFinite(view.depth));
    EXPECT_EQ(cv::countNonZero(view.depth), 0);
}

TEST(Stress, OnePixelImagesWorkInEveryStage) {
    const PinholeIntrinsics K{1.f, 1.f, 0.f, 0.f, 1, 1};
    DepthFrame f;
    f.K = K;
    f.depth = DepthImage(1, 1, 1.2f);
    TsdfVolume v(Fusion());
    EXPECT_EQ(v.Integrate(f).valid_pixels, 1u);
    EXPECT_TRUE(GridsFinite(v));
    const RaycastImage r = Raycast(v, K, Pose::Identity());
    EXPECT_TRUE(AllFinite(r.depth));
    TvInpainter tv;
    EXPECT_EQ(tv.RestoreDepth(f.depth).image.at<float>(0, 0), 1.2f);
    DepthImage hole(1, 1, 0.f);
    EXPECT_EQ(tv.RestoreDepth(hole).image.at<float>(0, 0), 0.f);  // nothing to fill from
    DepthMeshWarper warper;  // no 2x2 quad: nothing to draw, all hole
    const WarpResult w = warper.Warp(f.depth, Gray(K), K, VirtualCamera{K, Pose::Identity()});
    EXPECT_TRUE(AllFinite(w.depth));
    EXPECT_EQ(cv::countNonZero(ComputeEdgeWeights(Gray(K)) > 0), 1);
}

TEST(Stress, OneRowAndOneColumnImagesRestore) {
    for (const cv::Size size : {cv::Size(50, 1), cv::Size(1, 50)}) {
        DepthImage d(size, 2.f);
        d(size.height / 2, size.width / 2) = 0.f;
        d(0, 0) = 0.f;
        TvInpainter tv;
        const auto r = tv.RestoreDepth(d);
        ASSERT_TRUE(AllFinite(r.image));
        EXPECT_EQ(cv::countNonZero(r.image != 2.f), 0) << size;
    }
}

// A 4K depth map: a hole-free one costs nothing, one with a hole fills only the hole.
TEST(Stress, LargeImagesRestoreOnlyTheirHoles) {
    DepthImage d(2160, 3840, 1.f);
    TvInpainter tv;
    const auto none = tv.RestoreDepth(d);
    EXPECT_EQ(none.hole_pixels, 0);
    EXPECT_EQ(none.iterations, 0);
    d(cv::Rect(1000, 1000, 40, 30)).setTo(0.f);
    const auto one = tv.RestoreDepth(d);
    EXPECT_EQ(one.hole_pixels, 40 * 30);
    EXPECT_LT(one.band_pixels, 3 * 50 * 40);
    EXPECT_EQ(cv::countNonZero(one.image != 1.f), 0);
}

// --- Solver limits ------------------------------------------------------------------------------

TEST(Stress, ScalarStepsAtTheStabilityLimitAreRejectedJustBelowAccepted) {
    TvInpaintOptions o;
    o.step_rule = TvStepRule::kScalar;
    o.tau = 0.5f;
    o.sigma = 0.25f;  // tau * sigma * 8 = 1 exactly: not < 1
    EXPECT_THROW(o.Validate(), InvalidArgument);
    EXPECT_THROW(TvInpainter{o}, InvalidArgument);
    o.sigma = 0.2499f;
    EXPECT_NO_THROW(o.Validate());
    cv::Mat1f img(30, 30, 0.f);
    img(cv::Rect(15, 0, 15, 30)) = 1.f;
    cv::Mat1b known(30, 30, 255);
    known(cv::Rect(10, 10, 10, 10)) = 0;
    TvInpainter tv(o);
    const auto r = tv.Inpaint(img, known);
    EXPECT_TRUE(AllFinite(r.image));
    EXPECT_TRUE(std::isfinite(r.energy) && std::isfinite(r.gap));
    double lo = 0, hi = 0;
    cv::minMaxLoc(r.image, &lo, &hi);
    EXPECT_GE(lo, -1e-4);  // the maximum principle holds
    EXPECT_LE(hi, 1 + 1e-4);
}

TEST(Stress, ZeroWeightsGiveAFiniteBoundedFill) {
    cv::Mat1f img(24, 24, 3.f);
    img(cv::Rect(0, 12, 24, 12)) = 5.f;
    cv::Mat1b known(24, 24, 255);
    known(cv::Rect(6, 6, 12, 12)) = 0;
    for (const float w : {0.f, 1.f}) {
        for (const auto rule : {TvStepRule::kPreconditioned, TvStepRule::kScalar}) {
            TvInpaintOptions o;
            o.step_rule = rule;
            o.huber_alpha = 0.01f;
            TvInpainter tv(o);
            const auto r = tv.Inpaint(img, known, cv::Mat1f(24, 24, w));
            ASSERT_TRUE(AllFinite(r.image)) << w;
            double lo = 0, hi = 0;
            cv::minMaxLoc(r.image, &lo, &hi);
            EXPECT_GE(lo, 3 - 1e-4);
            EXPECT_LE(hi, 5 + 1e-4);
        }
    }
    // Weights of 0 everywhere except a thin line: still finite.
    cv::Mat1f mixed(24, 24, 0.f);
    mixed.row(12) = 1.f;
    TvInpainter tv;
    EXPECT_TRUE(AllFinite(tv.Inpaint(img, known, mixed).image));
    cv::Mat1f negative(24, 24, 1.f);
    negative(3, 4) = -1.f;
    EXPECT_THROW(tv.Inpaint(img, known, negative), InvalidArgument);
    negative(3, 4) = kNaN;
    EXPECT_THROW(tv.Inpaint(img, known, negative), InvalidArgument);
}

// --- Repeated frames and a camera inside geometry ----------------------------------------------

TEST(Stress, IdenticalConsecutiveFramesChangeOnlyTheWeights) {
    const auto K = SmallCamera(64, 48);
    const DepthFrame f = Frame(K, Pose::Identity());
    TsdfVolume v(Fusion());
    v.Integrate(f);
    const RaycastImage once = Raycast(v, K, Pose::Identity());
    for (int i = 0; i < 20; ++i) v.Integrate(f);
    EXPECT_TRUE(GridsFinite(v));
    const RaycastImage many = Raycast(v, K, Pose::Identity());
    ASSERT_EQ(cv::countNonZero(once.depth > 0), cv::countNonZero(many.depth > 0));
    EXPECT_LE(cv::norm(once.depth, many.depth, cv::NORM_INF), 1e-5);
    // With a weight cap the weights saturate instead of growing without bound.
    FusionOptions capped = Fusion();
    capped.max_weight = 5.f;
    TsdfVolume c(capped);
    for (int i = 0; i < 20; ++i) c.Integrate(f);
    for (auto it = c.weight().cbeginValueOn(); it; ++it) ASSERT_LE(*it, 5.f);
}

// Cameras placed inside fused geometry, where rays start in the negative (inside) part of the
// TSDF: a ray must not report the surface it starts behind, and finds the next one ahead.
TEST(Stress, ACameraInsideGeometrySeesOnlySurfacesAhead) {
    const auto K = SmallCamera(64, 48);
    TsdfVolume v(Fusion());
    for (const double x : {-0.05, 0.0, 0.05}) {
        Pose p = Pose::Identity();
        p.translation() = Eigen::Vector3d(x, 0, 0);
        v.Integrate(Frame(K, p));
    }
    // 2 cm behind the wall (inside its truncation band), looking on: nothing was seen there.
    Pose behind_wall = Pose::Identity();
    behind_wall.translation() = Eigen::Vector3d(0, 0, 1.52);
    const RaycastImage a = Raycast(v, K, behind_wall);
    ASSERT_TRUE(AllFinite(a.depth));
    EXPECT_EQ(cv::countNonZero(a.depth > 0), 0);
    // At the centre of the ball, 15 cm behind its front surface, looking on: the wall, 0.5 m
    // ahead, and never the ball's own surface behind the camera's start.
    Pose in_ball = Pose::Identity();
    in_ball.translation() = Scene().spheres[0].centre;
    const RaycastImage b = Raycast(v, K, in_ball);
    ASSERT_TRUE(AllFinite(b.depth));
    int hits = 0;
    for (int y = 0; y < K.height; ++y) {
        for (int u = 0; u < K.width; ++u) {
            const float z = b.depth(y, u);
            if (z <= 0) continue;
            ++hits;
            EXPECT_NEAR(z, 0.5f, 0.01f) << u << "," << y;
        }
    }
    // The wall behind the ball (its shadow from the fused views) was never seen: a fifth or so
    // of the view; the rest is hit.
    EXPECT_GT(hits, K.width * K.height / 3);
}

// --- The screen model -------------------------------------------------------------------------

TEST(Stress, DegenerateEyesAndScreensAreRejected) {
    const ScreenModel screen;
    for (const Eigen::Vector3d& eye : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0, 0, -0.1),
                                       Eigen::Vector3d(std::nan(""), 0, 0.15),
                                       Eigen::Vector3d(0, 0, std::numeric_limits<double>::infinity())}) {
        EXPECT_THROW(ScreenViewCamera(screen, eye), InvalidArgument) << eye.transpose();
    }
    ScreenModel bad = screen;
    bad.width_m = 0;
    EXPECT_THROW(ScreenViewCamera(bad, Eigen::Vector3d(0, 0, 0.15)), InvalidArgument);
    bad = screen;
    bad.height_px = -3;
    EXPECT_THROW(ScreenViewCamera(bad, Eigen::Vector3d(0, 0, 0.15)), InvalidArgument);
}

}  // namespace
}  // namespace vantage
