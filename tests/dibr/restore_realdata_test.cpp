// Depth restoration on real ground truth (Middlebury 2003 teddy, ../shared/datasets): random
// blob holes punched into the GT depth are filled by colour-weighted Huber-TV with a lower error
// than OpenCV's inpainting (Navier-Stokes and Telea, run here on the same input), and
// `vantage restore` writes its outputs. Outside CI a missing folder skips with its name.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <opencv2/imgproc.hpp>
#include <opencv2/photo.hpp>

#include "apps/restore_command.h"
#include "datasets/readers.h"
#include "dibr/edge_weights.h"
#include "dibr/tv_inpaint.h"
#include "tests/support/shared_datasets.h"
#include "tests/support/temp_dir.h"

namespace vantage {
namespace {

namespace fs = std::filesystem;

ReaderOptions Middlebury() {
    ReaderOptions o;
    o.disparity_scale = 4;
    o.focal_px = 450;
    o.baseline_m = 0.1;
    return o;
}

double Rmse(const cv::Mat1f& out, const DepthImage& gt, const cv::Mat1b& eval) {
    double se = 0;
    int n = 0;
    for (int y = 0; y < gt.rows; ++y) {
        for (int x = 0; x < gt.cols; ++x) {
            if (!eval(y, x)) continue;
            se += (out(y, x) - gt(y, x)) * (out(y, x) - gt(y, x));
            ++n;
        }
    }
    return std::sqrt(se / n);
}

cv::Mat1f CvInpaint(const DepthImage& in, const cv::Mat1b& hole, int flag) {
    cv::Mat1w in16, out16;
    in.convertTo(in16, CV_16U, 1000.0);
    cv::inpaint(in16, hole, out16, 3.0, flag);
    cv::Mat1f out;
    out16.convertTo(out, CV_32F, 1e-3);
    return out;
}

TEST(RestoreRealData, TeddyHuberTvBeatsCvInpaint) {
    const std::string path = testing::SharedDatasetPath("middlebury2003_teddy_cones/teddy");
    VANTAGE_REQUIRE_DATASET_PATH(path);
    const Sequence seq = OpenSequence(path, Middlebury());
    const DepthImage gt = seq.ReadDepth(0);
    const ColorImage color = seq.ReadColor(0);
    cv::Mat1b hole = gt <= 0.f;  // occluded in the GT pair: holes, not evaluated
    cv::RNG rng(5);
    for (int k = 0; k < 40; ++k) {
        cv::ellipse(hole, cv::Point(rng.uniform(0, gt.cols), rng.uniform(0, gt.rows)),
                    cv::Size(rng.uniform(2, 14), rng.uniform(2, 10)), rng.uniform(0, 180), 0, 360,
                    255, -1);
    }
    const cv::Mat1b eval = hole & (gt > 0.f);
    DepthImage in = gt.clone();
    in.setTo(0.f, hole);
    // The restore command's solver and weights (one per direction).
    TvInpainter tv(apps::DefaultTvOptions(apps::RestoreMethod::kHuber));
    const TvInpaintResult r =
        tv.RestoreDepth(in, ComputeTvWeights(color, apps::DefaultRestoreWeights()));
    const double ours = Rmse(r.image, gt, eval);
    const double ns = Rmse(CvInpaint(in, hole, cv::INPAINT_NS), gt, eval);
    const double telea = Rmse(CvInpaint(in, hole, cv::INPAINT_TELEA), gt, eval);
    RecordProperty("rmse_huber_mm", std::to_string(ours * 1e3));
    RecordProperty("rmse_ns_mm", std::to_string(ns * 1e3));
    RecordProperty("rmse_telea_mm", std::to_string(telea * 1e3));
    EXPECT_LT(ours, 0.8 * std::min(ns, telea))
        << "Huber-TV " << ours << " m, NS " << ns << " m, Telea " << telea << " m";
    EXPECT_EQ(r.unfilled_pixels, 0);
}

TEST(RestoreRealData, RestoreCommandWritesDepthAndSummary) {
    const std::string path = testing::SharedDatasetPath("middlebury2003_teddy_cones/teddy");
    VANTAGE_REQUIRE_DATASET_PATH(path);
    testing::TempDir dir;
    apps::RestoreArgs args;
    args.dataset = path;
    args.reader = Middlebury();
    args.out_dir = dir.file("out");
    args.frames = {0};
    args.width = 225;
    args.height = 188;
    args.quiet = true;
    const nlohmann::json j = apps::RunRestore(args);
    ASSERT_EQ(j["frames"].size(), 1u);
    EXPECT_TRUE(j["weighted"].get<bool>());
    EXPECT_TRUE(j["weights"]["per_direction"].get<bool>());
    EXPECT_GT(j["frames"][0]["holes"].get<int>(), 0);
    const std::string png =
        (fs::path(args.out_dir) / j["frames"][0]["file"].get<std::string>()).string();
    EXPECT_TRUE(fs::exists(png)) << png;
    EXPECT_TRUE(fs::exists(fs::path(args.out_dir) / "summary.json"));
    EXPECT_THROW(apps::RunRestore(args), IoError);  // no --overwrite
    args.overwrite = true;
    args.weights.per_direction = false;  // --pixel-weights
    EXPECT_FALSE(apps::RunRestore(args)["weights"]["per_direction"].get<bool>());
    args.method = apps::RestoreMethod::kTgv;
    args.tgv.max_iterations = 50;
    EXPECT_EQ(apps::RunRestore(args)["method"], "tgv");
    EXPECT_THROW(apps::ParseFrameSpec("3:1"), InvalidArgument);
    EXPECT_EQ(apps::ParseFrameSpec("2:8:3"), (std::vector<int>{2, 5}));
    EXPECT_EQ(apps::ParseFrameSpec("4,1"), (std::vector<int>{4, 1}));
    EXPECT_EQ(apps::ParseFrameSpec("3").size(), 3u);
}

}  // namespace
}  // namespace vantage
