#include "apps/cli.h"

#include "apps/stream_command.h"

#include <filesystem>
#include <tbb/info.h>
#include <sstream>

#ifndef VANTAGE_GIT_REVISION
#define VANTAGE_GIT_REVISION "unknown"
#endif
#ifndef VANTAGE_BUILD_TYPE
#define VANTAGE_BUILD_TYPE "unknown"
#endif

namespace vantage::apps {

std::string BuildRevision() { return VANTAGE_GIT_REVISION; }
std::string BuildType() { return VANTAGE_BUILD_TYPE; }

nlohmann::json BenchContext() {
    return {{"git", BuildRevision()},
            {"compiler", __VERSION__},
#ifdef NDEBUG
            {"build", "release"},
#else
            {"build", "debug"},
#endif
            {"threads", tbb::info::default_concurrency()}};
}

int CommandSet::RunSelected() const {
    // The deepest selected subcommand wins ("bench fusion" over "bench").
    const std::pair<CLI::App*, Action>* chosen = nullptr;
    int chosen_depth = -1;
    for (const auto& entry : actions_) {
        if (!entry.first->parsed()) continue;
        int depth = 0;
        for (const CLI::App* p = entry.first->get_parent(); p != nullptr; p = p->get_parent()) {
            ++depth;
        }
        if (depth > chosen_depth) {
            chosen = &entry;
            chosen_depth = depth;
        }
    }
    return chosen == nullptr ? -1 : chosen->second();
}

void AddReaderOptions(CLI::App* cmd, ReaderOptions* r, std::string* format) {
    cmd->add_option("--format", *format,
                    "Dataset format: auto|tum|frames|redwood|replica|middlebury (aliases: icl, "
                    "7scenes, 3dmatch, open3d, nice-slam)")
        ->capture_default_str();
    cmd->add_option("--intrinsics", r->intrinsics_file,
                    "Intrinsics file overriding the folder's (Open3D .json or 3x3 text)")
        ->check(CLI::ExistingFile);
    cmd->add_option("--camera", r->tum_camera, "TUM intrinsics preset: auto|fr1|fr2|fr3|ros|icl")
        ->capture_default_str();
    cmd->add_option("--depth-scale", r->depth_scale,
                    "Stored depth units per metre (0 = the format's own: TUM 5000, mm 1000)")
        ->capture_default_str();
    cmd->add_option("--period", r->period_s,
                    "Nominal frame period in seconds for folders without timestamps")
        ->capture_default_str();
    cmd->add_option("--max-pose-gap", r->max_pose_gap_s,
                    "Largest trajectory gap (s) a pose may be interpolated across (0 = any)")
        ->capture_default_str();
    cmd->add_option("--disparity-scale", r->disparity_scale,
                    "Middlebury: stored value per pixel of disparity (2003 quarter: 4, "
                    "2005/2006 third: 3)")
        ->capture_default_str();
    cmd->add_option("--focal", r->focal_px, "Middlebury: focal length in pixels (0 = width)")
        ->capture_default_str();
    cmd->add_option("--baseline", r->baseline_m, "Middlebury: baseline of the GT pair, metres")
        ->capture_default_str();
}

void ApplyReaderFormat(const std::string& format, ReaderOptions* reader) {
    reader->format = ParseDatasetFormat(format);
}

std::pair<int, int> ParseImageSize(const std::string& text, const std::string& flag) {
    int w = 0, h = 0;
    char x = 0;
    std::istringstream is(text);
    VANTAGE_CHECK_ARG(
        (is >> w >> x >> h) && x == 'x' && is.eof() && w > 0 && h > 0,
        flag << " must be WxH with positive sizes, e.g. 640x480, not '" << text << "'");
    return {w, h};
}

void RegisterAllCommands(CLI::App& app, CommandSet& commands) {
    app.require_subcommand(1);
    app.set_version_flag("--version", "vantage 0.1.0");
    app.set_config("--config", "", "Read options from a TOML or INI file")
            ->check(CLI::ExistingFile);
    app.allow_config_extras(CLI::config_extras_mode::error);
    RegisterSynthCommand(app, commands);
    RegisterInfoCommand(app, commands);
    RegisterReconstructCommand(app, commands);
    RegisterDepthCommand(app, commands);
    RegisterRestoreCommand(app, commands);
    RegisterReportCommand(app, commands);
    RegisterDibrCommand(app, commands);
    RegisterStreamCommand(app, commands);
    RegisterDemoCommand(app, commands);
    auto* eval = app.add_subcommand("eval", "Evaluate outputs against ground truth");
    eval->require_subcommand(1);
    RegisterEvalCommands(*eval, commands);
    auto* bench = app.add_subcommand("bench", "Benchmarks: vantage and its peers on the same data");
    bench->require_subcommand(1);
    RegisterBenchFusion(*bench, commands);
    RegisterBenchRaycast(*bench, commands);
    RegisterBenchRestore(*bench, commands);
    RegisterBenchDibr(*bench, commands);
    RegisterBenchDecode(*bench, commands);
}

void PrepareOutputDir(const std::string& dir, bool overwrite) {
    namespace fs = std::filesystem;
    VANTAGE_CHECK_ARG(!dir.empty(), "--out is required");
    std::error_code ec;
    if (fs::exists(dir, ec)) {
        if (!fs::is_directory(dir, ec)) throw IoError(dir, "--out exists and is not a folder");
        if (!overwrite) {
            fs::directory_iterator it(dir, ec);
            if (ec) throw IoError(dir, "cannot read the output folder: " + ec.message());
            if (it != fs::directory_iterator()) {
                throw IoError(dir, "the output folder holds earlier results (" +
                                       it->path().filename().string() +
                                       ", ...): pass --overwrite to replace them, or choose "
                                       "another --out");
            }
        }
    }
    fs::create_directories(dir, ec);
    if (ec || !fs::is_directory(dir)) {
        throw IoError(dir, "cannot create the output folder: " + ec.message());
    }
}

}  // namespace vantage::apps
