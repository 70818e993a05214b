// Crash-safe outputs and resource limits, end to end through the binary: a run never destroys
// the results of an earlier one without --overwrite, an interrupted run leaves complete files,
// and the volume's memory cap gives a clear error (keeping what was fused) or freezes the map.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "fusion/mesh.h"
#include "tests/support/cli_run.h"
#include "tests/support/temp_dir.h"

namespace vantage::apps {
namespace {

namespace fs = std::filesystem;

using testing::CliRun;
using testing::Vantage;

std::string Slurp(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

/// Name and size of every file below dir, sorted: a fingerprint of a folder.
std::vector<std::pair<std::string, std::uintmax_t>> Listing(const fs::path& dir) {
    std::vector<std::pair<std::string, std::uintmax_t>> out;
    for (const auto& e : fs::recursive_directory_iterator(dir)) {
        if (e.is_regular_file()) out.emplace_back(fs::relative(e.path(), dir).string(), e.file_size());
    }
    std::sort(out.begin(), out.end());
    return out;
}

class OutputSafety : public ::testing::Test {
  protected:
    static void SetUpTestSuite() {
        dir_ = new testing::TempDir;
        scene_ = dir_->file("scene");
        const CliRun r = Vantage("synth --out " + scene_ + " --frames 9 --size 96x72 --seed 5");
        ASSERT_EQ(r.code, 0) << r.out;
        // The whole sequence without a cap: what the capped runs are measured against.
        const std::string free_out = dir_->file("uncapped");
        const CliRun f = Vantage("reconstruct " + scene_ + " --out " + free_out +
                                 " --voxel-size 0.01 --quiet");
        ASSERT_EQ(f.code, 0) << f.out;
        std::ifstream in(free_out + "/summary.json");
        uncapped_ = nlohmann::json::parse(in);
    }
    static void TearDownTestSuite() {
        delete dir_;
        dir_ = nullptr;
    }
    static testing::TempDir* dir_;
    static std::string scene_;
    static nlohmann::json uncapped_;
};
testing::TempDir* OutputSafety::dir_ = nullptr;
std::string OutputSafety::scene_;
nlohmann::json OutputSafety::uncapped_;

// Every command that writes a folder refuses a folder with anything in it, names the flag that
// allows it, and changes nothing there; with --overwrite it writes and deletes nothing.
TEST_F(OutputSafety, EveryFolderCommandKeepsEarlierResultsWithoutOverwrite) {
    const std::vector<std::pair<std::string, std::string>> commands = {
            {"synth", "synth --frames 6 --size 64x48 --out "},
            {"reconstruct", "reconstruct " + scene_ + " --voxel-size 0.03 --quiet --out "},
            {"depth", "depth " + scene_ + " --protocol single --out "},
            {"restore", "restore " + scene_ + " --frames 1 --quiet --out "},
            {"dibr", "dibr " + scene_ + " --max-frames 1 --size 64x36 --quiet --out "},
            {"stream", "stream " + scene_ + " --max-frames 1 --size 64x36 --quiet --out "},
    };
    for (const auto& [name, cmd] : commands) {
        SCOPED_TRACE(name);
        const std::string out = dir_->file("out_" + name);
        testing::WriteFile(out + "/earlier/result.txt", "earlier result\n");
        const auto before = Listing(out);
        const CliRun refused = Vantage(cmd + out);
        EXPECT_EQ(refused.code, 1) << refused.out;
        EXPECT_NE(refused.out.find("--overwrite"), std::string::npos) << refused.out;
        EXPECT_EQ(Listing(out), before);
        const CliRun run = Vantage(cmd + out + " --overwrite");
        ASSERT_EQ(run.code, 0) << run.out;
        EXPECT_EQ(Slurp(out + "/earlier/result.txt"), "earlier result\n");
        // No temporary is left behind by a completed run.
        for (const auto& [f, size] : Listing(out)) {
            EXPECT_EQ(f.find(".tmp"), std::string::npos) << f;
        }
    }
}

// `reconstruct --overwrite` over an earlier result, killed (SIGKILL) at different moments: its
// outputs are always complete files, the earlier run's or the new one's.
TEST_F(OutputSafety, AKilledRunLeavesCompleteFiles) {
    const std::string out = dir_->file("killed");
    ASSERT_EQ(Vantage("reconstruct " + scene_ + " --out " + out + " --voxel-size 0.03 --quiet").code,
              0);
    for (int round = 0; round < 6; ++round) {
        const pid_t pid = ::fork();
        ASSERT_GE(pid, 0);
        if (pid == 0) {
            const std::string voxel = round % 2 ? "0.02" : "0.03";
            ::execl(VANTAGE_BINARY, VANTAGE_BINARY, "reconstruct", scene_.c_str(), "--out",
                    out.c_str(), "--voxel-size", voxel.c_str(), "--quiet", "--overwrite",
                    static_cast<char*>(nullptr));
            ::_exit(127);
        }
        ::usleep(static_cast<useconds_t>(20000 + 40000 * round));
        ::kill(pid, SIGKILL);
        int status = 0;
        ::waitpid(pid, &status, 0);
        const TriangleMesh mesh = ReadPly(out + "/mesh.ply");  // throws on a torn file
        EXPECT_GT(mesh.triangles.size(), 100u);
        std::ifstream in(out + "/summary.json");
        const auto j = nlohmann::json::parse(in);  // throws on a torn file
        EXPECT_EQ(j["mesh"]["triangles"].get<std::size_t>(), mesh.triangles.size());
    }
}

TEST_F(OutputSafety, MemoryCapStopsWithAClearErrorAndKeepsWhatWasFused) {
    const nlohmann::json& uncapped = uncapped_;
    const double bytes = uncapped["grid_bytes"].get<double>();
    // 90% of what the whole sequence needs: the first frames fit, a later one does not.
    const std::size_t cap = uncapped["leaves"].get<std::size_t>() * 512 * 9 / 10;
    const std::string out = dir_->file("capped");
    const CliRun r = Vantage("reconstruct " + scene_ + " --out " + out +
                             " --voxel-size 0.01 --quiet --max-voxels " + std::to_string(cap));
    EXPECT_EQ(r.code, 1) << r.out;
    EXPECT_NE(r.out.find("max_voxels"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("mesh.ply"), std::string::npos) << r.out;
    std::ifstream in(out + "/summary.json");
    const auto j = nlohmann::json::parse(in);
    EXPECT_TRUE(j["stopped_early"].is_string());
    EXPECT_GT(j["frames_fused"].get<int>(), 0);
    EXPECT_LT(j["frames_fused"].get<int>(), uncapped["frames_fused"].get<int>());
    EXPECT_LE(j["grid_bytes"].get<double>(), bytes);
    EXPECT_GT(ReadPly(out + "/mesh.ply").triangles.size(), 100u);
    // A cap below the first frame's needs: nothing fused, a clear error, no summary claiming
    // results.
    const CliRun tiny = Vantage("reconstruct " + scene_ + " --out " + dir_->file("tiny") +
                                " --voxel-size 0.01 --quiet --max-voxels 1000");
    EXPECT_EQ(tiny.code, 1) << tiny.out;
    EXPECT_NE(tiny.out.find("max_voxels = 1000"), std::string::npos) << tiny.out;
}

TEST_F(OutputSafety, MemoryCapFreezeKeepsFusingIntoTheExistingVoxels) {
    const nlohmann::json& uncapped = uncapped_;
    const auto cap_voxels = uncapped["leaves"].get<std::size_t>() * 512 / 2;

    const std::string out = dir_->file("frozen");
    const CliRun r = Vantage("reconstruct " + scene_ + " --out " + out +
                             " --voxel-size 0.01 --quiet --on-limit freeze --max-voxels " +
                             std::to_string(cap_voxels));
    ASSERT_EQ(r.code, 0) << r.out;
    std::ifstream in(out + "/summary.json");
    const auto j = nlohmann::json::parse(in);
    EXPECT_LE(j["leaves"].get<std::size_t>() * 512, cap_voxels);
    EXPECT_GT(j["leaves_refused_by_memory_cap"].get<std::size_t>(), 0u);
    EXPECT_EQ(j["frames_fused"], uncapped["frames_fused"]);
    EXPECT_TRUE(j["stopped_early"].is_null());
    EXPECT_EQ(Vantage("reconstruct " + scene_ + " --out " + dir_->file("bad") +
                      " --on-limit prune").code,
              2);
    EXPECT_EQ(Vantage("reconstruct " + scene_ + " --out " + dir_->file("bad") +
                      " --max-memory-mb -1").code,
              2);
}

}  // namespace
}  // namespace vantage::apps
