// CLI config files (`vantage --config FILE <command>`, CLI11's TOML/INI reader) against the
// real command set, parse only: no command runs. Anything but a CLI11 parse error escaping
// App::parse would reach main() uncaught.
#include <CLI/CLI.hpp>

#include <array>
#include <string>
#include <vector>

#include "apps/cli.h"
#include "tests/fuzz/fuzz_target.h"

namespace va = vantage::apps;

VANTAGE_FUZZ_TARGET(cli_config) {
    // The command on the command line comes from the input's length, so that every command's
    // options are reachable without spending input bytes on it.
    static const std::array<std::vector<std::string>, 13> kCommands = {{
            {"synth"}, {"info"}, {"reconstruct"}, {"depth"}, {"restore"}, {"report"},
            {"dibr"}, {"stream"}, {"eval", "mesh"}, {"bench", "fusion"}, {"bench", "raycast"},
            {"bench", "restore"}, {"bench", "dibr"}}};
    const vantage::fuzz::TempFile file(data, size, ".toml");
    std::vector<std::string> args = {"vantage", "--config", file.path()};
    for (const auto& word : kCommands[size % kCommands.size()]) args.push_back(word);
    std::vector<const char*> argv;
    for (const auto& a : args) argv.push_back(a.c_str());

    CLI::App app{"vantage"};
    va::CommandSet commands;
    va::RegisterAllCommands(app, commands);
    try {
        app.parse(static_cast<int>(argv.size()), argv.data());
    } catch (const CLI::ParseError&) {
    }
    return 0;
}
