#include <filesystem>

#include "apps/commands.h"

namespace vantage::apps {

nlohmann::json RunSynth(const SynthArgs& args) {
    VANTAGE_CHECK_ARG(!args.out_dir.empty(), "--out is required");
    args.options.Validate();
    namespace fs = std::filesystem;
    std::error_code ec;
    if (fs::exists(args.out_dir, ec) && !fs::is_empty(args.out_dir, ec) && !args.overwrite) {
        throw IoError(args.out_dir,
                      "output folder exists and is not empty (pass --overwrite to replace it)");
    }
    const SynthSummary summary = WriteSyntheticSequence(args.options, args.out_dir);
    return {{"out", args.out_dir},
            {"color_frames", summary.num_color_frames},
            {"depth_frames", summary.num_depth_frames},
            {"valid_fraction", summary.valid_fraction}};
}

}  // namespace vantage::apps
