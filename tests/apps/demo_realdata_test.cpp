// `vantage demo --dataset` on real data (SUN3D studyroom, a few frames at a small size): the
// stages that need the built-in scene's ground truth are named as skipped, every stage that can
// run does so on exactly the frames asked for, the headline numbers are the stages' own, and the
// report renders the run. On Replica, which ships a ground-truth mesh, the mesh is scored.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include "apps/commands.h"
#include "apps/dibr_command.h"
#include "datasets/image_io.h"
#include "tests/support/shared_datasets.h"
#include "tests/support/temp_dir.h"

namespace vantage::apps {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

json Load(const fs::path& p) {
    std::ifstream in(p);
    EXPECT_TRUE(in.good()) << p;
    return json::parse(in);
}

/// The demo on the first 6 frames of a dataset: views of view_w x view_h, depth maps of
/// depth_w x depth_h, no progress lines.
DemoArgs SixFrames(const std::string& dataset,
                   const std::string& out,
                   int view_w,
                   int view_h,
                   int depth_w,
                   int depth_h) {
    DemoArgs args;
    args.out_dir = out;
    args.dataset = dataset;
    args.max_frames = 6;
    args.view_width = view_w;
    args.view_height = view_h;
    args.depth_width = depth_w;
    args.depth_height = depth_h;
    args.quiet = true;
    return args;
}

TEST(DemoRealData, Sun3dStudyroomRunsWithoutGroundTruthStages) {
    VANTAGE_REQUIRE_SHARED_DATASET(path, "sun3d_studyroom");
    testing::TempDir tmp;
    const DemoArgs args = SixFrames(path, tmp.file("run"), 96, 72, 160, 120);
    const json j = RunDemo(args);
    const fs::path out(args.out_dir);

    // The skipped stages are named, with nothing of them on disk.
    ASSERT_TRUE(j["skipped_stages"].is_object());
    EXPECT_TRUE(j["skipped_stages"].contains("eval mesh"));
    EXPECT_TRUE(j["skipped_stages"].contains("view scores"));
    EXPECT_FALSE(fs::exists(out / "scene"));
    EXPECT_FALSE(fs::exists(out / "mesh_eval.json"));
    EXPECT_FALSE(fs::exists(out / "dibr_15" / "view_eval.json"));
    EXPECT_TRUE(j["headline"]["mesh"]["accuracy_median_mm"].is_null());
    EXPECT_TRUE(j["headline"]["views"]["dibr_15"]["psnr_db"].is_null());
    EXPECT_EQ(j["dataset"]["depth_frames_used"].get<int>(), 6);
    EXPECT_FALSE(j["stage_seconds"].contains("synth"));
    EXPECT_FALSE(j["stage_seconds"].contains("eval mesh"));

    // Every stage used the first 6 frames, at the sizes asked for.
    EXPECT_EQ(Load(out / "reconstruction" / "summary.json")["frames_fused"].get<int>(), 6);
    EXPECT_EQ(j["depth_size"], json({160, 120}));
    for (const char* p : {"single", "integrated", "carved"}) {
        const json d = Load(out / "depth" / p / "summary.json");
        EXPECT_EQ(d["frames"].get<int>(), 6) << p;
        EXPECT_EQ(d["size"], json({160, 120})) << p;
        EXPECT_TRUE(d["accuracy"].is_null()) << p;  // no ground-truth depth
        EXPECT_DOUBLE_EQ(j["headline"]["depth"][p]["completeness"].get<double>(),
                         d["completeness"]["mean"].get<double>())
            << p;
        EXPECT_GT(j["headline"]["depth"][p]["frames_per_second"].get<double>(), 0) << p;
    }
    // The study room is seen at 1-3 m, well inside the sensor's range: most pixels have depth
    // under every protocol (0.90 single, 0.81 integrated on these 6 frames; an empty or
    // misplaced volume gives far less).
    for (const char* p : {"single", "integrated", "carved"}) {
        EXPECT_GT(j["headline"]["depth"][p]["completeness"].get<double>(), 0.6) << p;
    }
    for (const char* v : {"dibr_15", "dibr_20"}) {
        const json s = Load(out / v / "summary.json");
        EXPECT_EQ(s["frames"].get<int>(), 6) << v;
        EXPECT_EQ(s["size"], json({96, 72})) << v;
    }

    // Held-out views: 6 frames give 4 views into the frame two earlier; the PSNR is the
    // summary's, and a plausible one for real frames 2 apart (a wrong pose or a colour swap
    // gives well under 15 dB, identical images +inf).
    for (const char* p : {"single", "integrated", "carved"}) {
        const json s = Load(out / (std::string("heldout_") + p) / "summary.json");
        EXPECT_EQ(s["frames"].get<int>(), 4) << p;
        EXPECT_EQ(s["frames_without_target"].get<int>(), 2) << p;
        const json& psnr = j["headline"]["held_out_views"][p]["psnr_overlap_db"];
        ASSERT_TRUE(psnr.is_number()) << p;
        EXPECT_TRUE(std::isfinite(psnr.get<double>())) << p;
        EXPECT_DOUBLE_EQ(psnr.get<double>(), s["quality"]["psnr_overlap_db_median"].get<double>())
            << p;
        EXPECT_GT(psnr.get<double>(), 15.0) << p;
        EXPECT_LT(psnr.get<double>(), 60.0) << p;
        // The whole loop's rate under the protocol is the view summary's own.
        EXPECT_DOUBLE_EQ(j["headline"]["held_out_views"][p]["frames_per_second"].get<double>(),
                         s["frames_per_second"]["wall"].get<double>())
            << p;
        EXPECT_GT(s["frames_per_second"]["wall"].get<double>(), 0.0) << p;
    }
    // The point of the warp: frame i rendered into frame i-2 is closer to the real frame i-2
    // than frame i shown unchanged. Views 2 and 3 are frames 4 and 5, whose targets (frames 2
    // and 3) were views themselves, so their input colours are on disk. (Measured: 23-27 dB
    // against 18 dB unchanged.)
    for (const char* p : {"single", "integrated", "carved"}) {
        const fs::path dir = out / (std::string("heldout_") + p);
        const json per_frame = Load(dir / "summary.json")["per_frame"];
        ASSERT_EQ(per_frame.size(), 4u) << p;
        for (std::size_t k = 2; k < 4; ++k) {
            const auto input = [&](std::size_t i) {
                const std::string t = per_frame[i]["t"].get<std::string>();
                return ReadColorImage((dir / "stages" / (t + "_b_input_color.png")).string());
            };
            const double unchanged = Psnr(input(k), input(k - 2));
            EXPECT_GT(per_frame[k]["psnr_all_db"].get<double>(), unchanged + 3.0)
                << p << " view " << k;
        }
    }
    const json& stage_ms = j["headline"]["stage_ms"];
    for (const char* k : {"restore", "warp", "disocclusion", "fusion", "raycast"}) {
        EXPECT_GT(stage_ms[k].get<double>(), 0) << k;
    }

    // The report renders the run and says what the dataset cannot give.
    std::ifstream html(out / "report.html");
    const std::string page((std::istreambuf_iterator<char>(html)),
                           std::istreambuf_iterator<char>());
    EXPECT_NE(page.find("Depth protocols"), std::string::npos);
    EXPECT_NE(page.find("Held-out views: frame i rendered into frame i-2"), std::string::npos);
    EXPECT_NE(page.find("Stage breakdown (dibr_15)"), std::string::npos);
    EXPECT_NE(page.find("Scores against the exact eye view: not available for this dataset"),
              std::string::npos);
    EXPECT_NE(page.find("Mesh accuracy and completeness: not available for this dataset"),
              std::string::npos);
    EXPECT_EQ(Load(out / "demo.json")["report"], j["report"]);

    // The sweeps that real data allows: restoration against the sensor's own depth in punched
    // holes, and view size against the held-out PSNR; the fusion sweep needs a ground-truth
    // mesh, and the run says so.
    const json tr = Load(out / "tradeoffs" / "tradeoffs.json");
    ASSERT_EQ(tr["plots"].size(), 3u);
    EXPECT_EQ(tr["notes"].size(), 1u);
    EXPECT_NE(page.find("fusion sweep: the dataset has no ground-truth mesh"), std::string::npos);
    const json restore = Load(out / "tradeoffs" / "restore.json");
    EXPECT_EQ(restore["reference"], "the sensor's own depth");
    EXPECT_EQ(restore["size"], json({96, 72}));
    EXPECT_GT(restore["evaluated_pixels"].get<int>(), 0);
    const json views = Load(out / "tradeoffs" / "views.json");
    // Three sizes, five iteration caps, the defaults, three disocclusion caps.
    ASSERT_EQ(views.size(), 12u);
    for (const json& v : views) {
        EXPECT_EQ(v["frames"].get<int>(), 4) << v;  // 6 frames: 4 views into the frame 2 earlier
        EXPECT_GT(v["psnr_db_median"].get<double>(), 15.0) << v;
        // No exact eye view, so no disoccluded PSNR: held-out views have no holes to score.
        EXPECT_TRUE(v["psnr_disoccluded_db_median"].is_null()) << v;
    }

    const std::string text = FormatDemo(j);
    EXPECT_NE(text.find("mesh: accuracy not available for this dataset"), std::string::npos)
        << text;
    EXPECT_NE(text.find("frame i rendered into frame i-2 (carved depth): PSNR"), std::string::npos)
        << text;
}

}  // namespace
}  // namespace vantage::apps

