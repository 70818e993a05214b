// Readers on small hand-made folders: exact expectations and every kind of bad input.
#include <filesystem>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "datasets/readers.h"
#include "tests/support/temp_dir.h"

namespace vantage {
namespace {

namespace fs = std::filesystem;
using testing::TempDir;
using testing::WriteFile;

void WriteDepth16(const std::string& path, int w, int h, std::uint16_t value) {
    fs::create_directories(fs::path(path).parent_path());
    cv::imwrite(path, cv::Mat_<std::uint16_t>(h, w, value));
}
void WriteRgb(const std::string& path, int w, int h) {
    fs::create_directories(fs::path(path).parent_path());
    cv::imwrite(path, cv::Mat3b(h, w, cv::Vec3b(10, 20, 30)));
}

/// A 3-frame TUM folder: depth at 10 Hz, colour at 30 Hz, ground truth at 100 Hz.
void MakeTum(const TempDir& dir, const std::string& gt_extra = "") {
    std::string rgb = "# colour\n", depth = "# depth\n", gt = "# gt\n";
    for (int i = 0; i < 3; ++i) {
        const std::string name = std::to_string(i);
        depth += "1." + std::to_string(i) + "05 depth/" + name + ".png\n";
        WriteDepth16(dir.file("depth/" + name + ".png"), 8, 6, 5000 * (i + 1));
    }
    for (int i = 0; i < 9; ++i) {
        const std::string name = std::to_string(i);
        char t[32];
        std::snprintf(t, sizeof t, "%.6f", 1.0 + i / 30.0);
        rgb += std::string(t) + " rgb/" + name + ".png\n";
        WriteRgb(dir.file("rgb/" + name + ".png"), 8, 6);
    }
    for (int i = 0; i <= 40; ++i) {
        char line[128];
        std::snprintf(line, sizeof line, "%.2f %.3f 0 0 0 0 0 1\n", 0.98 + i * 0.01, i * 0.01);
        gt += line;
    }
    WriteFile(dir.file("rgb.txt"), rgb);
    WriteFile(dir.file("depth.txt"), depth);
    WriteFile(dir.file("groundtruth.txt"), gt + gt_extra);
}

TEST(TumReader, ReadsStreamsPosesAndDepthScale) {
    TempDir dir;
    MakeTum(dir);
    ReaderOptions opt;
    opt.tum_camera = "fr1";
    const Sequence seq = OpenSequence(dir.path().string(), opt);
    EXPECT_EQ(seq.format, "tum");
    ASSERT_EQ(seq.depth.size(), 3u);
    EXPECT_EQ(seq.color.size(), 9u);
    EXPECT_EQ(seq.depth[1].t, 1'105'000'000LL);
    EXPECT_FLOAT_EQ(seq.depth_K.fx, 517.3f);
    EXPECT_EQ(seq.depth_K.width, 8);
    EXPECT_FLOAT_EQ(seq.ReadDepth(2)(0, 0), 3.0f);  // 15000 / 5000
    // Pose at 1.105 s: linear in x from 0 at 0.98 s, 1 cm per 10 ms -> 0.125 m.
    const auto f = seq.LoadDepthFrame(1);
    ASSERT_TRUE(f.has_value());
    EXPECT_NEAR(f->world_from_cam.translation().x(), 0.125, 1e-9);
    const auto pairs = seq.AssociateDepthToColor(20'000'000);
    ASSERT_EQ(pairs.size(), 3u);
    EXPECT_EQ(pairs[1].second, 3u);  // 1.105 s pairs with colour 3 at 1.1 s
}

TEST(TumReader, FramesOutsideTheTrajectoryAreDroppedNotExtrapolated) {
    TempDir dir;
    MakeTum(dir);
    // Truncate the trajectory to end at 1.15 s: depth frame 2 (1.205 s) has no pose.
    std::string gt = "# gt\n";
    for (int i = 0; i <= 17; ++i) {
        char line[128];
        std::snprintf(line, sizeof line, "%.2f 0 0 0 0 0 0 1\n", 0.98 + i * 0.01);
        gt += line;
    }
    WriteFile(dir.file("groundtruth.txt"), gt);
    const Sequence seq = OpenSequence(dir.path().string());
    EXPECT_TRUE(seq.LoadDepthFrame(1).has_value());
    EXPECT_FALSE(seq.LoadDepthFrame(2).has_value());
}

TEST(TumReader, IclNegativeFyIsMirroredIntoAProperCamera) {
    TempDir dir;
    MakeTum(dir, "");
    // One rotated pose: 90 degrees about z.
    const double s = std::sqrt(0.5);
    char line[256];
    std::snprintf(line, sizeof line, "# gt\n0.9 1 2 3 0 0 %.12f %.12f\n1.3 1 2 3 0 0 %.12f %.12f\n",
                  s, s, s, s);
    WriteFile(dir.file("groundtruth.txt"), line);
    ReaderOptions opt;
    opt.tum_camera = "icl";
    const Sequence seq = OpenSequence(dir.path().string(), opt);
    EXPECT_FLOAT_EQ(seq.depth_K.fy, 480.f);
    const Pose p = *seq.DepthPoseAt(1'000'000'000LL);
    EXPECT_NEAR(p.linear().determinant(), 1.0, 1e-12);
    // World mirrored in y: translation (1, -2, 3); a point seen by the ICL camera at pixel row
    // v maps to the same world point (mirrored) as seen by the flipped camera.
    EXPECT_TRUE(p.translation().isApprox(Eigen::Vector3d(1, -2, 3)));
    const Eigen::Matrix3d S = Eigen::Vector3d(1, -1, 1).asDiagonal();
    const Eigen::Matrix3d R = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    const Eigen::Vector3d p_icl_cam(0.3, 0.2, 2.0);  // ICL camera: v = -480 y / z + cy
    const Eigen::Vector3d world_icl = R * p_icl_cam + Eigen::Vector3d(1, 2, 3);
    const Eigen::Vector3d p_ours = S * p_icl_cam;  // same pixel with fy = +480
    EXPECT_TRUE((p * p_ours).isApprox(S * world_icl, 1e-9));
    bool noted = false;
    for (const auto& n : seq.notes) noted |= n.find("negative fy") != std::string::npos;
    EXPECT_TRUE(noted);
}

TEST(TumReader, BadInputIsATypedErrorWithFileAndLine) {
    {
        TempDir dir;
        MakeTum(dir);
        WriteFile(dir.file("depth.txt"), "# d\n1.0 depth/0.png\n1.1 depth/missing.png\n");
        try {
            OpenSequence(dir.path().string());
            FAIL();
        } catch (const IoError& e) {
            EXPECT_EQ(e.file(), dir.file("depth.txt"));
            EXPECT_EQ(e.line(), 3);
        }
    }
    {
        TempDir dir;
        MakeTum(dir, "2.0 0 0 0 0 0 0\n");  // truncated line
        try {
            OpenSequence(dir.path().string());
            FAIL();
        } catch (const IoError& e) {
            EXPECT_EQ(e.file(), dir.file("groundtruth.txt"));
            EXPECT_EQ(e.line(), 43);
        }
    }
    {
        TempDir dir;
        MakeTum(dir, "2.0 0 0 nan 0 0 0 1\n");
        EXPECT_THROW(OpenSequence(dir.path().string()), IoError);
    }
    {
        TempDir dir;
        MakeTum(dir, "2.0 0 0 0 0 0 0 3\n");  // |q| = 3: not a rotation
        EXPECT_THROW(OpenSequence(dir.path().string()), IoError);
    }
    {
        TempDir dir;
        MakeTum(dir, "0.5 0 0 0 0 0 0 1\n");  // goes back in time
        EXPECT_THROW(OpenSequence(dir.path().string()), IoError);
    }
    {
        TempDir dir;
        MakeTum(dir);
        WriteFile(dir.file("rgb.txt"), "# nothing\n");  // empty stream
        EXPECT_THROW(OpenSequence(dir.path().string()), IoError);
    }
    {
        TempDir dir;
        MakeTum(dir);
        WriteFile(dir.file("depth/1.png"), "\x89PNG\r\n\x1a\ntruncated");  // corrupt image
        const Sequence seq = OpenSequence(dir.path().string());
        EXPECT_THROW(seq.ReadDepth(1), IoError);
        EXPECT_NO_THROW(seq.ReadDepth(0));
    }
    {
        TempDir dir;
        MakeTum(dir);
        WriteDepth16(dir.file("depth/2.png"), 9, 6, 100);  // size differs from the camera
        const Sequence seq = OpenSequence(dir.path().string());
        try {
            seq.ReadDepth(2);
            FAIL();
        } catch (const IoError& e) {
            EXPECT_NE(std::string(e.what()).find("9x6"), std::string::npos);
        }
    }
}

TEST(FramesReader, ReadsPosesAndBothInvalidCodes) {
    TempDir dir;
    WriteFile(dir.file("camera-intrinsics.txt"), "100 0 3.5\n0 100 2.5\n0 0 1\n");
    for (int i = 0; i < 3; ++i) {
        char base[64];
        std::snprintf(base, sizeof base, "frame-%06d", i);
        cv::Mat_<std::uint16_t> d(6, 8, std::uint16_t(1000 + i));
        d(0, 0) = 65535;
        cv::imwrite(dir.file(std::string(base) + ".depth.png"), d);
        WriteRgb(dir.file(std::string(base) + ".color.jpg"), 8, 6);
        WriteFile(dir.file(std::string(base) + ".pose.txt"),
                  "1 0 0 " + std::to_string(i) + "\n0 1 0 0\n0 0 1 0\n0 0 0 1\n");
    }
    ReaderOptions opt;
    opt.period_s = 0.1;
    const Sequence seq = OpenSequence(dir.path().string(), opt);
    EXPECT_EQ(seq.format, "frames");
    ASSERT_EQ(seq.depth.size(), 3u);
    EXPECT_EQ(seq.depth[2].t, 200'000'000LL);
    const DepthImage d = seq.ReadDepth(2);
    EXPECT_EQ(d(0, 0), 0.f);
    EXPECT_FLOAT_EQ(d(1, 1), 1.002f);
    EXPECT_NEAR(seq.LoadDepthFrame(2)->world_from_cam.translation().x(), 2.0, 1e-12);
    EXPECT_EQ(seq.depth_K, (PinholeIntrinsics{100, 100, 3.5f, 2.5f, 8, 6}));

    WriteFile(dir.file("frame-000001.pose.txt"), "1 0 0 0\n0 1 0 0\n0 0 1 0\n");  // truncated
    EXPECT_THROW(OpenSequence(dir.path().string(), opt), IoError);
    WriteFile(dir.file("frame-000001.pose.txt"), "1 0 0 -inf\n0 1 0 0\n0 0 1 0\n0 0 0 1\n");
    EXPECT_THROW(OpenSequence(dir.path().string(), opt), IoError);
    WriteFile(dir.file("frame-000001.pose.txt"), "1 0 0 0\n0 2 0 0\n0 0 1 0\n0 0 0 1\n");
    EXPECT_THROW(OpenSequence(dir.path().string(), opt), IoError);
    fs::remove(dir.file("camera-intrinsics.txt"));
    EXPECT_THROW(OpenSequence(dir.path().string(), opt), IoError);
}

TEST(RedwoodReader, TruncatedLogIsAnError) {
    TempDir dir;
    WriteDepth16(dir.file("depth/0.png"), 8, 6, 1000);
    WriteRgb(dir.file("color/0.jpg"), 8, 6);
    WriteFile(dir.file("trajectory.log"), "0 0 1\n1 0 0 0\n0 1 0 0\n");
    try {
        OpenSequence(dir.path().string());
        FAIL();
    } catch (const IoError& e) {
        EXPECT_EQ(e.file(), dir.file("trajectory.log"));
    }
    WriteFile(dir.file("trajectory.log"), "0 0 1\n1 0 0 0\n0 1 0 0\n0 0 1 0.5\n0 0 0 1\n");
    const Sequence seq = OpenSequence(dir.path().string());
    EXPECT_EQ(seq.format, "redwood");
    EXPECT_FLOAT_EQ(seq.depth_K.fx, 525.f);  // no camera JSON: PrimeSense default, noted
    EXPECT_NEAR(seq.LoadDepthFrame(0)->world_from_cam.translation().z(), 0.5, 1e-12);
    EXPECT_FLOAT_EQ(seq.ReadDepth(0)(3, 3), 1.f);
}

TEST(MiddleburyReader, DepthFromDisparityAndBaselinePoses) {
    TempDir dir;
    for (int v : {2, 4, 6}) WriteRgb(dir.file("im" + std::to_string(v) + ".png"), 8, 6);
    cv::imwrite(dir.file("disp2.pgm"), cv::Mat1b(6, 8, 80));  // 20 px
    cv::imwrite(dir.file("disp6.pgm"), cv::Mat1b(6, 8, 40));  // 10 px
    ReaderOptions opt;
    opt.focal_px = 500;
    opt.baseline_m = 0.16;
    const Sequence seq = OpenSequence(dir.path().string(), opt);
    EXPECT_EQ(seq.format, "middlebury");
    ASSERT_EQ(seq.depth.size(), 2u);
    ASSERT_EQ(seq.color.size(), 3u);
    EXPECT_FLOAT_EQ(seq.ReadDepth(0)(0, 0), 500 * 0.16f / 20);  // 4 m
    EXPECT_FLOAT_EQ(seq.ReadDepth(1)(0, 0), 500 * 0.16f / 10);
    EXPECT_NEAR(seq.DepthPoseAt(seq.depth[1].t)->translation().x(), 0.16, 1e-12);
    // View 4 sits halfway along the baseline.
    EXPECT_NEAR(seq.ColorPoseAt(seq.color[2].t)->translation().x(), 0.08, 1e-12);
    EXPECT_EQ(seq.color[2].path, dir.file("im4.png"));
}

TEST(OpenSequence, UnknownOrAmbiguousFoldersAndBadOptions) {
    TempDir dir;
    EXPECT_THROW(OpenSequence(dir.file("nope")), IoError);
    EXPECT_THROW(OpenSequence(dir.path().string()), IoError);
    ReaderOptions bad;
    bad.period_s = -1;
    EXPECT_THROW(OpenSequence(dir.path().string(), bad), InvalidArgument);
    ReaderOptions preset;
    preset.tum_camera = "fr9";
    EXPECT_THROW(preset.Validate(), InvalidArgument);
    EXPECT_THROW(ParseDatasetFormat("kitti"), InvalidArgument);
    EXPECT_EQ(ParseDatasetFormat("7scenes"), DatasetFormat::kFrames);
}

}  // namespace
}  // namespace vantage
