// The CLI contract: subcommands, exit codes (0 ok, 1 data error, 2 usage error) and messages.
#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include "apps/commands.h"
#include "tests/support/temp_dir.h"

namespace vantage::apps {
namespace {

struct CliRun {
    int code = -1;
    std::string out;  // stdout and stderr together
};

CliRun Vantage(const std::string& args) {
    const std::string cmd = std::string(VANTAGE_BINARY) + " " + args + " 2>&1";
    CliRun r;
    FILE* p = popen(cmd.c_str(), "r");
    char buf[4096];
    while (p && std::fgets(buf, sizeof buf, p)) r.out += buf;
    const int status = p ? pclose(p) : -1;
    r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    return r;
}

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

TEST(Cli, RunInfoValidatesArguments) {
    InfoArgs args;
    args.dataset = ".";
    args.max_dt_s = 0;
    EXPECT_THROW(RunInfo(args), InvalidArgument);
}

}  // namespace
}  // namespace vantage::apps
