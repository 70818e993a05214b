#include "raycast/depth_protocols.h"

#include <gtest/gtest.h>

#include <cmath>

#include "datasets/readers.h"
#include "datasets/resample.h"
#include "datasets/synthetic.h"
#include "tests/support/analytic_scenes.h"
#include "tests/support/temp_dir.h"

namespace vantage {
namespace {

TEST(ReprojectDepth, IdentityCopiesAndAShiftMovesAPlaneByItsDisparity) {
    const PinholeIntrinsics K = testing::SmallCamera(80, 60);
    DepthImage d(K.height, K.width, 2.0f);
    d(5, 7) = 0.f;  // invalid stays invalid
    const DepthImage same = ReprojectDepth(d, K, Pose::Identity(), K);
    EXPECT_EQ(cv::norm(same, d, cv::NORM_INF), 0.0);

    // The target camera 10 cm to the right: a plane at 2 m moves by fx * 0.1 / 2 pixels left.
    Pose to_from_from = Pose::Identity();
    to_from_from.translation() = Eigen::Vector3d(-0.1, 0, 0);
    const DepthImage moved =
        ReprojectDepth(DepthImage(K.height, K.width, 2.0f), K, to_from_from, K);
    const double shift = K.fx * 0.1 / 2.0;  // 3.6 px: source u lands on round(u - 3.6)
    const int last = static_cast<int>(std::lround(K.width - 1 - shift));
    for (int u = 0; u < K.width; ++u) {
        EXPECT_EQ(moved(30, u), u <= last ? 2.0f : 0.f) << u;
    }
    // Into a camera of another size: the z-buffer keeps the nearest.
    DepthImage two(K.height, K.width, 3.0f);
    for (int v = 0; v < K.height; ++v) two(v, 40) = 1.0f;
    const PinholeIntrinsics half = K.Scaled(0.5);
    const DepthImage small = ReprojectDepth(two, K, Pose::Identity(), half);
    EXPECT_EQ(small(15, 20), 1.0f);
    EXPECT_THROW(ReprojectDepth(DepthImage(10, 10, 1.f), K, Pose::Identity(), K), InvalidArgument);
}

TEST(CropResize, CameraFollowsTheImage) {
    const CropResize c = CropResize::To(640, 480, 320, 180);  // 4:3 -> 16:9: rows cropped
    EXPECT_EQ(c.crop_w, 640);
    EXPECT_EQ(c.crop_h, 360);
    EXPECT_EQ(c.y0, 60);
    const PinholeIntrinsics K{500, 500, 319.5f, 239.5f, 640, 480};
    const PinholeIntrinsics k = c.Apply(K);
    EXPECT_EQ(k.width, 320);
    EXPECT_EQ(k.height, 180);
    EXPECT_FLOAT_EQ(k.fx, 250.f);
    // A 3D point projects to corresponding positions in both images.
    const Eigen::Vector3f p(0.3f, -0.2f, 2.f);
    const Eigen::Vector2f a = K.Project(p), b = k.Project(p);
    EXPECT_NEAR(b.x(), (a.x() - c.x0 + 0.5f) * 0.5f - 0.5f, 1e-4);
    EXPECT_NEAR(b.y(), (a.y() - c.y0 + 0.5f) * 0.5f - 0.5f, 1e-4);
    // Depth resampling keeps values (nearest), colour keeps a constant image constant.
    const DepthImage d = c.Apply(DepthImage(480, 640, 1.5f));
    EXPECT_EQ(d.cols, 320);
    EXPECT_EQ(cv::countNonZero(d != 1.5f), 0);
    const ColorImage img = c.Apply(ColorImage(480, 640, cv::Vec3b(1, 2, 3)));
    EXPECT_EQ(img(90, 160), cv::Vec3b(1, 2, 3));
    EXPECT_THROW(CropResize::To(0, 480, 320, 180), InvalidArgument);
}

class ProtocolsOnTheBuiltInScene : public ::testing::Test {
   protected:
    static void SetUpTestSuite() {
        dir_ = new testing::TempDir();
        SynthOptions o;
        o.width = 160;
        o.height = 120;
        o.num_color_frames = 30;
        WriteSyntheticSequence(o, dir_->path().string());
    }
    static void TearDownTestSuite() { delete dir_; }
    static testing::TempDir* dir_;
};
testing::TempDir* ProtocolsOnTheBuiltInScene::dir_ = nullptr;

struct RunStats {
    double completeness = 0, median_error = 0;
    int frames = 0;
};

RunStats RunProtocol(const Sequence& seq, DepthProtocol p, int width = 0, int height = 0) {
    DepthProtocolOptions o;
    o.protocol = p;
    o.fusion.voxel_size_m = 0.02;
    o.width = width;
    o.height = height;
    DepthProtocolRunner runner(seq, o);
    RunStats s;
    std::vector<double> errors;
    for (std::size_t i = 0; i < seq.depth.size(); ++i) {
        const auto f = runner.Step(i);
        if (!f) continue;
        ++s.frames;
        EXPECT_EQ(f->depth.cols, runner.output_K().width);
        // The colour frame is the latest at or before the depth frame.
        EXPECT_LE(f->color_t, seq.depth[i].t);
        if (f->color_index + 1 < seq.color.size()) {
            EXPECT_GT(seq.color[f->color_index + 1].t, seq.depth[i].t);
        }
        s.completeness += static_cast<double>(cv::countNonZero(f->depth)) / f->depth.total();
        if (width == 0) {
            const DepthImage gt = seq.ReadGtDepth(f->color_index);
            for (int v = 0; v < gt.rows; v += 3) {
                for (int u = 0; u < gt.cols; u += 3) {
                    if (f->depth(v, u) > 0 && gt(v, u) > 0)
                        errors.push_back(std::abs(f->depth(v, u) - gt(v, u)));
                }
            }
        }
    }
    s.completeness /= std::max(1, s.frames);
    if (!errors.empty()) {
        std::nth_element(errors.begin(), errors.begin() + errors.size() / 2, errors.end());
        s.median_error = errors[errors.size() / 2];
    }
    return s;
}

TEST_F(ProtocolsOnTheBuiltInScene, IntegratedIsMoreCompleteThanSingleFrameDepth) {
    const Sequence seq = OpenSequence(dir_->path().string(), {});
    ASSERT_EQ(seq.gt_depth.size(), seq.color.size());
    const RunStats single = RunProtocol(seq, DepthProtocol::kSingle);
    const RunStats integrated = RunProtocol(seq, DepthProtocol::kIntegrated);
    const RunStats carved = RunProtocol(seq, DepthProtocol::kCarved);
    EXPECT_EQ(single.frames, static_cast<int>(seq.depth.size()));
    EXPECT_EQ(integrated.frames, single.frames);
    EXPECT_GT(integrated.completeness, single.completeness);
    EXPECT_GT(carved.completeness, single.completeness);
    // Averaging frames beats one noisy frame (2 cm voxels: within about a voxel).
    EXPECT_LT(integrated.median_error, single.median_error);
    EXPECT_LT(integrated.median_error, 0.02);
}

TEST_F(ProtocolsOnTheBuiltInScene, OutputSizeCropsAndScalesTheColourCamera) {
    const Sequence seq = OpenSequence(dir_->path().string(), {});
    const RunStats s = RunProtocol(seq, DepthProtocol::kIntegrated, 64, 36);
    EXPECT_GT(s.frames, 0);
    EXPECT_GT(s.completeness, 0.5);
    DepthProtocolOptions o;
    o.width = 64;  // height missing
    EXPECT_THROW(DepthProtocolRunner(seq, o), InvalidArgument);
}

// The built-in scene with its moved object: the table sphere jumps at the middle colour frame.
class ProtocolsOnTheMovedObjectScene : public ::testing::Test {
   public:
    static SynthOptions Options() {
        SynthOptions o;
        o.width = 160;
        o.height = 120;
        o.num_color_frames = 60;  // 20 depth frames: 10 before the move, 10 after
        o.moved_object = true;
        return o;
    }

