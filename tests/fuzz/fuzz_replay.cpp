// fuzz_replay: runs every fuzz target (linked in, tests/fuzz/fuzz_target.h) on every file of
// <dir>/<target>/ for each directory given, so each crashing input libFuzzer ever found stays a
// regression test of the ordinary build.
//
//   fuzz_replay [--target NAME] DIR...
//
// Exit code 0 when every input returned, 1 when one threw something other than vantage::Error
// (a check failure or a crash aborts the process instead).
#include <algorithm>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <map>
#include <string>
#include <vector>

#include "tests/fuzz/fuzz_target.h"

namespace vantage::fuzz {
namespace {

std::map<std::string, Entry>& Targets() {
    static std::map<std::string, Entry> targets;
    return targets;
}

}  // namespace

Registration::Registration(const char* name, Entry entry) { Targets()[name] = entry; }

}  // namespace vantage::fuzz

int main(int argc, char** argv) {
    namespace fs = std::filesystem;
    std::string only;
    std::vector<fs::path> roots;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        if (a == "--target" && i + 1 < argc) {
            only = argv[++i];
        } else {
            roots.emplace_back(a);
        }
    }
    const auto& targets = vantage::fuzz::Targets();
    if (!only.empty() && targets.count(only) == 0) {
        std::cerr << "fuzz_replay: unknown target '" << only << "'\n";
        return 2;
    }
    int inputs = 0, failures = 0;
    for (const auto& [name, entry] : targets) {
        if (!only.empty() && name != only) continue;
        for (const fs::path& root : roots) {
            std::error_code ec;
            std::vector<fs::path> files;
            for (const auto& e : fs::directory_iterator(root / name, ec)) {
                if (e.is_regular_file()) files.push_back(e.path());
            }
            std::sort(files.begin(), files.end());
            for (const fs::path& f : files) {
                std::ifstream in(f, std::ios::binary);
                const std::vector<char> bytes((std::istreambuf_iterator<char>(in)),
                                              std::istreambuf_iterator<char>());
                ++inputs;
                try {
                    entry(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size());
                } catch (const std::exception& e) {
                    ++failures;
                    std::cerr << name << ": " << f.string() << ": escaped exception: " << e.what()
                              << "\n";
                } catch (...) {
                    ++failures;
                    std::cerr << name << ": " << f.string() << ": escaped a non-std exception\n";
                }
            }
        }
    }
    std::cout << "fuzz_replay: " << inputs << " inputs, " << failures << " failures\n";
    return failures == 0 ? 0 : 1;
}
