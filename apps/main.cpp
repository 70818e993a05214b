// vantage: one binary, one subcommand per pipeline stage (colmap style). Each command file
// registers its subcommand (apps/cli.h); main() parses and runs the chosen one.
// Exit codes: 0 success, 1 data error (vantage::Error), 2 usage error.
#include <CLI/CLI.hpp>
#include <iostream>

#include "apps/cli.h"

int main(int argc, char** argv) {
    namespace va = vantage::apps;
    CLI::App app{"vantage: RGB-D video to the view through a tablet held as a window"};
    va::CommandSet commands;
    va::RegisterAllCommands(app, commands);

    try {
        app.parse(argc, argv);
    } catch (const CLI::CallForHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForAllHelp& e) {
        return app.exit(e);
    } catch (const CLI::CallForVersion& e) {
        return app.exit(e);
    } catch (const CLI::ParseError& e) {
        app.exit(e);
        return 2;
    }

    try {
        const int rc = commands.RunSelected();
        return rc < 0 ? 2 : rc;
    } catch (const vantage::InvalidArgument& e) {
        std::cerr << "vantage: usage error: " << e.what() << "\n";
        return 2;
    } catch (const vantage::Error& e) {
        std::cerr << "vantage: error: " << e.what() << "\n";
        return 1;
    } catch (const std::exception& e) {  // e.g. cv::Exception from a decoder, std::bad_alloc
        std::cerr << "vantage: error: " << e.what() << "\n";
        return 1;
    }
}
