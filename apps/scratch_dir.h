#pragma once
/// @file
/// A temporary folder for a benchmark's generated inputs, removed at scope exit.

#include <filesystem>
#include <random>
#include <string>

namespace vantage::apps {

struct ScratchDir {
    std::filesystem::path path;

    /// A new empty folder named `prefix` plus random digits under the system's temporary folder.
    explicit ScratchDir(const std::string& prefix) {
        std::random_device rd;
        path = std::filesystem::temp_directory_path() /
               (prefix + std::to_string(rd()) + std::to_string(rd()));
        std::filesystem::create_directories(path);
    }
    ~ScratchDir() {
        std::error_code ec;
        std::filesystem::remove_all(path, ec);
    }
    ScratchDir(const ScratchDir&) = delete;
    ScratchDir& operator=(const ScratchDir&) = delete;
};

}  // namespace vantage::apps
