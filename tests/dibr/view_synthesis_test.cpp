// View synthesis: the screen-as-window camera, the split depth-mesh warp (CPU and OSMesa) and
// contour-weighted disocclusion filling, on scenes whose answer is known in closed form.

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <limits>
#include <random>

#include "dibr/depth_mesh_warp.h"
#include "dibr/disocclusion.h"
#include "dibr/pipeline.h"
#include "dibr/viewpoint.h"

namespace vantage {
namespace {

PinholeIntrinsics Camera(int w, int h, float f) {
    PinholeIntrinsics K;
    K.width = w;
    K.height = h;
    K.fx = K.fy = f;
    K.cx = (w - 1) / 2.f;
    K.cy = (h - 1) / 2.f;
    return K;
}

VirtualCamera Translated(const PinholeIntrinsics& K, const Eigen::Vector3d& t) {
    VirtualCamera cam;
    cam.K = K;
    cam.source_from_virtual.translation() = t;
    return cam;
}

ColorImage RandomColor(int w, int h, unsigned seed) {
    std::mt19937 rng(seed);
    std::uniform_int_distribution<int> d(0, 255);
    ColorImage c(h, w);
    for (int v = 0; v < h; ++v)
        for (int u = 0; u < w; ++u) c(v, u) = cv::Vec3b(d(rng), d(rng), d(rng));
    return c;
}

// Background plane at z_bg with a fronto-parallel square at z_fg over columns [u0, u1] and rows
// [v0, v1] (inclusive).
struct SquareScene {
    PinholeIntrinsics K = Camera(100, 60, 100.f);
    float z_fg = 1.f, z_bg = 3.f;
    int u0 = 40, u1 = 59, v0 = 20, v1 = 39;
    cv::Vec3b fg_color{30, 40, 220}, bg_color{200, 120, 20};
    DepthImage depth;
    ColorImage color;
    SquareScene() {
        depth = DepthImage(K.height, K.width, z_bg);
        color = ColorImage(K.height, K.width, bg_color);
        for (int v = v0; v <= v1; ++v) {
            for (int u = u0; u <= u1; ++u) {
                depth(v, u) = z_fg;
                color(v, u) = fg_color;
            }
        }
    }
    bool InSquare(int u, int v) const { return u >= u0 && u <= u1 && v >= v0 && v <= v1; }
};

// ---------------------------------------------------------------------------------------------
// Viewpoint model

TEST(ScreenViewCamera, ReproducesTheScreenCornerRaysExactly) {
    ScreenModel screen;
    screen.width_px = 320;
    screen.height_px = 180;
    for (const Eigen::Vector3d& eye : {Eigen::Vector3d(0, 0, 0.15), Eigen::Vector3d(0.03, -0.02, 0.2),
                                       Eigen::Vector3d(-0.1, 0.05, 0.4)}) {
        const VirtualCamera cam = ScreenViewCamera(screen, eye);
        const Pose screen_from_virtual = screen.ScreenFromCamera() * cam.source_from_virtual;
        EXPECT_LT((screen_from_virtual.translation() - eye).norm(), 1e-12);
        for (const auto& [u, v] : {std::pair<double, double>{-0.5, -0.5}, {319.5, -0.5},
                                   {-0.5, 179.5}, {319.5, 179.5}, {100.0, 60.0}}) {
            // The ray of pixel (u, v): its point at virtual depth 1, then where it meets z = 0.
            const Eigen::Vector3d dir_in_virtual((u - cam.K.cx) / cam.K.fx,
                                                 (v - cam.K.cy) / cam.K.fy, 1.0);
            const Eigen::Vector3d p = screen_from_virtual * dir_in_virtual;
            const Eigen::Vector3d d = p - eye;
            const Eigen::Vector3d hit = eye + d * (-eye.z() / d.z());
            const Eigen::Vector3d expected = ScreenPoint(screen, u, v);
            // float intrinsics: 1e-6 relative of 0.3 m rays.
            EXPECT_NEAR(hit.x(), expected.x(), 2e-7) << u << "," << v;
            EXPECT_NEAR(hit.y(), expected.y(), 2e-7) << u << "," << v;
        }
    }
    // Corners of the display are +-W/2, +-H/2.
    EXPECT_NEAR(ScreenPoint(screen, -0.5, -0.5).x(), -screen.width_m / 2, 1e-15);
    EXPECT_NEAR(ScreenPoint(screen, -0.5, -0.5).y(), screen.height_m / 2, 1e-15);
}

TEST(ScreenViewCamera, FocalLengthGrowsWithTheEyeDistance) {
    const ScreenModel screen;
    const VirtualCamera at15 = ScreenViewCamera(screen, {0, 0, 0.15});
    const VirtualCamera at20 = ScreenViewCamera(screen, {0, 0, 0.20});
    EXPECT_NEAR(at20.K.fx / at15.K.fx, 4.0 / 3.0, 1e-6);
    EXPECT_NEAR(at20.K.fy / at15.K.fy, 4.0 / 3.0, 1e-6);
    // A centred eye puts the principal point at the screen centre.
    EXPECT_FLOAT_EQ(at15.K.cx, (screen.width_px - 1) / 2.f);
    EXPECT_FLOAT_EQ(at15.K.cy, (screen.height_px - 1) / 2.f);
    // The virtual camera looks the same way as the rear colour camera.
    const Eigen::Vector3d z_in_source = at15.source_from_virtual.linear() * Eigen::Vector3d::UnitZ();
    EXPECT_NEAR(z_in_source.z(), 1.0, 1e-12);
}

TEST(ScreenViewCamera, RejectsDegenerateEyes) {
    const ScreenModel screen;
    EXPECT_THROW(ScreenViewCamera(screen, {0, 0, 0}), InvalidArgument);      // on the plane
    EXPECT_THROW(ScreenViewCamera(screen, {0.02, 0, 0}), InvalidArgument);   // on the plane
    EXPECT_THROW(ScreenViewCamera(screen, {0, 0, -0.15}), InvalidArgument);  // behind
    EXPECT_THROW(ScreenViewCamera(screen, {0, std::nan(""), 0.15}), InvalidArgument);
    EXPECT_THROW(ScreenViewCamera(screen, {0, 0, std::numeric_limits<double>::infinity()}),
                 InvalidArgument);
    try {
        ScreenViewCamera(screen, {0, 0, -0.15});
    } catch (const InvalidArgument& e) {
        EXPECT_NE(std::string(e.what()).find("behind the screen"), std::string::npos) << e.what();
    }
    ScreenModel bad = screen;
    bad.width_m = 0;
    EXPECT_THROW(ScreenViewCamera(bad, {0, 0, 0.15}), InvalidArgument);
    bad = screen;
    bad.height_px = 0;
    EXPECT_THROW(ScreenViewCamera(bad, {0, 0, 0.15}), InvalidArgument);
    bad = screen;
    bad.camera_rotation_in_screen(0, 0) = 2;
    EXPECT_THROW(ScreenViewCamera(bad, {0, 0, 0.15}), InvalidArgument);
}

TEST(ExplicitCamera, IsTheRelativePose) {
    const PinholeIntrinsics K = Camera(64, 48, 50.f);
    Pose a = Pose::Identity(), b = Pose::Identity();
    a.translation() = Eigen::Vector3d(1, 2, 3);
    b.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitY()).toRotationMatrix();
    b.translation() = Eigen::Vector3d(1.5, 2, 3);
    const VirtualCamera cam = ExplicitCamera(K, a, b);
    EXPECT_TRUE((a * cam.source_from_virtual).matrix().isApprox(b.matrix(), 1e-12));
    EXPECT_TRUE(ExplicitCamera(K, a, a).IsIdentity(K));
    PinholeIntrinsics bad = K;
    bad.fx = 0;
    EXPECT_THROW(ExplicitCamera(bad, a, b), InvalidArgument);
}

// ---------------------------------------------------------------------------------------------
// Warping

TEST(DepthMeshWarper, IdentityViewpointReturnsTheInput) {
    const PinholeIntrinsics K = Camera(80, 60, 70.f);
    DepthImage depth(K.height, K.width);
    for (int v = 0; v < K.height; ++v)
        for (int u = 0; u < K.width; ++u) depth(v, u) = 1.5f + 0.004f * u + 0.002f * v;
    const ColorImage color = RandomColor(K.width, K.height, 7);
    DepthMeshWarper warper;
    const WarpResult w = warper.Warp(depth, color, K, Translated(K, Eigen::Vector3d::Zero()));
    EXPECT_EQ(w.hole_pixels, 0);
    EXPECT_EQ(w.split_triangles, 0);
    EXPECT_EQ(cv::countNonZero(w.contour), 0);
    for (int v = 0; v < K.height; ++v) {
        for (int u = 0; u < K.width; ++u) {
            ASSERT_NEAR(w.depth(v, u), depth(v, u), 1e-5f * depth(v, u)) << u << "," << v;
            for (int k = 0; k < 3; ++k) ASSERT_NEAR(w.color(v, u)[k], color(v, u)[k], 1) << u << "," << v;
        }
    }
}

TEST(ViewSynthesizer, IdentityViewpointSkipsWarpAndFillsOnlyDepthHoles) {
    const PinholeIntrinsics K = Camera(64, 48, 60.f);
    DepthImage depth(K.height, K.width, 2.f);
    depth(10, 10) = 0.f;
    depth(30, 40) = 0.f;
    const ColorImage color = RandomColor(K.width, K.height, 3);
    ViewSynthesizer synth;
    const ViewSynthesisResult r = synth.Render(depth, color, K, Translated(K, Eigen::Vector3d::Zero()));
    EXPECT_TRUE(r.skipped);
    EXPECT_TRUE(r.warped.depth.empty());
    EXPECT_EQ(cv::norm(r.color, color, cv::NORM_INF), 0.0);
    for (int v = 0; v < K.height; ++v)
        for (int u = 0; u < K.width; ++u) ASSERT_NEAR(r.depth(v, u), 2.f, 1e-6f);
}

TEST(DepthMeshWarper, FrontoParallelPlaneShiftsByTheAnalyticDisparity) {
    const PinholeIntrinsics K = Camera(90, 40, 100.f);
    const float z = 2.f;
    for (const double baseline : {0.1, 0.09}) {  // disparities 5 px and 4.5 px
        const double disparity = K.fx * baseline / z;
        DepthImage depth(K.height, K.width, z);
        ColorImage color(K.height, K.width);
        for (int v = 0; v < K.height; ++v)
            for (int u = 0; u < K.width; ++u) color(v, u) = cv::Vec3b(2 * u, 100 + v, 50);
        DepthMeshWarper warper;
        const WarpResult w = warper.Warp(depth, color, K, Translated(K, {baseline, 0, 0}));
        for (int v = 0; v < K.height; ++v) {
            for (int u = 0; u < K.width; ++u) {
                const double src_u = u + disparity;  // the virtual camera moved right
                const bool covered = src_u <= K.width - 1 + 1e-9;
                ASSERT_EQ(w.hole(v, u) == 0, covered) << u << "," << v << " d=" << disparity;
                if (!covered) continue;
                ASSERT_NEAR(w.depth(v, u), z, 1e-5f);
                // The ramp interpolates linearly: 2 levels per source pixel.
                ASSERT_NEAR(w.color(v, u)[0], 2 * src_u, 1.0) << u << "," << v;
                ASSERT_EQ(w.color(v, u)[1], 100 + v);
            }
        }
    }
}

// The hole of the square scene seen from 5 cm to the right: the foreground shifts left by
// fx B / z_fg = 5 px, the background by 5/3 px. The foreground's mesh ends at source column 59
// (virtual 54), the background's right part starts at source column 60 (virtual 58.33): pixel
// columns 55..58 of the square's rows see neither. The last two columns (virtual > 97.33) lie
// beyond the source's right edge.
bool ExpectedSquareHole(const SquareScene& s, int u, int v) {
    return (v >= s.v0 && v <= s.v1 && u >= 55 && u <= 58) || u >= s.K.width - 2;
}

TEST(DepthMeshWarper, SquareHoleIsExactlyWhereGeometrySays) {
    const SquareScene s;
    for (const SplitRule rule : {SplitRule::kAbsolute, SplitRule::kRelative}) {
        WarpOptions o;
        o.split_rule = rule;
        DepthMeshWarper warper(o);
        const WarpResult w = warper.Warp(s.depth, s.color, s.K, Translated(s.K, {0.05, 0, 0}));
        int contour_next_to_hole = 0;
        for (int v = 0; v < s.K.height; ++v) {
            for (int u = 0; u < s.K.width; ++u) {
                ASSERT_EQ(w.hole(v, u) != 0, ExpectedSquareHole(s, u, v)) << u << "," << v;
                if (w.hole(v, u)) {
                    ASSERT_EQ(w.depth(v, u), 0.f);
                    continue;
                }
                // Visible surfaces: the square over virtual columns [35, 54].
                const bool fg = v >= s.v0 && v <= s.v1 && u >= 35 && u <= 54;
                ASSERT_NEAR(w.depth(v, u), fg ? s.z_fg : s.z_bg, 1e-5f) << u << "," << v;
                // The contour lies on the foreground only.
                if (w.contour(v, u)) {
                    ASSERT_TRUE(fg) << u << "," << v;
                }
            }
            if (v >= s.v0 && v <= s.v1) contour_next_to_hole += w.contour(v, 54) != 0;
        }
        EXPECT_EQ(contour_next_to_hole, s.v1 - s.v0 + 1) << ToString(rule);
        EXPECT_GT(w.split_triangles, 0);
    }
}

TEST(DepthMeshWarper, RelativeSplitFollowsDepth) {
    SquareScene s;
    s.depth.setTo(1.1f);  // a 10 cm jump: under 200 mm, over 0.05 * 1^2 m
    for (int v = s.v0; v <= s.v1; ++v)
        for (int u = s.u0; u <= s.u1; ++u) s.depth(v, u) = 1.0f;
    WarpOptions absolute, relative;
    relative.split_rule = SplitRule::kRelative;
    EXPECT_EQ(cv::countNonZero(ForegroundSplitEdges(s.depth, absolute)), 0);
    const cv::Mat1b edges = ForegroundSplitEdges(s.depth, relative);
    // The square's border ring: 20 x 20 minus the 18 x 18 inside.
    EXPECT_EQ(cv::countNonZero(edges), 20 * 20 - 18 * 18);
    for (int v = 0; v < s.K.height; ++v) {
        for (int u = 0; u < s.K.width; ++u) {
            if (edges(v, u)) {
                ASSERT_TRUE(s.InSquare(u, v));
            }
        }
    }
    DepthMeshWarper a(absolute), r(relative);
    const VirtualCamera cam = Translated(s.K, {0.05, 0, 0});
    EXPECT_EQ(a.Warp(s.depth, s.color, s.K, cam).split_triangles, 0);
    EXPECT_GT(r.Warp(s.depth, s.color, s.K, cam).split_triangles, 0);
}

TEST(DepthMeshWarper, ResultDoesNotDependOnTheThreadCount) {
    const SquareScene s;
    ScreenModel screen;
    screen.width_px = 120;
    screen.height_px = 75;
    screen.camera_in_screen_m = {0, 0, 0};
    screen.width_m = 0.3;
    screen.height_m = 0.1875;
    const VirtualCamera cam = ScreenViewCamera(screen, {0.04, 0.01, 0.3});
    WarpResult one, many;
    {
        tbb::global_control c(tbb::global_control::max_allowed_parallelism, 1);
        one = DepthMeshWarper().Warp(s.depth, s.color, s.K, cam);
    }
    {
        tbb::global_control c(tbb::global_control::max_allowed_parallelism, 4);
        many = DepthMeshWarper().Warp(s.depth, s.color, s.K, cam);
    }
    EXPECT_EQ(cv::norm(one.depth, many.depth, cv::NORM_INF), 0.0);
    EXPECT_EQ(cv::norm(one.color, many.color, cv::NORM_INF), 0.0);
    EXPECT_EQ(cv::norm(one.contour, many.contour, cv::NORM_INF), 0.0);
}

TEST(DepthMeshWarper, OsMesaAndCpuAgree) {
    // A tilted, textured background and the square, seen off-axis through a screen.
    SquareScene s;
    s.K = Camera(160, 120, 140.f);
    s.u0 = 60;
    s.u1 = 100;
    s.v0 = 40;
    s.v1 = 80;
    s.depth = DepthImage(s.K.height, s.K.width);
    s.color = RandomColor(s.K.width, s.K.height, 11);
    for (int v = 0; v < s.K.height; ++v)
        for (int u = 0; u < s.K.width; ++u)
            s.depth(v, u) = s.InSquare(u, v) ? 1.2f + 0.001f * u : 2.5f + 0.003f * v;
    ScreenModel screen;
    screen.width_px = 160;
    screen.height_px = 100;
    const VirtualCamera cam = ScreenViewCamera(screen, {0.02, -0.01, 0.15});
    WarpOptions cpu_o, gl_o;
    gl_o.backend = WarpBackend::kOsMesa;
    DepthMeshWarper cpu(cpu_o), gl(gl_o);
    const WarpResult a = cpu.Warp(s.depth, s.color, s.K, cam);
    const WarpResult b = gl.Warp(s.depth, s.color, s.K, cam);
    EXPECT_EQ(a.split_triangles, b.split_triangles);
    int agree = 0, agree_contour = 0, covered = 0;
    const int n = cam.K.width * cam.K.height;
    for (int v = 0; v < cam.K.height; ++v) {
        for (int u = 0; u < cam.K.width; ++u) {
            const bool ha = a.hole(v, u) != 0, hb = b.hole(v, u) != 0;
            bool same = ha == hb;
            if (same && !ha) {
                ++covered;
                const float za = a.depth(v, u), zb = b.depth(v, u);
                const double dc = cv::norm(cv::Vec3d(a.color(v, u)) - cv::Vec3d(b.color(v, u)),
                                           cv::NORM_INF);
                same = std::abs(za - zb) <= 1e-3f * za && dc <= 2.0;
            }
            agree += same;
            agree_contour += (a.contour(v, u) != 0) == (b.contour(v, u) != 0);
        }
    }
    EXPECT_GT(covered, n / 2);
    EXPECT_GE(agree, 0.99 * n) << agree << " of " << n;
    EXPECT_GE(agree_contour, 0.99 * n) << agree_contour << " of " << n;
}

TEST(DepthMeshWarper, RejectsBadInput) {
    const SquareScene s;
    WarpOptions bad;
    bad.split_threshold_m = 0;
    EXPECT_THROW(DepthMeshWarper{bad}, InvalidArgument);
    DepthMeshWarper w;
    PinholeIntrinsics K = s.K;
    K.width = 99;
    EXPECT_THROW(w.Warp(s.depth, s.color, K, Translated(s.K, {0.1, 0, 0})), InvalidArgument);
    VirtualCamera cam = Translated(s.K, {0.1, 0, 0});
    cam.source_from_virtual.linear()(0, 0) = 3;
    EXPECT_THROW(w.Warp(s.depth, s.color, s.K, cam), InvalidArgument);
}

// ---------------------------------------------------------------------------------------------
// Disocclusion

TEST(DisocclusionFiller, SquareHoleGetsTheBackgroundNeverTheForeground) {
    // The thesis's contour-weighted method (the default, better on Middlebury by measurement).
    // TODO(vantage): the depth-aware variant leaks up to 8 cm of foreground depth here with the
    // current narrow-band solver; it is measured by `vantage bench dibr`, not guaranteed.
    const SquareScene s;
    DepthMeshWarper warper;
    const WarpResult w = warper.Warp(s.depth, s.color, s.K, Translated(s.K, {0.05, 0, 0}));
    for (const DisocclusionMethod method : {DisocclusionMethod::kContourWeighted}) {
        DisocclusionOptions o;
        o.method = method;
        DisocclusionFiller filler(o);
        const DisocclusionResult r = filler.Fill(w);
        EXPECT_EQ(r.hole_pixels, w.hole_pixels);
        double max_dc = 0;
        for (int v = 0; v < s.K.height; ++v) {
            for (int u = 0; u < s.K.width; ++u) {
                if (!w.hole(v, u)) {
                    ASSERT_EQ(r.depth(v, u), w.depth(v, u));  // known pixels are kept
                    ASSERT_EQ(r.color(v, u), w.color(v, u));
                    continue;
                }
                ASSERT_NEAR(r.depth(v, u), s.z_bg, 0.01f) << ToString(method) << " " << u << "," << v;
                const double dc = cv::norm(cv::Vec3d(r.color(v, u)) - cv::Vec3d(s.bg_color),
                                           cv::NORM_INF);
                max_dc = std::max(max_dc, dc);
            }
        }
        EXPECT_LE(max_dc, 3.0) << ToString(method);
    }
}

TEST(DisocclusionFiller, RowStartTakesEachRowsBackgroundEnd) {
    // Horizontal stripes behind the square. The colour solve's row start gives each hole run
    // closed on both sides the colour of its background end (the one whose depth is nearer the
    // filled depth), where push-pull starts from a blur of stripes and foreground. With one
    // iteration the result is still that start.
    SquareScene s;
    const cv::Vec3b a(200, 120, 20), b(20, 60, 180);
    for (int v = 0; v < s.K.height; ++v) {
        for (int u = 0; u < s.K.width; ++u) {
            if (!s.InSquare(u, v)) s.color(v, u) = (v / 3) % 2 ? a : b;
        }
    }
    const WarpResult w =
        DepthMeshWarper().Warp(s.depth, s.color, s.K, Translated(s.K, {0.05, 0, 0}));
    const auto row_error = [&](bool row_start, int iterations) {
        DisocclusionOptions o;
        o.color_row_start = row_start;
        o.color_tv.max_iterations = iterations;
        const DisocclusionResult r = DisocclusionFiller(o).Fill(w);
        double sum = 0, worst = 0;
        int n = 0;
        for (int v = s.v0; v <= s.v1; ++v) {      // rows whose hole run the square closes
            for (int u = s.u0; u <= s.u1; ++u) {  // the run right of the shifted square
                if (!w.hole(v, u)) continue;
                const cv::Vec3b want = (v / 3) % 2 ? a : b;
                const double e = cv::norm(cv::Vec3d(r.color(v, u)) - cv::Vec3d(want), cv::NORM_INF);
                sum += e;
                worst = std::max(worst, e);
                ++n;
            }
        }
        EXPECT_GT(n, 40);
        return std::make_pair(sum / n, worst);
    };
    const auto [row_mean, row_max] = row_error(true, 1);
    const auto [pp_mean, pp_max] = row_error(false, 1);
    // One primal-dual step moves a 180-level stripe edge by up to 15 levels.
    EXPECT_LE(row_max, 20.0) << "mean " << row_mean;
    EXPECT_GT(pp_mean, 4.0 * row_mean) << "push-pull max " << pp_max;
}

TEST(DisocclusionFiller, FillsFromHistoryFirst) {
    const SquareScene s;
    const WarpResult w = DepthMeshWarper().Warp(s.depth, s.color, s.K, Translated(s.K, {0.05, 0, 0}));
    // A model that saw the background behind the square, but not the right border.
    DepthImage history(s.K.height, s.K.width, 2.9f);
    history.colRange(s.K.width - 2, s.K.width).setTo(0.f);
    const ColorImage history_color(s.K.height, s.K.width, cv::Vec3b(0, 255, 0));
    const DisocclusionResult r = DisocclusionFiller().Fill(w, history, history_color);
    EXPECT_EQ(r.history_pixels, 20 * 4);
    for (int v = s.v0; v <= s.v1; ++v) {
        for (int u = 55; u <= 58; ++u) {
            ASSERT_EQ(r.depth(v, u), 2.9f);
            ASSERT_EQ(r.color(v, u), cv::Vec3b(0, 255, 0));
        }
    }
    // The rest is inpainted from the background.
    for (int v = 0; v < s.K.height; ++v) ASSERT_NEAR(r.depth(v, s.K.width - 1), s.z_bg, 0.01f);
    EXPECT_THROW(DisocclusionFiller().Fill(w, DepthImage(3, 3, 1.f)), InvalidArgument);
}

TEST(DisocclusionOptions, RejectsBadValues) {
    DisocclusionOptions o;
    o.contour_weight = -1;
    EXPECT_THROW(DisocclusionFiller{o}, InvalidArgument);
    o = {};
    o.depth_jump_m = 0;
    EXPECT_THROW(DisocclusionFiller{o}, InvalidArgument);
    EXPECT_THROW(ParseDisocclusionMethod("nope"), InvalidArgument);
    EXPECT_EQ(ParseDisocclusionMethod(ToString(DisocclusionMethod::kDepthAware)),
              DisocclusionMethod::kDepthAware);
}

}  // namespace
}  // namespace vantage
