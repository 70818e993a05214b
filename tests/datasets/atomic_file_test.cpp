#include "datasets/atomic_file.h"

#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <stdexcept>

#include <gtest/gtest.h>

#include "datasets/image_io.h"
#include "tests/support/temp_dir.h"

namespace vantage {
namespace {

namespace fs = std::filesystem;
using testing::TempDir;

std::string Slurp(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

std::size_t Entries(const fs::path& dir) {
    return static_cast<std::size_t>(
            std::distance(fs::directory_iterator(dir), fs::directory_iterator()));
}

TEST(AtomicFile, WritesBinaryBytesExactlyAndLeavesNoTemporary) {
    TempDir tmp;
    std::string bytes(100000, '\0');
    for (std::size_t i = 0; i < bytes.size(); ++i) bytes[i] = static_cast<char>(i * 131 % 256);
    WriteFileAtomic(tmp.file("a.bin"), bytes);
    EXPECT_EQ(Slurp(tmp.file("a.bin")), bytes);
    WriteFileAtomic(tmp.file("a.bin"), "short");  // replaces, never appends
    EXPECT_EQ(Slurp(tmp.file("a.bin")), "short");
    EXPECT_EQ(Entries(tmp.path()), 1u);
}

TEST(AtomicFile, TemporaryIsAHiddenSiblingKeepingTheExtension) {
    const fs::path t = TempSiblingPath("/some/dir/frame.png");
    EXPECT_EQ(t.parent_path(), fs::path("/some/dir"));
    EXPECT_EQ(t.extension(), ".png");
    EXPECT_EQ(t.filename().string().front(), '.');
    EXPECT_NE(TempSiblingPath("/x/a.png"), TempSiblingPath("/x/a.png"));  // unique per call
}

/// A writer of `text` for StagedFiles::Stage.
auto Writes(const char* text) {
    return [text](const std::string& t) { return static_cast<bool>(std::ofstream(t) << text); };
}

/// A folder holding an earlier run's mesh.ply and summary.json.
struct OldSet {
    OldSet() {
        WriteTextFileAtomic(mesh, "old mesh");
        WriteTextFileAtomic(summary, "old summary");
    }
    TempDir tmp;
    std::string mesh = tmp.file("mesh.ply"), summary = tmp.file("summary.json");
};

TEST(StagedFiles, NothingChangesUntilCommitThenAllDo) {
    const OldSet old;
    const std::string &mesh = old.mesh, &summary = old.summary;
    StagedFiles out;
    out.Stage(mesh, Writes("new mesh"));
    out.Stage(summary, Writes("new summary"));
    // Staged: the old set is still what is there (plus two hidden temporaries).
    EXPECT_EQ(Slurp(mesh), "old mesh");
    EXPECT_EQ(Slurp(summary), "old summary");
    EXPECT_EQ(Entries(old.tmp.path()), 4u);
    out.Commit();
    EXPECT_EQ(Slurp(mesh), "new mesh");
    EXPECT_EQ(Slurp(summary), "new summary");
    EXPECT_EQ(Entries(old.tmp.path()), 2u);
}

TEST(StagedFiles, AFailedStageOrNoCommitKeepsTheOldSetAndLeavesNoTemporary) {
    const OldSet old;
    const std::string &mesh = old.mesh, &summary = old.summary;
    {
        StagedFiles out;
        out.Stage(mesh, Writes("new mesh"));
        EXPECT_THROW(out.Stage(summary,
                               [](const std::string& t) -> bool {
                                   std::ofstream(t) << "new, but cut";
                                   throw std::runtime_error("encoder failed");
                               }),
                     IoError);
    }  // not committed: the staged mesh goes too
    {
        StagedFiles out;
        out.Stage(mesh, Writes("new mesh"));
    }
    EXPECT_EQ(Slurp(mesh), "old mesh");
    EXPECT_EQ(Slurp(summary), "old summary");
    EXPECT_EQ(Entries(old.tmp.path()), 2u);
}

TEST(AtomicFile, AFailedWriteKeepsTheOldFileAndRemovesItsTemporary) {
    TempDir tmp;
    const std::string path = tmp.file("summary.json");
    WriteTextFileAtomic(path, "old\n");
    // The writer produces half a file and then fails, three ways.
    auto half = [](const std::string& t) {
        std::ofstream(t) << "new, but cut";
        return false;
    };
    EXPECT_THROW(WriteFileAtomicWith(path, half), IoError);
    EXPECT_THROW(WriteFileAtomicWith(path,
                                     [](const std::string& t) -> bool {
                                         std::ofstream(t) << "new, but cut";
                                         throw std::runtime_error("encoder failed");
                                     }),
                 IoError);
    EXPECT_THROW(WriteFileAtomicWith(path,
                                     [](const std::string& t) -> bool {
                                         std::ofstream(t) << "new, but cut";
                                         throw InvalidArgument("bad image");
                                     }),
                 InvalidArgument);  // vantage errors pass through with their type
    EXPECT_EQ(Slurp(path), "old\n");
    EXPECT_EQ(Entries(tmp.path()), 1u);
}

TEST(AtomicFile, AMissingFolderIsAClearError) {
    TempDir tmp;
    const std::string path = tmp.file("no/such/folder/x.txt");
    try {
        WriteTextFileAtomic(path, "x");
        FAIL() << "no error";
    } catch (const IoError& e) {
        EXPECT_EQ(e.file(), path);
    }
}

// A writer killed (SIGKILL) at arbitrary moments while it replaces a file over and over: the
// file always holds one complete version, never a torn mix.
TEST(AtomicFile, AKilledWriterNeverLeavesATornFile) {
    TempDir tmp;
    const std::string path = tmp.file("mesh.bin");
    const std::string a(1 << 20, 'a'), b(1 << 20, 'b');
    WriteFileAtomic(path, a);
    for (int round = 0; round < 8; ++round) {
        const pid_t pid = ::fork();
        ASSERT_GE(pid, 0);
        if (pid == 0) {
            for (;;) {
                WriteFileAtomic(path, b);
                WriteFileAtomic(path, a);
            }
        }
        ::usleep(static_cast<useconds_t>(2000 + 3000 * round));
        ::kill(pid, SIGKILL);
        int status = 0;
        ::waitpid(pid, &status, 0);
        const std::string now = Slurp(path);
        ASSERT_TRUE(now == a || now == b) << "torn file of " << now.size() << " bytes in round "
                                          << round;
    }
}

TEST(AtomicFile, ImageWritesAreAtomicToo) {
    TempDir tmp;
    const std::string path = tmp.file("depth.png");
    DepthImage d(4, 6, 1.25f);
    WriteDepthPng(path, d, 1000.0);
    const std::string before = Slurp(path);
    DepthImage bad;  // empty: the encoder refuses it
    EXPECT_THROW(WriteDepthPng(path, bad, 1000.0), Error);
    EXPECT_EQ(Slurp(path), before);
    EXPECT_EQ(Entries(tmp.path()), 1u);
}

}  // namespace
}  // namespace vantage
