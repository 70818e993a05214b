// vantage: one binary, one subcommand per pipeline stage (colmap style). Each command file
// registers its subcommand (apps/cli.h); main() parses and runs the chosen one.
// Exit codes: 0 success, 1 data error (vantage::Error), 2 usage error.
#include <CLI/CLI.hpp>
#include <iostream>
#if defined(__GLIBC__)
#include <malloc.h>
#endif

#include "apps/cli.h"

int main(int argc, char** argv) {
#if defined(__GLIBC__)
    // Frame-sized buffers (a 640x480 float image is 1.2 MB) are allocated and freed every
    // frame. By default glibc maps such blocks afresh and gives freed memory at the heap's top
    // back to the kernel, so every frame faulted its pages in again: `vantage stream` on the
    // built-in scene (100 views at 320x180) took 49 000 page faults, 31 000 with these
    // settings (system time 0.52 -> 0.46 s and 0.64 -> 0.44 s in two runs). The process keeps
    // up to 256 MiB of freed memory for reuse instead.
    mallopt(M_MMAP_THRESHOLD, 32 << 20);
    mallopt(M_TRIM_THRESHOLD, 256 << 20);
#endif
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
