// The CLI contract: subcommands, exit codes (0 ok, 1 data error, 2 usage error) and messages.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <set>
#include <sstream>

#include "apps/commands.h"
#include "apps/depth_command.h"
#include "apps/reconstruct_command.h"
#include "dibr/pipeline.h"
#include "tests/support/cli_run.h"
#include "tests/support/temp_dir.h"

namespace vantage::apps {
namespace {

using testing::CliRun;
using testing::Vantage;

TEST(Cli, UsageErrorsExitTwo) {
    EXPECT_EQ(Vantage("").code, 2);
    EXPECT_EQ(Vantage("frobnicate").code, 2);
    EXPECT_EQ(Vantage("synth").code, 2);  // --out is required
    const CliRun size = Vantage("synth --out /tmp/x --size 64by48");
    EXPECT_EQ(size.code, 2);
    EXPECT_NE(size.out.find("--size"), std::string::npos);
    EXPECT_EQ(Vantage("info . --format kitti").code, 2);
    EXPECT_EQ(Vantage("info . --period -1").code, 2);
    EXPECT_EQ(Vantage("--help").code, 0);
}

TEST(Cli, DataErrorsExitOneNamingTheFile) {
    testing::TempDir dir;
    const CliRun missing = Vantage("info " + dir.file("nothing-here"));
    EXPECT_EQ(missing.code, 1);
    EXPECT_NE(missing.out.find("nothing-here"), std::string::npos);
    testing::WriteFile(dir.file("d/rgb.txt"), "# x\n1.0 rgb/0.png\n");
    testing::WriteFile(dir.file("d/depth.txt"), "# x\n1.0 depth/0.png\n");
    const CliRun listed = Vantage("info " + dir.file("d"));
    EXPECT_EQ(listed.code, 1);
    EXPECT_NE(listed.out.find("depth.txt:2"), std::string::npos) << listed.out;
}

TEST(Cli, SynthThenInfoOnTheBuiltInScene) {
    testing::TempDir dir;
    const std::string out = dir.file("scene");
    const CliRun synth = Vantage("synth --out " + out + " --frames 12 --size 64x48 --seed 3");
    ASSERT_EQ(synth.code, 0) << synth.out;
    // A second run does not destroy the first without --overwrite.
    EXPECT_EQ(Vantage("synth --out " + out + " --frames 12 --size 64x48").code, 1);
    EXPECT_EQ(Vantage("synth --out " + out + " --frames 12 --size 64x48 --overwrite").code, 0);

    const CliRun info = Vantage("info " + out + " --json " + dir.file("info.json"));
    ASSERT_EQ(info.code, 0) << info.out;
    EXPECT_NE(info.out.find("format      tum"), std::string::npos) << info.out;
    std::ifstream in(dir.file("info.json"));
    const auto j = nlohmann::json::parse(in);
    EXPECT_EQ(j["frames"]["color"].get<int>(), 12);
    EXPECT_EQ(j["depth_intrinsics"]["width"].get<int>(), 64);
    EXPECT_EQ(j["poses"]["depth_dropped"].get<int>(), 0);
    EXPECT_EQ(j["frames"]["gt_depth"].get<int>(), 12);
    // Depth at a lower rate than colour, and later than the colour frame it pairs with.
    EXPECT_LT(j["streams"]["depth_rate_hz"].get<double>(),
              j["streams"]["color_rate_hz"].get<double>());
    EXPECT_EQ(j["association"]["latest_color_at_or_before_depth"].get<int>(),
              j["frames"]["depth"].get<int>());
    // Exact GT poses: the pose check is at the level of the sensor noise.
    ASSERT_TRUE(j.contains("pose_check"));
    EXPECT_LT(j["pose_check"]["median_abs_dz_m"].get<double>(), 0.02);
}

TEST(Cli, SynthMovedObjectFlagRecordsTheMove) {
    testing::TempDir dir;
    const auto synth_json = [&](const std::string& flags) {
        const std::string out = dir.file("scene" + std::to_string(flags.size()));
        const CliRun run = Vantage("synth --out " + out + " --frames 6 --size 64x48" + flags);
        EXPECT_EQ(run.code, 0) << run.out;
        std::ifstream in(out + "/synth.json");
        return nlohmann::json::parse(in);
    };
    const auto moved = synth_json(" --moved-object");
    EXPECT_TRUE(moved["moved_object"].get<bool>());
    ASSERT_EQ(moved["moves"].size(), 1u);
    const auto& m = moved["moves"][0];
    EXPECT_EQ(m["object"].get<std::string>(), "table_sphere");
    // Colour frame 6 / 2 = 3 at 30 Hz: 100 ms after the epoch.
    EXPECT_EQ(m["moved_at_ns"].get<Timestamp>(), kSynthEpochNs + 100'000'000);
    const auto before = m["world_from_local_before"]["translation_m"].get<std::vector<double>>();
    const auto after = m["world_from_local_after"]["translation_m"].get<std::vector<double>>();
    ASSERT_EQ(before.size(), 3u);
    ASSERT_EQ(after.size(), 3u);
    const Eigen::Vector3d offset = SynthMovedObjectOffsetW();
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(after[k] - before[k], offset[k], 1e-12) << k;
    const auto still = synth_json("");
    EXPECT_FALSE(still["moved_object"].get<bool>());
    EXPECT_TRUE(still["moves"].empty());
}

// A 2-frame synthetic scene in dir, and the start of a `restore` command on its first frame
// ("" if the scene could not be made).
std::string RestoreOnSynth(const testing::TempDir& dir) {
    const std::string scene = dir.file("scene");
    if (Vantage("synth --out " + scene + " --frames 2 --size 64x48").code != 0) return "";
    return "restore " + scene + " --frames 1 --quiet";
}

// Runs `common flags --out dir/name`; its summary.json, or null (with a failure) if it failed.
nlohmann::json RestoreSummary(const testing::TempDir& dir,
                              const std::string& common,
                              const std::string& flags,
                              const std::string& name) {
    const CliRun r = Vantage(common + " " + flags + " --out " + dir.file(name));
    EXPECT_EQ(r.code, 0) << flags << ": " << r.out;
    if (r.code != 0) return nullptr;
    std::ifstream in(dir.file(name) + "/summary.json");
    return nlohmann::json::parse(in);
}

// Each bad value of the flag is a usage error (exit code 2) that names the flag.
void ExpectRejected(const testing::TempDir& dir,
                    const std::string& common,
                    const std::string& flag,
                    std::initializer_list<const char*> bad_values) {
    for (const char* bad : bad_values) {
        const CliRun r = Vantage(common + " " + flag + " " + bad + " --out " + dir.file("bad"));
        EXPECT_EQ(r.code, 2) << flag << " " << bad;
        EXPECT_NE(r.out.find(flag), std::string::npos) << r.out;
    }
}

// `restore` on a synthetic frame with `flag value` and without the flag: summary.json's "tv"
// options hold value and the default under key, and each bad value is a usage error that names
// the flag. Returns the summary of the run with the flag (null after a failure).
nlohmann::json ExpectRestoreFlag(const std::string& flag,
                                 const std::string& value,
                                 const std::string& key,
                                 float expected,
                                 float default_value,
                                 std::initializer_list<const char*> bad_values) {
    testing::TempDir dir;
    const std::string common = RestoreOnSynth(dir);
    EXPECT_FALSE(common.empty());
    if (common.empty()) return nullptr;
    const nlohmann::json set = RestoreSummary(dir, common, flag + " " + value, "set");
    const nlohmann::json by_default = RestoreSummary(dir, common, "", "default");
    if (set.is_null() || by_default.is_null()) return nullptr;
    EXPECT_EQ(set["tv"][key].get<float>(), expected) << flag;
    EXPECT_EQ(by_default["tv"][key].get<float>(), default_value) << flag;
    ExpectRejected(dir, common, flag, bad_values);
    return set;
}

TEST(Cli, RestoreRelaxationFlagReachesTheSolverAndIsRangeChecked) {
    ExpectRestoreFlag("--relaxation", "1", "relaxation", 1.f, TvInpaintOptions().relaxation,
                      {"0", "2", "-1", "many", "1.5x"});
}

TEST(Cli, RestoreStepAdaptRatioFlagReachesTheSolverAndIsRangeChecked) {
    const nlohmann::json fixed =
        ExpectRestoreFlag("--step-adapt-ratio", "0", "step_adapt_ratio", 0.f,
                          TvInpaintOptions().step_adapt_ratio, {"-1", "many"});
    ASSERT_FALSE(fixed.is_null());
    ASSERT_FALSE(fixed["frames"].empty());
    for (const auto& f : fixed["frames"]) EXPECT_EQ(f["step_growth"].get<float>(), 1.f);
}

TEST(Cli, RestoreHotRowIterationsFlagReachesTheSolverAndIsRangeChecked) {
    const nlohmann::json off = ExpectRestoreFlag(
        "--hot-row-iterations", "0", "hot_row_iterations", 0.f,
        static_cast<float>(TvInpaintOptions().hot_row_iterations), {"-1", "many", "2.5"});
    ASSERT_FALSE(off.is_null());
    ASSERT_FALSE(off["frames"].empty());
    for (const auto& f : off["frames"]) EXPECT_EQ(f["hot_row_passes"].get<int>(), 0);
}

TEST(Cli, RestoreDualRepairTriggerFlagReachesTheSolverAndIsRangeChecked) {
    ExpectRestoreFlag("--dual-repair-trigger", "0", "dual_repair_trigger", 0.f,
                      TvInpaintOptions().dual_repair_trigger, {"-1", "many"});
}

TEST(Cli, SolverCapFlagsReachTheViewSynthesis) {
    testing::TempDir dir;
    const std::string scene = dir.file("scene");
    ASSERT_EQ(Vantage("synth --out " + scene + " --frames 4 --size 64x48").code, 0);
    const std::string common = "dibr " + scene + " --protocol single --max-frames 1 --quiet";
    const CliRun run =
        Vantage(common + " --restore-iterations 9 --fill-iterations 7 --out " + dir.file("capped"));
    ASSERT_EQ(run.code, 0) << run.out;
    std::ifstream in(dir.file("capped") + "/summary.json");
    const auto j = nlohmann::json::parse(in);
    EXPECT_EQ(j["options"]["restore_tv"]["max_iterations"].get<int>(), 9);
    EXPECT_EQ(j["options"]["disocclusion"]["depth_tv"]["max_iterations"].get<int>(), 7);
    EXPECT_EQ(j["options"]["disocclusion"]["color_tv"]["max_iterations"].get<int>(), 7);
    // Without the flags: the library's defaults.
    ASSERT_EQ(Vantage(common + " --out " + dir.file("default")).code, 0);
    std::ifstream in_default(dir.file("default") + "/summary.json");
    const auto d = nlohmann::json::parse(in_default);
    const ViewSynthesisOptions defaults;
    EXPECT_EQ(d["options"]["restore_tv"]["max_iterations"].get<int>(),
              defaults.restore_tv.max_iterations);
    EXPECT_EQ(d["options"]["disocclusion"]["color_tv"]["max_iterations"].get<int>(),
              defaults.disocclusion.color_tv.max_iterations);
    for (const char* bad :
         {" --fill-iterations 0", " --restore-iterations -3", " --fill-iterations many"}) {
        const CliRun r = Vantage(common + bad + " --out " + dir.file("bad"));
        EXPECT_EQ(r.code, 2) << bad;
        EXPECT_NE(r.out.find(std::string(bad).substr(1, std::string(bad).find(' ', 1) - 1)),
                  std::string::npos)
            << r.out;
    }
    EXPECT_EQ(Vantage("bench dibr --datasets " + dir.path().string() + " --fill-iterations 0").code,
              2);
    // stream takes the same flags and echoes them.
    const CliRun stream = Vantage("stream " + scene +
                                  " --protocol single --rate max --max-frames 1 --quiet "
                                  "--restore-iterations 9 --fill-iterations 7 --out " +
                                  dir.file("stream"));
    ASSERT_EQ(stream.code, 0) << stream.out;
    std::ifstream in_stream(dir.file("stream") + "/summary.json");
    const auto st = nlohmann::json::parse(in_stream);
    EXPECT_EQ(st["options"]["restore_iterations"].get<int>(), 9);
    EXPECT_EQ(st["options"]["fill_iterations"].get<int>(), 7);
}

TEST(Cli, ReconstructWritesMeshVolumeAndSummary) {
    testing::TempDir dir;
    const std::string scene = dir.file("scene");
    ASSERT_EQ(Vantage("synth --out " + scene + " --frames 9 --size 160x120 --no-noise").code, 0);
    const std::string out = dir.file("rec");
    const CliRun rec = Vantage("reconstruct " + scene + " --out " + out +
                               " --voxel-size 0.02 --trunc-voxels 3 --progress-every 1");
    ASSERT_EQ(rec.code, 0) << rec.out;
    EXPECT_NE(rec.out.find("fused 3/3 frames"), std::string::npos) << rec.out;  // no terminal
    for (const char* f : {"mesh.ply", "tsdf.vdb", "summary.json"}) {
        EXPECT_TRUE(std::filesystem::exists(out + "/" + f)) << f;
    }
    std::ifstream in(out + "/summary.json");
    const auto j = nlohmann::json::parse(in);
    EXPECT_EQ(j["frames_fused"].get<int>(), 3);
    EXPECT_EQ(j["options"]["voxel_size_m"].get<double>(), 0.02);
    EXPECT_GT(j["mesh"]["triangles"].get<int>(), 100);
    EXPECT_GT(j["peak_rss_bytes"].get<double>(), 0);
    for (const char* k : {"median", "p90"}) EXPECT_TRUE(j["integrate_ms"].contains(k));
    // Existing outputs are kept unless --overwrite.
    EXPECT_EQ(Vantage("reconstruct " + scene + " --out " + out).code, 1);
    EXPECT_EQ(Vantage("reconstruct " + scene + " --out " + out + " --overwrite --carve --quiet "
                      "--no-color --stride 2 --max-frames 1").code, 0);
    EXPECT_EQ(Vantage("reconstruct " + scene + " --out " + out + " --voxel-size -1").code, 2);
    // The mesh scores against the scene's GT surface: accuracy well under a voxel.
    const CliRun ev = Vantage("eval mesh " + out + "/mesh.ply " + scene + "/mesh_gt.ply --crop "
                              "--json " + dir.file("eval.json"));
    ASSERT_EQ(ev.code, 0) << ev.out;
    std::ifstream ein(dir.file("eval.json"));
    const auto e = nlohmann::json::parse(ein);
    ASSERT_TRUE(e.contains("result")) << e.dump();
    EXPECT_LT(e["result"]["accuracy_median_m"].get<double>(), 0.004);  // < 0.2 voxel
    EXPECT_GT(e["result"]["precision"].get<double>(), 0.99);
}

TEST(Cli, DepthWritesAlignedMapsIndexAndSummaryPerProtocol) {
    testing::TempDir dir;
    const std::string scene = dir.file("run/scene");
    ASSERT_EQ(Vantage("synth --out " + scene + " --frames 12 --size 160x120").code, 0);
    const std::string out = dir.file("run/depth");
    const CliRun run = Vantage("depth " + scene + " --protocol all --out " + out +
                               " --voxel-size 0.02 --quiet");
    ASSERT_EQ(run.code, 0) << run.out;
    for (const char* p : {"single", "integrated", "carved"}) {
        EXPECT_NE(run.out.find(p), std::string::npos) << run.out;
        const std::string d = out + "/" + p;
        std::ifstream in(d + "/summary.json");
        ASSERT_TRUE(in) << d;
        const auto j = nlohmann::json::parse(in);
        EXPECT_EQ(j["frames"].get<int>(), 4);  // 4 depth frames at 10 Hz over 12 colour frames
        EXPECT_GT(j["completeness"]["mean"].get<double>(), 0.5);
        ASSERT_TRUE(j["accuracy"].is_object());  // the scene has GT depth
        EXPECT_LT(j["accuracy"]["median_abs_m"].get<double>(), 0.03);
        // index.txt: "t colour_file depth_file", each depth PNG present and 16-bit; the shared
        // reader returns the same rows.
        const std::vector<DepthIndexRow> read = ReadDepthIndex(d);
        ASSERT_EQ(read.size(), 4u);
        std::ifstream idx(d + "/index.txt");
        std::string line;
        int rows = 0;
        while (std::getline(idx, line)) {
            if (line.empty() || line[0] == '#') continue;
            std::istringstream is(line);
            std::string t, rgb, depth;
            is >> t >> rgb >> depth;
            ASSERT_LT(static_cast<std::size_t>(rows), read.size()) << line;
            EXPECT_EQ(read[rows].t, t);
            EXPECT_EQ(read[rows].color_file, rgb);
            EXPECT_EQ(read[rows].depth_file, depth);
            EXPECT_TRUE(std::filesystem::exists(rgb)) << rgb;
            const cv::Mat m = cv::imread(d + "/" + depth, cv::IMREAD_UNCHANGED);
            EXPECT_EQ(m.type(), CV_16UC1) << depth;
            EXPECT_EQ(m.cols, 160);
            ++rows;
        }
        EXPECT_EQ(rows, 4);
    }
    // One protocol writes straight into --out; --size changes the output camera.
    const std::string small = dir.file("small");
    ASSERT_EQ(Vantage("depth " + scene + " --protocol single --size 64x36 --max-frames 2 --out " + small).code, 0);
    std::ifstream in(small + "/summary.json");
    const auto j = nlohmann::json::parse(in);
    EXPECT_EQ(j["frames"].get<int>(), 2);
    EXPECT_EQ(j["size"][0].get<int>(), 64);
    EXPECT_EQ(Vantage("depth " + scene + " --protocol single --out " + small).code, 1);  // exists
    EXPECT_EQ(Vantage("depth " + scene + " --protocol fused --out " + dir.file("x")).code, 2);

    // The report of a run folder holding scene/ and depth/: tables, embedded images, plots.
    const CliRun rep = Vantage("report " + dir.file("run"));
    ASSERT_EQ(rep.code, 0) << rep.out;
    std::ifstream html(dir.file("run/report.html"));
    const std::string page((std::istreambuf_iterator<char>(html)), std::istreambuf_iterator<char>());
    std::size_t imgs = 0;
    for (std::size_t p = page.find("<img"); p != std::string::npos; p = page.find("<img", p + 1)) ++imgs;
    EXPECT_EQ(imgs, 5u);  // colour, three protocols, ground truth
    EXPECT_NE(page.find("data:image/png;base64,"), std::string::npos);
    EXPECT_NE(page.find("<svg"), std::string::npos);
    EXPECT_NE(page.find("integrated"), std::string::npos);
    EXPECT_EQ(Vantage("report " + dir.file("nothing")).code, 2);

    // In a real browser: the page loads, every image decodes, the screenshot is not blank.
    const std::string chromium = VANTAGE_CHROMIUM;
    if (chromium.empty() || chromium.find("NOTFOUND") != std::string::npos) {
        GTEST_SKIP() << "chromium not installed (scripts/test.sh installs it)";
    }
    const std::string flags = " --headless --no-sandbox --disable-gpu --no-first-run "
                              "--disable-background-networking --disable-component-update "
                              "--disable-sync --user-data-dir=" + dir.file("chromium-profile");
    const std::string url = "file://" + dir.file("run/report.html");
    // After load the page stamps how many images it has and how many decoded.
    const std::string dom_cmd = "timeout 120 " + chromium + flags + " --virtual-time-budget=5000 --dump-dom " + url + " 2>/dev/null";
    std::string dom;
    if (FILE* p = popen(dom_cmd.c_str(), "r")) {
        char buf[4096];
        while (std::fgets(buf, sizeof buf, p)) dom += buf;
        pclose(p);
    }
    EXPECT_NE(dom.find("data-images=\"5\""), std::string::npos) << dom.substr(0, 400);
    EXPECT_NE(dom.find("data-images-ok=\"5\""), std::string::npos) << dom.substr(0, 400);
    const std::string shot = dir.file("report.png");
    const int rc = std::system(("timeout 120 " + chromium + flags + " --hide-scrollbars --window-size=1200,1400 "
                                "--screenshot=" + shot + " " + url + " >/dev/null 2>&1").c_str());
    ASSERT_EQ(rc, 0);
    const cv::Mat png = cv::imread(shot, cv::IMREAD_GRAYSCALE);
    ASSERT_FALSE(png.empty());
    cv::Scalar mean, stddev;
    cv::meanStdDev(png, mean, stddev);
    EXPECT_GT(stddev[0], 10.0);  // not a blank page
}

TEST(Cli, RunInfoValidatesArguments) {
    InfoArgs args;
    args.dataset = ".";
    args.max_dt_s = 0;
    EXPECT_THROW(RunInfo(args), InvalidArgument);
}

TEST(Cli, BenchDecodeComparesWithOpenCvOnTheBuiltInScene) {
    testing::TempDir dir;
    const std::string json_path = dir.file("decode.json");
    const CliRun r = Vantage("bench decode --files 2 --runs 1 --json " + json_path);
    ASSERT_EQ(r.code, 0) << r.out;
    std::ifstream in(json_path);
    const nlohmann::json j = nlohmann::json::parse(in);
    std::set<std::string> kinds;
    for (const auto& row : j["rows"]) {
        EXPECT_EQ(row["set"], "builtin");
        EXPECT_EQ(row["files"].get<int>(), 2);
        EXPECT_EQ(row["identical"].get<int>(), 2) << row.dump();  // the same pixels as OpenCV
        EXPECT_GT(row["vantage_ms_median"].get<double>(), 0.0);
        // Written again by vantage's encoder: files that decode to the same pixels.
        EXPECT_EQ(row["encode"]["round_trips"].get<int>(), 2) << row.dump();
        EXPECT_GT(row["encode"]["vantage_bytes_mean"].get<double>(), 0.0);
        kinds.insert(row["kind"].get<std::string>());
    }
    EXPECT_EQ(kinds, (std::set<std::string>{"grey16", "colour"}));
    EXPECT_EQ(Vantage("bench decode --runs 0 --json " + json_path).code, 2);
    EXPECT_NE(Vantage("bench decode --datasets " + dir.file("none") + " --json " + json_path).code,
              0);
}

// bench raycast on a small exact scene: every engine row scores against the ground truth, the
// raycaster's 1- and 2-thread rows agree, the trade-off flag reaches its rows, bad counts exit 2.
TEST(Cli, BenchRaycastScoresEveryEngineAgainstTheGroundTruth) {
    testing::TempDir dir;
    ASSERT_EQ(
        Vantage("synth --out " + dir.file("scene") + " --frames 9 --size 96x72 --no-noise").code,
        0);
    const std::string args = dir.file("scene") + " --voxel-size 0.04 --poses 2 --repeats 1 " +
                             "--peer-poses 1 --no-open3d --overwrite --flat-voxels 0.5 --out ";
    const CliRun r = Vantage("bench raycast " + args + dir.file("bench"));
    ASSERT_EQ(r.code, 0) << r.out;
    EXPECT_NE(r.out.find("p90 mm"), std::string::npos) << r.out;
    std::ifstream in(dir.file("bench/raycast.json"));
    const nlohmann::json j = nlohmann::json::parse(in);
    EXPECT_DOUBLE_EQ(j["interpolate_flat_voxels"].get<double>(), 0.5);
    EXPECT_EQ(j["poses"].get<int>(), 2);
    std::set<std::string> engines;
    const nlohmann::json* one = nullptr;
    const nlohmann::json* two = nullptr;
    for (const auto& e : j["engines"]) {
        const std::string name = e["engine"].get<std::string>();
        engines.insert(name.substr(0, name.find(" (")));
        EXPECT_GT(e["completeness"].get<double>(), 0.5) << e.dump();
        // Exact depth fused at 4 cm: every engine lands well within a voxel of the surface.
        EXPECT_LT(e["median_abs_error_m"].get<double>(), 0.01) << e.dump();
        EXPECT_GE(e["p90_abs_error_m"].get<double>(), e["median_abs_error_m"].get<double>());
        EXPECT_GE(e["fraction_over_2cm"].get<double>(), 0.0);
        EXPECT_LE(e["fraction_over_2cm"].get<double>(), 1.0);
        if (name == "vantage raycast") (e["threads"] == 1 ? one : two) = &e;
    }
    EXPECT_TRUE(engines.count("vantage raycast"));
    EXPECT_TRUE(engines.count("OpenVDB LevelSetRayIntersector"));
    ASSERT_TRUE(one != nullptr && two != nullptr);
    for (const char* k : {"completeness", "median_abs_error_m", "p90_abs_error_m"})
        EXPECT_EQ((*one)[k], (*two)[k]) << k;  // deterministic in the thread count
    EXPECT_EQ(Vantage("bench raycast " + args + dir.file("b2") + " --repeats 0").code, 2);
    EXPECT_EQ(Vantage("bench raycast " + args + dir.file("b3") + " --flat-voxels -1").code, 2);

    // --flat-sweep: one more 2-thread row per tolerance, each rendered at its own tolerance.
    const CliRun sweep =
        Vantage("bench raycast " + args + dir.file("b4") + " --only-vantage --flat-sweep 0,1.5");
    ASSERT_EQ(sweep.code, 0) << sweep.out;
    std::ifstream sin(dir.file("b4/raycast.json"));
    const nlohmann::json js = nlohmann::json::parse(sin);
    std::map<std::string, nlohmann::json> rows;
    for (const auto& e : js["engines"]) rows[e["engine"].get<std::string>()] = e;
    ASSERT_EQ(rows.size(), 3u) << js.dump();  // the default rows share their name
    const nlohmann::json& none = rows["vantage raycast (flat tolerance 0 voxels)"];
    const nlohmann::json& wide = rows["vantage raycast (flat tolerance 1.5 voxels)"];
    ASSERT_TRUE(none.is_object() && wide.is_object()) << js.dump();
    EXPECT_EQ(none["threads"], 2);
    EXPECT_DOUBLE_EQ(none["interpolate_flat_voxels"].get<double>(), 0.0);
    EXPECT_DOUBLE_EQ(wide["interpolate_flat_voxels"].get<double>(), 1.5);
    EXPECT_EQ(none["interpolated_fraction"].get<double>(), 0.0);  // every pixel bracketed
    EXPECT_GT(wide["interpolated_fraction"].get<double>(), 0.3);
    EXPECT_DOUBLE_EQ(rows["vantage raycast"]["interpolate_flat_voxels"].get<double>(), 0.5);
    EXPECT_NE(sweep.out.find("flat tolerance 1.5 voxels"), std::string::npos) << sweep.out;
    EXPECT_EQ(Vantage("bench raycast " + args + dir.file("b5") + " --flat-sweep 1,-1").code, 2);
}

}  // namespace
}  // namespace vantage::apps
