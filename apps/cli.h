#pragma once
/// @file
/// How subcommands join the `vantage` binary: each command file has a Register* function that
/// adds its CLI11 subcommand with its options and hands an Action to the CommandSet; main()
/// parses the command line and runs the action of the subcommand that was chosen. Parse state
/// lives in a std::shared_ptr captured by the action, so it outlives Register*.

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "datasets/readers.h"
#include "fusion/tsdf_volume.h"

namespace vantage::apps {

/// What a subcommand does once parsed; returns the process exit code (0 on success). Errors are
/// thrown (vantage::InvalidArgument -> exit 2, other vantage::Error -> exit 1).
using Action = std::function<int()>;

/// The subcommands and their actions.
class CommandSet {
   public:
    void Add(CLI::App* cmd, Action action) { actions_.emplace_back(cmd, std::move(action)); }
    /// Runs the action of the parsed subcommand (the deepest one selected). Returns -1 when none
    /// was selected.
    int RunSelected() const;

   private:
    std::vector<std::pair<CLI::App*, Action>> actions_;
};

/// Reader options every subcommand that takes a DATASET accepts; `format` is parsed with
/// ParseDatasetFormat by ApplyReaderFormat.
void AddReaderOptions(CLI::App* cmd, ReaderOptions* reader, std::string* format);
/// Sets reader->format from the --format string. @throws vantage::InvalidArgument.
void ApplyReaderFormat(const std::string& format, ReaderOptions* reader);

/// The fusion flags (`reconstruct`, `depth`, benchmarks): --voxel-size, --trunc-voxels, --carve,
/// --depth-min/max, --weighting (a string parsed by ParseWeighting), --max-weight, --min-weight.
void AddFusionOptions(CLI::App* cmd, FusionOptions* fusion, std::string* weighting);

/// The git revision (`git describe --always --dirty`) and build type this binary was built
/// from, for reports and benchmark JSON.
std::string BuildRevision();
std::string BuildType();
/// The machine context every benchmark JSON starts from: git revision, compiler, build
/// (release/debug by NDEBUG of this binary) and TBB's default thread count.
nlohmann::json BenchContext();

/// Parses "WxH" (e.g. 640x480). @throws vantage::InvalidArgument naming the flag.
std::pair<int, int> ParseImageSize(const std::string& text, const std::string& flag);

/// The output policy of every command that writes a folder: a run never destroys the results of
/// an earlier one unless the user passes --overwrite. dir must be missing or empty; with
/// overwrite it may hold anything, and each file the run writes replaces its namesake atomically
/// (files of the earlier run that this run does not write are left alone: the new index and
/// summary list exactly the new ones). Creates dir.
/// @throws vantage::InvalidArgument if dir is empty; vantage::IoError naming dir (and a file
///         found in it) if it holds results and overwrite is false, or cannot be created.
void PrepareOutputDir(const std::string& dir, bool overwrite);

/// Sets up the whole `vantage` command line on app: version flag, `--config FILE` (TOML/INI,
/// one [subcommand] section per command; the command line wins over the file; an unknown key
/// is an error) and every subcommand. main() and the config-file fuzz target share it.
void RegisterAllCommands(CLI::App& app, CommandSet& set);

// One per command file.
void RegisterSynthCommand(CLI::App& app, CommandSet& set);
void RegisterInfoCommand(CLI::App& app, CommandSet& set);
void RegisterReconstructCommand(CLI::App& app, CommandSet& set);
void RegisterEvalCommands(CLI::App& eval, CommandSet& set);
void RegisterDepthCommand(CLI::App& app, CommandSet& set);
void RegisterRestoreCommand(CLI::App& app, CommandSet& set);
void RegisterReportCommand(CLI::App& app, CommandSet& set);
void RegisterDibrCommand(CLI::App& app, CommandSet& set);
void RegisterDemoCommand(CLI::App& app, CommandSet& set);
void RegisterBenchFusion(CLI::App& bench, CommandSet& set);
void RegisterBenchRaycast(CLI::App& bench, CommandSet& set);
void RegisterBenchRestore(CLI::App& bench, CommandSet& set);
void RegisterBenchDibr(CLI::App& bench, CommandSet& set);
void RegisterBenchDecode(CLI::App& bench, CommandSet& set);

}  // namespace vantage::apps
