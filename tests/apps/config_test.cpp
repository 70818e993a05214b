// `vantage --config FILE`: CLI11's TOML/INI config reader on the top-level command line. Each
// subcommand reads its own [section]; the command line wins over the file; a bad file is a
// usage error (exit 2), never a crash.
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/support/cli_run.h"
#include "tests/support/temp_dir.h"

namespace vantage::apps {
namespace {

using testing::CliRun;
using testing::Vantage;

/// Colour frames in a synth output (lines of rgb.txt that are not comments).
int ColorFrames(const std::string& dir) {
    std::ifstream in(dir + "/rgb.txt");
    int n = 0;
    for (std::string line; std::getline(in, line);) n += !line.empty() && line[0] != '#';
    return n;
}

TEST(CliConfig, TomlSectionSetsTheCommandsOptions) {
    testing::TempDir dir;
    const std::string out = dir.file("scene");
    testing::WriteFile(dir.file("run.toml"), "# synth settings\n[synth]\nout = \"" + out +
                                                 "\"\nframes = 7\nsize = \"64x48\"\nseed = 5\n");
    const CliRun run = Vantage("--config " + dir.file("run.toml") + " synth");
    ASSERT_EQ(run.code, 0) << run.out;
    EXPECT_EQ(ColorFrames(out), 7);
    const CliRun info = Vantage("info " + out + " --json " + dir.file("info.json"));
    ASSERT_EQ(info.code, 0) << info.out;
    std::ifstream in(dir.file("info.json"));
    EXPECT_EQ(nlohmann::json::parse(in)["depth_intrinsics"]["width"].get<int>(), 64);
}

TEST(CliConfig, IniFileAndCommandLineWins) {
    testing::TempDir dir;
    const std::string out = dir.file("scene");
    testing::WriteFile(dir.file("run.ini"),
                       "[synth]\nout=" + out + "\nframes=9\nsize=64x48\n");
    const CliRun run = Vantage("--config " + dir.file("run.ini") + " synth --frames 4");
    ASSERT_EQ(run.code, 0) << run.out;
    EXPECT_EQ(ColorFrames(out), 4);  // the command line overrides the file's 9
}

TEST(CliConfig, BadConfigIsAUsageError) {
    testing::TempDir dir;
    const CliRun missing = Vantage("--config " + dir.file("absent.toml") + " synth");
    EXPECT_EQ(missing.code, 2) << missing.out;
    EXPECT_NE(missing.out.find("absent.toml"), std::string::npos) << missing.out;

    testing::WriteFile(dir.file("typo.toml"), "[synth]\nout = \"" + dir.file("s") +
                                                  "\"\nframez = 7\n");
    const CliRun typo = Vantage("--config " + dir.file("typo.toml") + " synth");
    EXPECT_EQ(typo.code, 2) << typo.out;
    EXPECT_NE(typo.out.find("framez"), std::string::npos) << typo.out;

    testing::WriteFile(dir.file("value.toml"), "[synth]\nout = \"" + dir.file("s") +
                                                   "\"\nframes = \"many\"\n");
    EXPECT_EQ(Vantage("--config " + dir.file("value.toml") + " synth").code, 2);

    testing::WriteFile(dir.file("junk.toml"), std::string("\x01[\xff]]=\"\n[[[", 12));
    const CliRun junk = Vantage("--config " + dir.file("junk.toml") + " synth");
    EXPECT_EQ(junk.code, 2) << junk.out;
}

}  // namespace
}  // namespace vantage::apps
