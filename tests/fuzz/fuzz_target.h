#pragma once
/// @file
/// One libFuzzer entry point per reader or parser. A target file defines
///
///     VANTAGE_FUZZ_TARGET(tum_list) { ...uses data, size...; return 0; }
///
/// In the libFuzzer build (VANTAGE_FUZZ_LIBFUZZER) this is LLVMFuzzerTestOneInput; in the
/// ordinary build every target is linked into one fuzz_replay binary, which looks entry points
/// up by name (tests/fuzz/regressions/<name>/ holds the inputs it replays).
///
/// Contract: a parser returns a value or throws a vantage::Error subclass. Any other exception
/// escapes the target (libFuzzer reports it as a crash; fuzz_replay as a failure), and
/// VANTAGE_FUZZ_CHECK aborts on a returned value that is not sane.

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "datasets/error.h"

namespace vantage::fuzz {

using Entry = int (*)(const std::uint8_t* data, std::size_t size);

/// Registers an entry point for fuzz_replay (static initialisation of each target file).
struct Registration {
    Registration(const char* name, Entry entry);
};

/// The target's bytes as a string (text parsers take std::string / std::istream).
inline std::string AsString(const std::uint8_t* data, std::size_t size) {
    return std::string(reinterpret_cast<const char*>(data), size);
}

/// A unique temporary file holding the bytes, removed at scope exit (for path-only APIs such
/// as the image decoders). The name ends in `suffix`.
class TempFile {
  public:
    TempFile(const std::uint8_t* data, std::size_t size, const std::string& suffix);
    ~TempFile();
    TempFile(const TempFile&) = delete;
    TempFile& operator=(const TempFile&) = delete;
    const std::string& path() const { return path_; }

  private:
    std::string path_;
};

}  // namespace vantage::fuzz

#define VANTAGE_FUZZ_CHECK(cond)                                                              \
    do {                                                                                      \
        if (!(cond)) {                                                                        \
            std::fprintf(stderr, "%s:%d: fuzz check failed: %s\n", __FILE__, __LINE__, #cond); \
            std::abort();                                                                     \
        }                                                                                     \
    } while (false)

#ifdef VANTAGE_FUZZ_LIBFUZZER
#define VANTAGE_FUZZ_TARGET(name) \
    extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size)
#else
#define VANTAGE_FUZZ_TARGET(name)                                                             \
    static int VantageFuzz_##name(const std::uint8_t* data, std::size_t size);               \
    static const ::vantage::fuzz::Registration vantage_fuzz_registration_##name(#name,       \
                                                                       &VantageFuzz_##name); \
    static int VantageFuzz_##name(const std::uint8_t* data, std::size_t size)
#endif
