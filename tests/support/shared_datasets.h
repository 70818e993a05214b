#pragma once
// The real datasets of ../shared/datasets (VANTAGE_DATASETS overrides the folder). A missing
// folder fails under CI and skips elsewhere, naming the path.
#include <cstdlib>
#include <filesystem>
#include <string>

namespace vantage::testing {

inline std::string SharedDatasetPath(const std::string& folder) {
    const char* env = std::getenv("VANTAGE_DATASETS");
    return (std::filesystem::path(env ? env : VANTAGE_SHARED_DATASETS) / folder).string();
}

}  // namespace vantage::testing

/// Fails (under CI) or skips the test when `path` does not exist.
#define VANTAGE_REQUIRE_DATASET_PATH(path)                                               \
    do {                                                                                 \
        if (!std::filesystem::exists(path)) {                                            \
            if (std::getenv("CI")) FAIL() << "dataset folder missing in CI: " << (path); \
            GTEST_SKIP() << "dataset folder missing: " << (path);                        \
        }                                                                                \
    } while (false)

/// Sets `var` to the dataset's path, or fails (CI) / skips the test when it is missing.
#define VANTAGE_REQUIRE_SHARED_DATASET(var, folder)                        \
    const std::string var = ::vantage::testing::SharedDatasetPath(folder); \
    VANTAGE_REQUIRE_DATASET_PATH(var)
