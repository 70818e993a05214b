// Helpers shared by the fuzz targets (both builds).
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <fstream>

#include <opencv2/core/utils/logger.hpp>

#include "tests/fuzz/fuzz_target.h"

namespace vantage::fuzz {
namespace {

// OpenCV's decoders log every rejected input to stderr; millions of lines slow the fuzzers down
// and bury the sanitizer reports.
const bool kOpenCvQuiet = [] {
    cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT);
    return true;
}();

std::filesystem::path TempRoot() {
    std::error_code ec;
    // A RAM disk when there is one: the image targets write every input to a file.
    if (std::filesystem::is_directory("/dev/shm", ec) && ::access("/dev/shm", W_OK) == 0) {
        return "/dev/shm";
    }
    return std::filesystem::temp_directory_path();
}

}  // namespace

TempFile::TempFile(const std::uint8_t* data, std::size_t size, const std::string& suffix) {
    static std::atomic<unsigned> counter{0};
    static const std::filesystem::path root = TempRoot();
    path_ = (root / ("vantage_fuzz_" + std::to_string(::getpid()) + "_" +
                     std::to_string(counter++) + suffix))
                .string();
    std::ofstream out(path_, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
    if (!out) {
        std::fprintf(stderr, "cannot write %s\n", path_.c_str());
        std::abort();
    }
}

TempFile::~TempFile() {
    std::error_code ec;
    std::filesystem::remove(path_, ec);
}

}  // namespace vantage::fuzz
