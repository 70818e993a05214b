// `vantage dibr` end to end on a tiny built-in scene: outputs, summary and argument errors.

#include <gtest/gtest.h>

#include <filesystem>

#include "apps/dibr_command.h"
#include "datasets/synthetic.h"
#include "tests/support/temp_dir.h"

namespace vantage {
namespace {

namespace fs = std::filesystem;

class DibrCommand : public ::testing::Test {
   protected:
    void SetUp() override {
        SynthOptions o;
        o.num_color_frames = 8;  // 0.233 s: 3 depth frames at 10 Hz (0.02, 0.12, 0.22 s)
        o.width = 160;
        o.height = 120;
        WriteSyntheticSequence(o, scene_.path().string());
    }
    apps::DibrArgs Args(const std::string& out) const {
        apps::DibrArgs a;
        a.dataset = scene_.path().string();
        a.out_dir = out;
        a.depth.protocol = DepthProtocol::kSingle;
        a.quiet = true;
        return a;
    }
    testing::TempDir scene_, out_;
};

TEST_F(DibrCommand, WritesViewsStagesAndSummary) {
    apps::DibrArgs a = Args(out_.file("v"));
    a.save_stages = true;
    const nlohmann::json j = apps::RunDibr(a);
    EXPECT_EQ(j["frames"].get<int>(), 3);
    EXPECT_EQ(j["target"]["mode"], "screen");
    EXPECT_GT(j["frames_per_second"]["pipeline"].get<double>(), 0.0);
    for (const char* stage : {"restore", "warp", "disocclusion"}) {
        EXPECT_GT(j["timing_ms"][stage]["median"].get<double>(), 0.0) << stage;
    }
    EXPECT_EQ(std::distance(fs::directory_iterator(out_.path() / "v" / "color"),
                            fs::directory_iterator()),
              3);
    EXPECT_EQ(std::distance(fs::directory_iterator(out_.path() / "v" / "stages"),
                            fs::directory_iterator()),
              3 * 10);
    EXPECT_TRUE(fs::exists(out_.path() / "v" / "summary.json"));
    // Existing outputs are kept unless asked.
    EXPECT_THROW(apps::RunDibr(a), IoError);
}

TEST_F(DibrCommand, TargetOffsetScoresAgainstTheEarlierFrame) {
    apps::DibrArgs a = Args(out_.file("o"));
    a.target_offset = -1;
    const nlohmann::json j = apps::RunDibr(a);
    EXPECT_EQ(j["frames"].get<int>(), 2);
    EXPECT_EQ(j["frames_without_target"].get<int>(), 1);
    EXPECT_GT(j["quality"]["psnr_overlap_db_median"].get<double>(), 15.0);
}

TEST_F(DibrCommand, RejectsBadArguments) {
    apps::DibrArgs a = Args(out_.file("bad"));
    a.eye_in_screen_m = {0, 0, -0.1};
    EXPECT_THROW(apps::RunDibr(a), InvalidArgument);
    a = Args(out_.file("bad"));
    a.target_offset = 2;
    EXPECT_THROW(apps::RunDibr(a), InvalidArgument);
    a = Args(out_.file("bad"));
    a.history = true;  // needs a volume
    EXPECT_THROW(apps::RunDibr(a), InvalidArgument);
}

TEST(DisoccludedPixels, ASidewaysShiftLeavesTheBorderTheSourceNeverSawOut) {
    // Target camera 0.1 m right of the source, a plane at 2 m: target pixel u sees what source
    // pixel u + f 0.1 / 2 = u + 5 sees, so columns 95-99 lie outside the source image.
    PinholeIntrinsics K;
    K.width = 100;
    K.height = 60;
    K.fx = K.fy = 100.f;
    K.cx = 49.5f;
    K.cy = 29.5f;
    VirtualCamera cam;
    cam.K = K;
    cam.source_from_virtual.translation() = Eigen::Vector3d(0.1, 0, 0);
    DepthImage depth(K.height, K.width, 2.f);
    depth(10, 20) = 0.f;  // no ground truth: in neither set
    cv::Mat1b holes(K.height, K.width, 255);
    holes(30, 40) = 0;  // not a hole
    const cv::Mat1b d = apps::DisoccludedPixels(holes, depth, K, cam);
    for (int v = 0; v < K.height; ++v) {
        for (int u = 0; u < K.width; ++u) {
            const bool want = u <= 94 && !(v == 10 && u == 20) && !(v == 30 && u == 40);
            ASSERT_EQ(d(v, u) != 0, want) << u << "," << v;
        }
    }
    // The opposite shift moves the unseen strip to the left border.
    cam.source_from_virtual.translation() = Eigen::Vector3d(-0.1, 0, 0);
    const cv::Mat1b l = apps::DisoccludedPixels(holes, depth, K, cam);
    EXPECT_EQ(cv::countNonZero(l.colRange(0, 5)), 0);
    EXPECT_EQ(cv::countNonZero(l.colRange(5, K.width)), 95 * K.height - 2);
}

}  // namespace
}  // namespace vantage
