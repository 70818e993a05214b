// `vantage demo`, the README's main job, end to end through the binary on a small built-in
// scene: every stage's outputs exist, the headline numbers are the ones the stages wrote, the
// views beat the camera image shown unchanged against the exact eye view, and an earlier run is
// never overwritten without --overwrite. A --dataset that cannot be opened writes nothing (the
// demo on real data is in demo_realdata_test.cpp).
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <string>

#include "tests/support/cli_run.h"
#include "tests/support/temp_dir.h"

namespace vantage::apps {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing::Vantage;

json Load(const fs::path& p) {
    std::ifstream in(p);
    EXPECT_TRUE(in.good()) << p;
    return json::parse(in);
}

constexpr const char* kSmall = "--frames 12 --scene-size 160x120 --size 96x54 --eyes 0.15,0.2";

TEST(Demo, RunsThePipelineAndItsHeadlineNumbersAreTheStagesOwn) {
    vantage::testing::TempDir tmp;
    const fs::path out = tmp.path() / "run";
    const auto r = Vantage("demo --out " + out.string() + " " + kSmall);
    ASSERT_EQ(r.code, 0) << r.out;
    EXPECT_NE(r.out.find("report: " + (out / "report.html").string()), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("[10/10] report done"), std::string::npos) << r.out;  // progress lines

    for (const char* f : {"scene/rgb.txt", "scene/mesh_gt.ply", "info.json", "reconstruction/mesh.ply",
                          "reconstruction/tsdf.vdb", "mesh_eval.json", "depth/single/index.txt",
                          "depth/integrated/index.txt", "depth/carved/index.txt", "dibr_15/summary.json",
                          "dibr_20/summary.json", "dibr_15/view_eval.json", "report.html", "demo.json"}) {
        EXPECT_TRUE(fs::is_regular_file(out / f)) << f;
    }
    const json demo = Load(out / "demo.json");
    const json& h = demo["headline"];
    const json mesh = Load(out / "mesh_eval.json");
    EXPECT_DOUBLE_EQ(h["mesh"]["accuracy_median_mm"].get<double>(),
                     1e3 * mesh["result"]["accuracy_median_m"].get<double>());
    for (const char* p : {"single", "integrated", "carved"}) {
        const json d = Load(out / "depth" / p / "summary.json");
        EXPECT_DOUBLE_EQ(h["depth"][p]["completeness"].get<double>(), d["completeness"]["mean"].get<double>()) << p;
    }
    for (const char* v : {"dibr_15", "dibr_20"}) {
        const json ev = Load(out / v / "view_eval.json");
        const json sum = Load(out / v / "summary.json");
        EXPECT_EQ(ev["frames"], sum["frames"]) << v;
        EXPECT_EQ(ev["per_frame"].size(), sum["per_frame"].size()) << v;
        EXPECT_DOUBLE_EQ(h["views"][v]["psnr_db"].get<double>(), ev["vantage"]["psnr_db_median"].get<double>());
        // The point of the product: the rendered view is closer to what the eye sees than the
        // camera image is (on the full-size scene: 23.6 dB against 16.2 dB at 15 cm).
        EXPECT_GT(ev["vantage"]["psnr_db_median"].get<double>(),
                  ev["camera_image"]["psnr_db_median"].get<double>() + 2.0) << v;
        EXPECT_GT(ev["vantage"]["ssim_median"].get<double>(), ev["camera_image"]["ssim_median"].get<double>()) << v;
    }
    // The whole loop's rate under each protocol (the thesis's frames per second) is the held-out
    // run's own.
    for (const char* p : {"single", "integrated", "carved"}) {
        const json sum = Load(out / (std::string("heldout_") + p) / "summary.json");
        EXPECT_DOUBLE_EQ(h["held_out_views"][p]["frames_per_second"].get<double>(),
                         sum["frames_per_second"]["wall"].get<double>())
            << p;
    }
    // The eye farther from the screen sees a view farther from the camera's.
    EXPECT_LT(h["views"]["dibr_20"]["camera_image_psnr_db"].get<double>(),
              h["views"]["dibr_15"]["camera_image_psnr_db"].get<double>());
    std::ifstream html(out / "report.html");
    const std::string page((std::istreambuf_iterator<char>(html)), std::istreambuf_iterator<char>());
    EXPECT_NE(page.find("Views against the exact eye view"), std::string::npos);
    EXPECT_NE(page.find("Stage times of the run"), std::string::npos);
    EXPECT_NE(page.find("Stage breakdown (dibr_15)"), std::string::npos);
    EXPECT_NE(page.find("Held-out views: frame i rendered into frame i-2"), std::string::npos);
    EXPECT_NE(page.find("<th>PSNR all dB</th><th>frames/s</th>"), std::string::npos);
    // The figure grid of a view: its middle frame stage by stage, then the view itself.
    EXPECT_NE(page.find(", stage by stage</h3>"), std::string::npos);
    for (const char* caption : {"input depth", "restored depth", "warped color", "contour",
                                "filled color", "the view", "difference"}) {
        EXPECT_NE(page.find("<figcaption>" + std::string(caption) + "</figcaption>"),
                  std::string::npos)
            << caption;
    }

    // Run time against error: the fusion sweep over four voxel sizes (with Open3D where the
    // build has its peer, with a note where it has not), the restoration sweeps with OpenCV's
    // fills on the same image, and three view sizes; each plotted point is a number the sweep
    // wrote.
    EXPECT_NE(page.find("<h2>Run time against error</h2>"), std::string::npos);
    const json tr = Load(out / "tradeoffs" / "tradeoffs.json");
    ASSERT_EQ(tr["plots"].size(), 4u);
    const json fusion = Load(out / "tradeoffs" / "fusion" / "fusion.json");
    const bool have_peer = !fusion["context"]["peer"].is_null();
    const json& fusion_series = tr["plots"][0]["series"];
    ASSERT_EQ(fusion_series.size(), have_peer ? 2u : 1u);
    if (!have_peer) {
        EXPECT_NE(page.find("Open3D peer not found"), std::string::npos);
    }
    for (const json& s : fusion_series) {
        ASSERT_EQ(s["points"].size(), 4u) << s["name"];
        for (const json& pt : s["points"]) {
            bool found = false;
            for (const json& row : fusion["rows"]) {
                found |=
                    row["integrate_ms_median"] == pt["x"] &&
                    1e3 * row["eval"]["accuracy_median_m"].get<double>() == pt["y"].get<double>();
            }
            EXPECT_TRUE(found) << s["name"] << " " << pt;
        }
    }
    const json restore = Load(out / "tradeoffs" / "restore.json");
    EXPECT_EQ(restore["size"], json({96, 54}));
    std::map<double, json> by_cap;
    for (const json& pt : restore["sweep"]) {
        if (pt["kind"] == "max_iterations") by_cap[pt["value"].get<double>()] = pt;
    }
    ASSERT_EQ(by_cap.size(), 7u);
    // More iterations cost more and come closer to the minimum: a lower error in the holes.
    EXPECT_GT(by_cap[320]["iterations"].get<int>(), by_cap[5]["iterations"].get<int>());
    EXPECT_LT(by_cap[320]["rmse_mm"].get<double>(), by_cap[5]["rmse_mm"].get<double>());
    std::set<std::string> peers;
    for (const json& s : tr["plots"][1]["series"]) {
        if (s["peer"].get<bool>()) peers.insert(s["name"].get<std::string>());
    }
    EXPECT_EQ(peers, (std::set<std::string>{"OpenCV inpaint Navier-Stokes", "OpenCV inpaint Telea",
                                            "OpenCV FGS normalized convolution"}));
    // The ratio to the best peer is the methods' own numbers.
    double best = 1e300, ours = 0;
    for (const json& m : restore["methods"]) {
        const std::string name = m["method"].get<std::string>();
        if (name == "huber") ours = m["rmse_mm"].get<double>();
        if (m.at("peer").get<bool>()) best = std::min(best, m["rmse_mm"].get<double>());
    }
    ASSERT_FALSE(tr["plots"][1]["ratios"].empty());
    EXPECT_DOUBLE_EQ(tr["plots"][1]["ratios"][0]["value"].get<double>(), ours / best);
    // The views: three sizes, then the TV iteration caps, the defaults and the disocclusion's
    // cap alone.
    const json views = Load(out / "tradeoffs" / "views.json");
    ASSERT_EQ(views.size(), 12u);
    EXPECT_EQ(views[0]["point"], "48x28");
    EXPECT_EQ(views[2]["point"], "192x108");
    EXPECT_EQ(views[3]["point"], "10 it");
    EXPECT_EQ(views[8]["point"], "default");
    EXPECT_EQ(views[9]["point"], "fill 25 it");
    EXPECT_EQ(views[11]["point"], "fill 400 it");
    for (const json& v : views) {
        EXPECT_EQ(v["frames"].get<int>(), 4) << v;  // every output frame of the 12-frame scene
        EXPECT_GT(v["psnr_db_median"].get<double>(), 15.0) << v;
        EXPECT_GT(v["psnr_disoccluded_db_median"].get<double>(), 10.0) << v;
    }
    // The defaults are the full-size point's run (the same options, the same frames).
    EXPECT_DOUBLE_EQ(views[8]["psnr_db_median"].get<double>(),
                     views[1]["psnr_db_median"].get<double>());

    // A second run into the same folder is refused and changes nothing; --overwrite runs.
    const auto before = fs::last_write_time(out / "demo.json");
    const auto again = Vantage("demo --out " + out.string() + " " + kSmall);
    EXPECT_EQ(again.code, 1) << again.out;
    EXPECT_NE(again.out.find("--overwrite"), std::string::npos) << again.out;
    EXPECT_EQ(fs::last_write_time(out / "demo.json"), before);
}

TEST(Demo, RejectsBadArguments) {
    vantage::testing::TempDir tmp;
    const std::string out = (tmp.path() / "run").string();
    for (const std::string bad : {"--eyes 0", "--eyes -0.1", "--size 0x10", "--frames 0", "--frames 6"}) {
        const auto r = Vantage("demo --out " + out + " " + bad);
        EXPECT_EQ(r.code, 2) << bad << ": " << r.out;
        EXPECT_FALSE(fs::exists(fs::path(out) / "demo.json")) << bad;
    }
}

TEST(Demo, ADatasetThatIsNotThereIsAUsageErrorAndWritesNothing) {
    vantage::testing::TempDir tmp;
    const fs::path out = tmp.path() / "run";
    const fs::path missing = tmp.path() / "no_such_dataset";
    const auto r = Vantage("demo --out " + out.string() + " --dataset " + missing.string());
    EXPECT_EQ(r.code, 2) << r.out;
    EXPECT_NE(r.out.find("--dataset " + missing.string() + " is not a folder"), std::string::npos)
        << r.out;
    EXPECT_FALSE(fs::exists(out));

    // A folder that holds no dataset is refused before anything is written, too.
    fs::create_directories(tmp.path() / "empty");
    const auto e =
        Vantage("demo --out " + out.string() + " --dataset " + (tmp.path() / "empty").string());
    EXPECT_NE(e.code, 0) << e.out;
    EXPECT_FALSE(fs::exists(out));

    // The built-in scene's own flags do not combine with a dataset.
    for (const std::string bad :
         {"--seed 3", "--scene-size 160x120", "--frames 0", "--depth-size 0x9"}) {
        const auto b =
            Vantage("demo --out " + out.string() + " --dataset " + tmp.path().string() + " " + bad);
        EXPECT_EQ(b.code, 2) << bad << ": " << b.out;
        EXPECT_FALSE(fs::exists(out)) << bad;
    }
}

}  // namespace
}  // namespace vantage::apps
