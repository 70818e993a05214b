#pragma once
// Runs the vantage binary (VANTAGE_BINARY, set by CMake) through the shell, for CLI contract
// tests: exit code and everything it printed.
#include <sys/wait.h>

#include <cstdio>
#include <string>

namespace vantage::testing {

struct CliRun {
    int code = -1;    // exit code; -1 if it did not exit normally
    std::string out;  // stdout and stderr together
};

/// `vantage ARGS` with stderr folded into stdout.
inline CliRun Vantage(const std::string& args) {
    const std::string cmd = std::string(VANTAGE_BINARY) + " " + args + " 2>&1";
    CliRun r;
    FILE* p = popen(cmd.c_str(), "r");
    char buf[4096];
    while (p && std::fgets(buf, sizeof buf, p)) r.out += buf;
    const int status = p ? pclose(p) : -1;
    r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    return r;
}

}  // namespace vantage::testing
