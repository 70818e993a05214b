#include <iostream>
#include <memory>
#include <filesystem>

#include "apps/commands.h"
#include "apps/cli.h"

namespace vantage::apps {

nlohmann::json RunSynth(const SynthArgs& args) {
    VANTAGE_CHECK_ARG(!args.out_dir.empty(), "--out is required");
    args.options.Validate();
    namespace fs = std::filesystem;
    PrepareOutputDir(args.out_dir, args.overwrite);
    const SynthSummary summary = WriteSyntheticSequence(args.options, args.out_dir);
    return {{"out", args.out_dir},
            {"color_frames", summary.num_color_frames},
            {"depth_frames", summary.num_depth_frames},
            {"moved_object", args.options.moved_object},
            {"valid_fraction", summary.valid_fraction}};
}

void RegisterSynthCommand(CLI::App& app, CommandSet& set) {
    auto args = std::make_shared<SynthArgs>();
    auto size = std::make_shared<std::string>();
    auto no_noise = std::make_shared<bool>(false);
    auto* cmd = app.add_subcommand("synth", "Write the built-in synthetic sequence (TUM format)");
    cmd->add_option("--out", args->out_dir, "Output folder")->required();
    cmd->add_option("--frames", args->options.num_color_frames, "Colour frames")
            ->capture_default_str();
    cmd->add_option("--seed", args->options.seed, "Random seed")->capture_default_str();
    cmd->add_option("--size", *size, "Image size WxH (default 640x480)");
    cmd->add_option("--color-hz", args->options.color_hz, "Colour frame rate")
            ->capture_default_str();
    cmd->add_option("--depth-hz", args->options.depth_hz, "Depth frame rate")
            ->capture_default_str();
    cmd->add_option("--depth-delay", args->options.depth_delay_s,
                    "Depth capture delay after colour, seconds")
            ->capture_default_str();
    cmd->add_flag("--no-noise", *no_noise, "Measured depth = exact depth (sensor model off)");
    cmd->add_flag("--moved-object", args->options.moved_object,
                  "The sphere on the table moves 0.61 m across it at the middle colour frame "
                  "(recorded in synth.json)");
    cmd->add_flag("--overwrite", args->overwrite, "Replace an existing output folder");
    set.Add(cmd, [args, size, no_noise] {
        if (!size->empty()) {
            std::tie(args->options.width, args->options.height) = ParseImageSize(*size, "--size");
        }
        if (*no_noise) args->options.sensor.enabled = false;
        const auto s = RunSynth(*args);
        std::cout << "wrote " << s["color_frames"] << " colour and " << s["depth_frames"]
                  << " depth frames to " << args->out_dir << "\n";
        return 0;
    });
}

}  // namespace vantage::apps