namespace vantage::apps {
namespace {

// Replica ships its ground-truth mesh (office0_mesh.ply): the demo scores the reconstruction
// against it as it does on the built-in scene. GT depth makes the integrated depth exact to
// about a millimetre.
TEST(DemoRealData, ReplicaScoresTheMeshAgainstTheGroundTruthMeshItShipsWith) {
    VANTAGE_REQUIRE_SHARED_DATASET(path, "replica_office0");
    testing::TempDir tmp;
    DemoArgs args = SixFrames(path, tmp.file("run"), 96, 54, 160, 90);
    // The sweeps would double the run time; they run on SUN3D above and on the built-in scene,
    // and the fusion sweep's children on a small scene in bench_test.cpp.
    args.tradeoffs = false;
    const json j = RunDemo(args);
    const fs::path out(args.out_dir);
    EXPECT_FALSE(j["skipped_stages"].contains("eval mesh"));
    EXPECT_TRUE(j["skipped_stages"].contains("view scores"));
    EXPECT_FALSE(fs::exists(out / "tradeoffs"));
    const json mesh = Load(out / "mesh_eval.json");
    EXPECT_EQ(fs::path(mesh["gt"]["path"].get<std::string>()).filename(), "office0_mesh.ply")
        << mesh["gt"];
    const json& r = mesh["result"];
    // 1 cm voxels on exact depth: 1.6 mm over 30 frames; a shifted or mirrored volume is
    // centimetres off.
    EXPECT_LT(r["accuracy_median_m"].get<double>(), 0.004);
    EXPECT_GT(r["completeness"].get<double>(), 0.05);  // 6 frames see a part of the room
    EXPECT_DOUBLE_EQ(j["headline"]["mesh"]["accuracy_median_mm"].get<double>(),
                     1e3 * r["accuracy_median_m"].get<double>());
    const json d = Load(out / "depth" / "integrated" / "summary.json");
    ASSERT_TRUE(d["accuracy"].is_object());  // Replica has GT depth
    EXPECT_LT(d["accuracy"]["median_abs_m"].get<double>(), 0.003);
    std::ifstream html(out / "report.html");
    const std::string page((std::istreambuf_iterator<char>(html)),
                           std::istreambuf_iterator<char>());
    EXPECT_NE(page.find("mesh accuracy vs GT"), std::string::npos);
    EXPECT_EQ(page.find("Mesh accuracy and completeness: not available"), std::string::npos);
}

}  // namespace
}  // namespace vantage::apps