   protected:
    static void SetUpTestSuite() {
        dir_ = new testing::TempDir();
        WriteSyntheticSequence(Options(), dir_->path().string());
    }
    static void TearDownTestSuite() { delete dir_; }
    static testing::TempDir* dir_;
};
testing::TempDir* ProtocolsOnTheMovedObjectScene::dir_ = nullptr;

// Depth at the old place of the moved object, over the output frames of the last third of the
// sequence (all after the move).
struct OldPlaceStats {
    int frames = 0;
    long pixels = 0;  // old-place pixels (ball before the move, something else now)
    long valid = 0;   // of those, with a protocol depth
    long wrong = 0;   // of those valid, |depth - gt| > 5 cm
    double wrong_fraction() const { return valid > 0 ? double(wrong) / valid : 1.0; }
    double valid_fraction() const { return pixels > 0 ? double(valid) / pixels : 0.0; }
};

OldPlaceStats RunAtOldPlace(const Sequence& seq, DepthProtocol p, float max_weight = 0.f) {
    const SynthOptions so = ProtocolsOnTheMovedObjectScene::Options();
    const SyntheticScene scene = SynthSequenceScene(so);
    const SyntheticScene still = SyntheticScene::CreateDefault(so.seed);
    const Timestamp late = SynthColorTimestamps(so)[2 * so.num_color_frames / 3];
    const auto ball = static_cast<std::uint8_t>(kSynthMovedObject);
    DepthProtocolOptions o;
    o.protocol = p;
    o.fusion.voxel_size_m = 0.02;
    o.fusion.max_weight = max_weight;
    DepthProtocolRunner runner(seq, o);
    OldPlaceStats s;
    for (std::size_t i = 0; i < seq.depth.size(); ++i) {
        const auto f = runner.Step(i);
        if (!f || f->color_t < late) continue;
        ++s.frames;
        const DepthImage gt = seq.ReadGtDepth(f->color_index);
        const SynthRender now =
            scene.RenderGroundTruth(runner.output_K(), f->world_from_color, f->color_t);
        const SynthRender before = still.RenderGroundTruth(runner.output_K(), f->world_from_color);
        EXPECT_LT(cv::norm(now.depth_m, gt, cv::NORM_INF), 1e-5);  // the GT is the moved scene
        for (int v = 0; v < gt.rows; ++v) {
            for (int u = 0; u < gt.cols; ++u) {
                if (before.object_id(v, u) != ball || now.object_id(v, u) == ball) continue;
                ++s.pixels;
                if (!(f->depth(v, u) > 0.f)) continue;
                ++s.valid;
                s.wrong += std::abs(f->depth(v, u) - gt(v, u)) > 0.05f;
            }
        }
    }
    return s;
}

TEST_F(ProtocolsOnTheMovedObjectScene, CarvingRemovesTheGhostThatIntegrationKeeps) {
    const Sequence seq = OpenSequence(dir_->path().string(), {});
    // The current frame alone is right where it has depth: the old-place mask and GT agree.
    const OldPlaceStats single = RunAtOldPlace(seq, DepthProtocol::kSingle);
    ASSERT_GE(single.frames, 6);
    ASSERT_GT(single.pixels, 3000);  // the old place stays in view (about 2-5 % of each image)
    EXPECT_LT(single.wrong_fraction(), 0.02);  // measured 0.004

    // Plain integration never updates voxels in front of the band: the ghost of the ball stays
    // in front of the table top behind it, whatever the weight cap.
    const OldPlaceStats integrated = RunAtOldPlace(seq, DepthProtocol::kIntegrated);
    EXPECT_GT(integrated.valid_fraction(), 0.9);  // measured 0.951
    EXPECT_GT(integrated.wrong_fraction(), 0.8);  // measured 0.866
    const OldPlaceStats integrated_capped = RunAtOldPlace(seq, DepthProtocol::kIntegrated, 3.f);
    EXPECT_GT(integrated_capped.wrong_fraction(), 0.8);  // measured 0.867

    // Carving averages free space into the ghost. Uncapped, the 10 observations of the ball
    // before the move weigh as much as the at most 10 free-space ones after it, so by the end
    // of the sequence the ghost has only partly gone (measured 0.670 vs 0.866).
    const OldPlaceStats carved = RunAtOldPlace(seq, DepthProtocol::kCarved);
    EXPECT_LT(carved.wrong_fraction(), integrated.wrong_fraction() - 0.1);
    // With a weight cap (the option for scenes that change) a few frames clear it; what stays
    // is where the sensor never measured the background (grazing table top, edge dropouts).
    const OldPlaceStats carved_capped = RunAtOldPlace(seq, DepthProtocol::kCarved, 3.f);
    EXPECT_LT(carved_capped.wrong_fraction(), 0.4);   // measured 0.264
    EXPECT_GT(carved_capped.valid_fraction(), 0.85);  // measured 0.916: not carved into holes
}

TEST(DepthProtocol, NamesRoundTripAndUnknownNamesThrow) {
    for (const auto p :
         {DepthProtocol::kSingle, DepthProtocol::kIntegrated, DepthProtocol::kCarved}) {
        EXPECT_EQ(ParseDepthProtocol(ToString(p)), p);
    }
    EXPECT_THROW(ParseDepthProtocol("fused"), InvalidArgument);
}

}  // namespace
}  // namespace vantage
