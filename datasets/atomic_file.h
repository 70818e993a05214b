#pragma once
/// @file
/// Crash-safe output (part of the header-only vantage::core, so every module writes files the
/// same way). A file is produced under a unique temporary name in its own folder, flushed to disk
/// (fsync) and renamed over the target, which POSIX makes atomic within a file system: a reader,
/// or a run interrupted at any instant (Ctrl-C, kill -9, a full disk), finds either the old file
/// or the complete new one, never a torn one. A failed write removes its temporary and leaves the
/// old file untouched.

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "datasets/error.h"

namespace vantage {

/// A temporary sibling of path, unique per process and call: "DIR/.NAME.tmp<pid>_<n>EXT". The
/// extension is kept last, so writers that choose the format from it (OpenCV) still work, and
/// the leading dot keeps unfinished files out of globs such as DIR/*.png.
inline std::string TempSiblingPath(const std::string& path) {
    static std::atomic<unsigned> counter{0};
    const std::filesystem::path p(path);
    const std::string name = "." + p.filename().string() + ".tmp" + std::to_string(::getpid()) +
                             "_" + std::to_string(counter++) + p.extension().string();
    return (p.parent_path() / name).string();
}

namespace internal {

/// Flushes a finished file to disk. Returns false on failure.
inline bool SyncFile(const std::string& path) {
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) return false;
    const bool ok = ::fsync(fd) == 0;
    return ::close(fd) == 0 && ok;
}

inline void RemoveQuietly(const std::string& path) {
    std::error_code ec;
    std::filesystem::remove(path, ec);
}

}  // namespace internal

namespace internal {

/// Runs write(tmp) on a fresh temporary sibling of path and syncs it; returns the temporary.
/// @throws as WriteFileAtomicWith, the temporary removed.
template <typename WriteFn>
std::string WriteTemporary(const std::string& path, WriteFn&& write) {
    const std::string tmp = TempSiblingPath(path);
    bool ok = false;
    try {
        ok = std::forward<WriteFn>(write)(tmp);
    } catch (const Error&) {
        RemoveQuietly(tmp);
        throw;
    } catch (const std::exception& e) {
        RemoveQuietly(tmp);
        throw IoError(path, std::string("cannot write the file: ") + e.what());
    }
    if (!ok || !SyncFile(tmp)) {
        RemoveQuietly(tmp);
        throw IoError(path, "cannot write the file (folder missing or not writable, or disk full)");
    }
    return tmp;
}

/// Renames the finished temporary over path. @throws IoError naming path (tmp removed).
inline void RenameIntoPlace(const std::string& tmp, const std::string& path) {
    std::error_code ec;
    std::filesystem::rename(tmp, path, ec);
    if (ec) {
        RemoveQuietly(tmp);
        throw IoError(path, "cannot rename the finished temporary file into place: " +
                                ec.message());
    }
}

}  // namespace internal

/// Produces path atomically: write(tmp) must create the complete file at tmp and return true
/// (false, or an exception, means it failed). The temporary is then synced and renamed over path.
/// @throws vantage::IoError naming path if write fails or the rename does; a vantage::Error
///         thrown by write is rethrown as is. In every failure case the temporary is removed and
///         the old file at path is unchanged.
template <typename WriteFn>
void WriteFileAtomicWith(const std::string& path, WriteFn&& write) {
    internal::RenameIntoPlace(internal::WriteTemporary(path, std::forward<WriteFn>(write)), path);
}

/// Files that belong together (a mesh and the summary that describes it): Stage writes and syncs
/// each to its temporary, Commit renames them all into place back to back. A process killed
/// while they are written leaves the earlier set whole; only the microseconds between the
/// renames could mix old and new files. Temporaries not committed are removed by the
/// destructor, so a failed Stage leaves every old file unchanged.
class StagedFiles {
   public:
    StagedFiles() = default;
    StagedFiles(const StagedFiles&) = delete;
    StagedFiles& operator=(const StagedFiles&) = delete;
    ~StagedFiles() {
        for (const auto& [tmp, path] : staged_) internal::RemoveQuietly(tmp);
    }

    /// Writes path's new content to a temporary (as WriteFileAtomicWith, without the rename).
    /// @throws as WriteFileAtomicWith.
    template <typename WriteFn>
    void Stage(const std::string& path, WriteFn&& write) {
        staged_.emplace_back(internal::WriteTemporary(path, std::forward<WriteFn>(write)), path);
    }

    /// Renames every staged file into place, in the order staged.
    /// @throws vantage::IoError on a failed rename (files staged after it stay old).
    void Commit() {
        while (!staged_.empty()) {
            const auto [tmp, path] = staged_.front();
            staged_.erase(staged_.begin());
            internal::RenameIntoPlace(tmp, path);
        }
    }

   private:
    std::vector<std::pair<std::string, std::string>> staged_;  // (temporary, final path)
};

/// Writes n bytes (text or binary) to path atomically.
/// @throws vantage::IoError as WriteFileAtomicWith.
inline void WriteFileAtomic(const std::string& path, const void* data, std::size_t n) {
    WriteFileAtomicWith(path, [data, n](const std::string& tmp) {
        const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
        if (fd < 0) return false;
        const char* p = static_cast<const char*>(data);
        std::size_t left = n;
        while (left > 0) {
            const ssize_t w = ::write(fd, p, left);
            if (w < 0 && errno == EINTR) continue;
            if (w <= 0) {
                ::close(fd);
                return false;
            }
            p += w;
            left -= static_cast<std::size_t>(w);
        }
        return ::close(fd) == 0;
    });
}

/// Writes bytes (text or binary) to path atomically.
/// @throws vantage::IoError as WriteFileAtomicWith.
inline void WriteFileAtomic(const std::string& path, const std::string& bytes) {
    WriteFileAtomic(path, bytes.data(), bytes.size());
}

/// The text counterpart of WriteFileAtomic (same bytes; the name says what callers write).
inline void WriteTextFileAtomic(const std::string& path, const std::string& text) {
    WriteFileAtomic(path, text);
}

}  // namespace vantage
