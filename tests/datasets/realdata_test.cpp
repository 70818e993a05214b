// Every reader on the real datasets in ../shared/datasets: counts, intrinsics, one known depth
// value per dataset (read independently from the raw PNG/PGM bytes), and the pose convention
// checked by reprojection. Outside CI a missing folder skips with its name.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <vector>

#include "datasets/internal/png_decode.h"
#include "datasets/readers.h"
#include "datasets/sequence_stats.h"
#include "tests/support/shared_datasets.h"

namespace vantage {
namespace {

namespace fs = std::filesystem;

ReprojectionCheck Reproject(const Sequence& seq, std::size_t a, std::size_t b) {
    const auto fa = seq.LoadDepthFrame(a), fb = seq.LoadDepthFrame(b);
    EXPECT_TRUE(fa && fb);
    return CheckReprojection(*fa, *fb);
}

TEST(RealData, SevenScenesRedkitchen) {
    const std::string path = testing::SharedDatasetPath("7scenes_redkitchen");
    VANTAGE_REQUIRE_DATASET_PATH(path);
    const Sequence seq = OpenSequence(path);
    EXPECT_EQ(seq.format, "frames");
    EXPECT_EQ(seq.depth.size(), 300u);
    EXPECT_EQ(seq.color.size(), 300u);
    EXPECT_EQ(seq.trajectory.size(), 300u);
    EXPECT_EQ(seq.depth_K, (PinholeIntrinsics{585, 585, 320, 240, 640, 480}));
    EXPECT_FLOAT_EQ(seq.ReadDepth(0)(240, 320), 1.382f);  // raw 1382 mm
    EXPECT_FLOAT_EQ(seq.ReadDepth(0)(100, 100), 2.215f);  // raw 2215 mm
    // Camera-to-world as stored: frame 0 vs 40 agree to millimetres (SOURCE.txt: 7 mm).
    const ReprojectionCheck rc = Reproject(seq, 0, 40);
    EXPECT_GT(rc.points, 10000u);
    EXPECT_LT(rc.median_abs_dz_m, 0.02);
    EXPECT_GT(rc.inlier_fraction, 0.9);
    // 65535 is invalid too: no depth beyond the sensor's range ever appears.
    const DepthStats ds = ComputeDepthStats(seq, 10);
    EXPECT_LT(ds.max_m, 10.f);
    EXPECT_GT(ds.min_m, 0.f);
    EXPECT_GT(ds.valid_fraction, 0.8);
    EXPECT_LT(ds.valid_fraction, 0.97);
}

TEST(RealData, Sun3dStudyroomThroughItsWrapperFolder) {
    const std::string path = testing::SharedDatasetPath("sun3d_studyroom");
    VANTAGE_REQUIRE_DATASET_PATH(path);
    const Sequence seq = OpenSequence(path);  // descends into fragment-1-rgbd-frames
    EXPECT_EQ(seq.format, "frames");
    EXPECT_EQ(fs::path(seq.root).filename(), "fragment-1-rgbd-frames");
    EXPECT_EQ(seq.depth.size(), 50u);
    EXPECT_EQ(seq.color.size(), 50u);
    EXPECT_FLOAT_EQ(seq.depth_K.fx, 570.342205f);  // camera-intrinsics.txt of the parent folder
    EXPECT_FLOAT_EQ(seq.depth_K.cx, 320.f);
    EXPECT_FLOAT_EQ(seq.ReadDepth(0)(240, 320), 4.041f);  // frame-000935, raw 4041 mm
    EXPECT_EQ(fs::path(seq.color[0].path).filename(), "frame-000935.color.png");
    // SfM poses at ~3.5 m: SOURCE.txt reports 3.5 cm median for 945 -> 935.
    const ReprojectionCheck rc = Reproject(seq, 10, 0);
    EXPECT_LT(rc.median_abs_dz_m, 0.05);
}

TEST(RealData, IclNuimLivingroomOpen3dLayout) {
    const std::string path = testing::SharedDatasetPath("icl_nuim_livingroom1_open3d");
    VANTAGE_REQUIRE_DATASET_PATH(path);
    const Sequence seq = OpenSequence(path);  // descends into RGBD/
    EXPECT_EQ(seq.format, "redwood");
    EXPECT_EQ(seq.depth.size(), 5u);
    EXPECT_EQ(seq.trajectory.size(), 5u);
    // camera_primesense.json sits in the parent folder.
    EXPECT_EQ(seq.depth_K, (PinholeIntrinsics{525, 525, 319.5f, 239.5f, 640, 480}));
    EXPECT_FLOAT_EQ(seq.ReadDepth(0)(240, 320), 2.195f);
    EXPECT_FLOAT_EQ(seq.ReadDepth(0)(100, 100), 1.370f);
    const ReprojectionCheck rc = Reproject(seq, 0, 4);
    EXPECT_LT(rc.median_abs_dz_m, 0.01);  // SOURCE.txt: 5.6 mm
}

TEST(RealData, ReplicaOffice0) {
    const std::string path = testing::SharedDatasetPath("replica_office0");
    VANTAGE_REQUIRE_DATASET_PATH(path);
    const Sequence seq = OpenSequence(path);  // descends into office0/
    EXPECT_EQ(seq.format, "replica");
    EXPECT_EQ(seq.depth.size(), 4u);
    EXPECT_EQ(seq.color.size(), 4u);
    EXPECT_EQ(seq.gt_depth.size(), 4u);  // rendered depth is exact
    EXPECT_EQ(seq.trajectory.size(), 2000u);
    EXPECT_EQ(seq.depth_K, (PinholeIntrinsics{600, 600, 599.5f, 339.5f, 1200, 680}));
    EXPECT_FLOAT_EQ(seq.ReadDepth(0)(340, 600), static_cast<float>(18294 / 6553.5));
    const ReprojectionCheck rc = Reproject(seq, 3, 0);
    EXPECT_LT(rc.median_abs_dz_m, 0.002);  // SOURCE.txt: 0.6 mm
}

TEST(RealData, MiddleburyTeddyAndCones) {
    const std::string root = testing::SharedDatasetPath("middlebury2003_teddy_cones");
    VANTAGE_REQUIRE_DATASET_PATH(root);
    // The wrapper holds two sets: it must be named, not guessed.
    EXPECT_THROW(OpenSequence(root), IoError);
    ReaderOptions opt;
    opt.disparity_scale = 4;
    opt.focal_px = 450;
    opt.baseline_m = 0.1;
    const Sequence teddy = OpenSequence(root + "/teddy", opt);
    EXPECT_EQ(teddy.format, "middlebury");
    EXPECT_EQ(teddy.depth.size(), 2u);
    EXPECT_EQ(teddy.depth_K.width, 450);
    EXPECT_EQ(teddy.depth_K.height, 375);
    // disp2.pgm (225, 187) = 125 -> 31.25 px -> 450 * 0.1 / 31.25 m.
    EXPECT_FLOAT_EQ(teddy.ReadDepth(0)(187, 225), static_cast<float>(45.0 / 31.25));
    EXPECT_EQ(fs::path(teddy.color[0].path).filename(), "im2.png");
    EXPECT_NEAR(teddy.DepthPoseAt(teddy.depth[1].t)->translation().x(), 0.1, 1e-12);
    // Rectified pair: view 2's depth reprojected into view 6 lands on matching depth.
    const ReprojectionCheck rc = Reproject(teddy, 0, 1);
    EXPECT_GT(rc.inlier_fraction, 0.8);
    const Sequence cones = OpenSequence(root + "/cones", opt);
    EXPECT_EQ(cones.depth.size(), 2u);
    EXPECT_GT(ComputeDepthStats(cones, 2).valid_fraction, 0.9);
}

// Every dataset's PNG frames (a sample of each folder) take the fast decoder, and it gives
// OpenCV's pixels: 16-bit depth as the readers ask for it, 8-bit colour as BGR.
TEST(RealData, PngFramesDecodeFastAndAsOpenCvDoes) {
    const std::string root = testing::SharedDatasetPath("");
    VANTAGE_REQUIRE_DATASET_PATH(root);
    std::map<fs::path, std::vector<fs::path>> by_folder;
    for (const auto& e : fs::recursive_directory_iterator(root)) {
        if (e.is_regular_file() && e.path().extension() == ".png")
            by_folder[e.path().parent_path()].push_back(e.path());
    }
    std::vector<fs::path> pngs;  // up to 12 spread over each folder's frames
    for (auto& [folder, files] : by_folder) {
        std::sort(files.begin(), files.end());
        const std::size_t step = std::max<std::size_t>(1, files.size() / 12);
        for (std::size_t i = 0; i < files.size(); i += step) pngs.push_back(files[i]);
    }
    ASSERT_GT(pngs.size(), 30u);
    std::size_t checked = 0, gray16 = 0, rgb8 = 0;
    for (std::size_t i = 0; i < pngs.size(); ++i) {
        std::ifstream in(pngs[i], std::ios::binary);
        const std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)), {});
        const cv::Mat probe = cv::imdecode(bytes, cv::IMREAD_UNCHANGED);
        ASSERT_FALSE(probe.empty()) << pngs[i];
        const int flags =
            probe.channels() == 1 ? (cv::IMREAD_ANYDEPTH | cv::IMREAD_GRAYSCALE) : cv::IMREAD_COLOR;
        const std::optional<cv::Mat> fast = internal::DecodePng(bytes.data(), bytes.size(), flags);
        ASSERT_TRUE(fast.has_value()) << pngs[i] << " left to OpenCV";
        const cv::Mat ref = cv::imdecode(bytes, flags);
        ASSERT_EQ(fast->type(), ref.type()) << pngs[i];
        ASSERT_EQ(fast->size(), ref.size()) << pngs[i];
        EXPECT_EQ(cv::norm(*fast, ref, cv::NORM_INF), 0) << pngs[i];
        gray16 += fast->type() == CV_16UC1;
        rgb8 += fast->type() == CV_8UC3;
        ++checked;
    }
    EXPECT_GT(gray16, 20u);  // 7-Scenes, ICL-NUIM, Replica and SUN3D depth
    EXPECT_GT(rgb8, 10u);    // Middlebury and SUN3D colour
    EXPECT_EQ(checked, gray16 + rgb8);
}

}  // namespace
}  // namespace vantage
