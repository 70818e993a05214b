// The benchmarks the demo's sweeps call, in this process: the fusion sweep runs the vantage
// binary it is given (this test binary is not vantage), a path that cannot run is refused before
// anything is written, and the restoration trade-off flags OpenCV's methods as the peers.
#include <gtest/gtest.h>

#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <string>

#include "apps/bench_fusion.h"
#include "apps/commands.h"
#include "apps/restore_command.h"
#include "datasets/error.h"
#include "datasets/synthetic.h"
#include "tests/support/temp_dir.h"

namespace vantage::apps {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

TEST(BenchFusion, RunsTheVantageBinaryItIsGiven) {
    vantage::testing::TempDir tmp;
    SynthArgs synth;
    synth.out_dir = tmp.file("scene");
    synth.options.num_color_frames = 9;  // 3 depth frames
    synth.options.width = 96;
    synth.options.height = 72;
    RunSynth(synth);

    BenchFusionArgs a;
    a.datasets = {synth.out_dir};
    a.voxel_sizes_m = {0.04};
    a.max_frames = 3;
    a.carve = false;
    a.peer = tmp.file("no_peer");  // vantage only
    a.vantage_exe = VANTAGE_BINARY;
    a.out_dir = tmp.file("bench");
    a.quiet = true;
    const json j = RunBenchFusion(a);
    EXPECT_EQ(j["context"]["vantage"], VANTAGE_BINARY);
    ASSERT_EQ(j["runs"].size(), 1u);
    EXPECT_EQ(j["runs"][0]["exit_code"], 0) << j["runs"][0];
    ASSERT_EQ(j["rows"].size(), 1u);
    const json& row = j["rows"][0];
    EXPECT_EQ(row["engine"], "vantage");
    EXPECT_EQ(row["runs_ok"], 1);
    EXPECT_EQ(row["frames"], 3);
    EXPECT_TRUE(row["integrate_ms_median"].is_number()) << row;
    // The child's mesh is scored against the scene's own ground-truth mesh: 4 cm voxels on
    // exact depth land well within a voxel of it.
    ASSERT_TRUE(row["eval"].is_object()) << row;
    EXPECT_LT(row["eval"]["accuracy_median_m"].get<double>(), 0.04);
    EXPECT_TRUE(fs::is_regular_file(fs::path(j["runs"][0]["out"].get<std::string>()) / "mesh.ply"));
}

TEST(BenchFusion, AVantageExeThatCannotRunIsRefusedBeforeAnythingIsWritten) {
    vantage::testing::TempDir tmp;
    BenchFusionArgs a;
    a.datasets = {"builtin"};
    a.vantage_exe = tmp.file("no_such_vantage");
    a.out_dir = tmp.file("bench");
    a.quiet = true;
    EXPECT_THROW(RunBenchFusion(a), InvalidArgument);
    EXPECT_FALSE(fs::exists(a.out_dir));

    // The demo checks the binary it passes to the fusion sweep with its other arguments.
    DemoArgs d;
    d.out_dir = tmp.file("demo");
    d.vantage_exe = a.vantage_exe;
    d.quiet = true;
    EXPECT_THROW(RunDemo(d), InvalidArgument);
    EXPECT_FALSE(fs::exists(d.out_dir));
}

TEST(RestoreTradeoff, ThePeersAreOpenCvsMethods) {
    const SyntheticScene scene = SyntheticScene::CreateDefault(1);
    const PinholeIntrinsics K = SyntheticScene::Intrinsics(64, 48);
    const SynthRender r = scene.RenderGroundTruth(K, scene.CameraAt(kSynthEpochNs));
    const json t = RunRestoreTradeoff(r.depth_m, r.color, K, 0.10, 1, 1);
    std::map<std::string, bool> peer;
    for (const json& m : t.at("methods")) {
        peer[m.at("method").get<std::string>()] = m.at("peer").get<bool>();
    }
    EXPECT_EQ(peer, (std::map<std::string, bool>{{"huber", false},
                                                 {"tv", false},
                                                 {"huber_to_gap", false},
                                                 {"huber_pixel_weights", false},
                                                 {"huber_unweighted", false},
                                                 {"cv_inpaint_ns", true},
                                                 {"cv_inpaint_telea", true},
                                                 {"fgs_normalized_conv", true}}));
}

}  // namespace
}  // namespace vantage::apps
