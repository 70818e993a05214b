#pragma once
/// @file
/// vantage's error types (STYLE.md section 5). A bad argument throws InvalidArgument; a missing,
/// unreadable or corrupt file throws IoError, which carries the file and, where known, the line.

#include <sstream>
#include <stdexcept>
#include <string>

namespace vantage {

/// Base of every exception vantage throws.
class Error : public std::runtime_error {
  public:
    using std::runtime_error::runtime_error;
};

/// A bad argument or option at an API boundary.
class InvalidArgument : public Error {
  public:
    using Error::Error;
};

/// A missing, unreadable, truncated or inconsistent file. what() reads "file:line: message"
/// (or "file: message" when no line applies), the form compilers use, so editors can jump to it.
class IoError : public Error {
  public:
    IoError(std::string file, int line, const std::string& message)
        : Error(Format(file, line, message)), file_(std::move(file)), line_(line) {}
    IoError(std::string file, const std::string& message) : IoError(std::move(file), 0, message) {}

    /// The file that is at fault.
    const std::string& file() const { return file_; }
    /// 1-based line in file(), or 0 when the fault is not tied to a line.
    int line() const { return line_; }

  private:
    static std::string Format(const std::string& file, int line, const std::string& message) {
        std::ostringstream os;
        os << file;
        if (line > 0) os << ':' << line;
        os << ": " << message;
        return os.str();
    }
    std::string file_;
    int line_ = 0;
};

/// A configured resource limit (for example the volume's memory cap) would be exceeded. The
/// object that throws it is left as it was before the call, so the caller can still save it.
class ResourceLimit : public Error {
  public:
    using Error::Error;
};

}  // namespace vantage

/// Throws vantage::InvalidArgument with a streamed message unless cond holds.
#define VANTAGE_CHECK_ARG(cond, msg)                                                \
    do {                                                                            \
        if (!(cond)) {                                                              \
            std::ostringstream vantage_check_os_;                                   \
            vantage_check_os_ << msg << " (violates " #cond ")";                    \
            throw ::vantage::InvalidArgument(vantage_check_os_.str());              \
        }                                                                           \
    } while (false)

/// Hot-loop invariant, checked in debug builds only.
#ifdef NDEBUG
#define VANTAGE_DCHECK(cond) \
    do {                     \
    } while (false)
#else
#include <cassert>
#define VANTAGE_DCHECK(cond) assert(cond)
#endif
