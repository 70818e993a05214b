#pragma once
/// @file
/// Text parsing shared by the readers. Every failure is an IoError naming the file and line.

#include <fstream>
#include <istream>
#include <memory>
#include <string>
#include <vector>

#include "datasets/types.h"

namespace vantage::internal {

/// Reads a text file (or any stream) line by line, counting lines (1-based) for error messages.
class LineReader {
  public:
    /// @throws vantage::IoError if the file cannot be opened.
    explicit LineReader(std::string path);
    /// Reads from `in` (which must outlive the reader); `name` is the file named in errors.
    LineReader(std::istream& in, std::string name);
    /// Next line without its end-of-line characters; false at end of file.
    bool Next(std::string& line);
    /// Next line that is neither empty nor a '#' comment, split at white space.
    bool NextTokens(std::vector<std::string>& tokens);
    int line() const { return line_; }
    const std::string& path() const { return path_; }
    /// An IoError at the current line.
    [[noreturn]] void Fail(const std::string& message) const;

  private:
    std::string path_;
    std::unique_ptr<std::ifstream> file_;  // set when the reader opened the file itself
    std::istream* in_ = nullptr;
    int line_ = 0;
};

std::vector<std::string> SplitWhitespace(const std::string& line);

/// The largest |timestamp| a file may hold, seconds (year 2096 in Unix time). Keeping
/// |t| <= 4e18 ns < 2^62 makes the difference of any two timestamps exact in int64.
constexpr Timestamp kMaxFileTimestampSeconds = 4'000'000'000;

/// Parses a decimal number of seconds ("1305031102.175304") to nanoseconds exactly, without
/// going through floating point. Returns false on malformed text and on values beyond
/// +-kMaxFileTimestampSeconds.
bool ParseSecondsToNanos(const std::string& text, Timestamp* nanos);
/// Formats nanoseconds as seconds with exactly 9 decimals; ParseSecondsToNanos inverts it.
std::string FormatNanosAsSeconds(Timestamp nanos);

/// Parses a finite double; false on malformed text, trailing characters or non-finite values.
bool ParseFiniteDouble(const std::string& text, double* value);

/// A finite value that fits in a float (calibration numbers are stored as float).
/// @throws vantage::IoError naming file and `what` otherwise.
float CheckedFloat(double value, const std::string& file, const std::string& what);
/// An image width or height from a calibration file: an integral number in [1, 2^20]
/// (OpenCV's limit per side). @throws vantage::IoError naming file and `what` otherwise.
int CheckedImageSide(double value, const std::string& file, const std::string& what);

/// Builds a rigid pose from a row-major 4x4 matrix read from file:line. Checks that all entries
/// are finite, the last row is (0 0 0 1), and the rotation is orthonormal with det +1 within
/// tol, then re-orthonormalizes it so later maths sees an exact rotation.
/// @throws vantage::IoError naming file and line otherwise.
Pose PoseFromRowMajor4x4(const double m[16], const std::string& file, int line, double tol = 2e-3);

/// Pose from TUM's "tx ty tz qx qy qz qw". The quaternion must be finite with a norm within 1%
/// of 1 (it is then normalized).
/// @throws vantage::IoError naming file and line otherwise.
Pose PoseFromTum(const double v[7], const std::string& file, int line);

/// Reads 16 numbers (row-major 4x4, any white space layout) from a file such as a 7-Scenes
/// frame-XXXXXX.pose.txt.
/// @throws vantage::IoError on a missing, short or non-rigid matrix.
Pose ReadPoseMatrixFile(const std::string& path);
/// The parsing core of ReadPoseMatrixFile: the file's text comes from `in`, `name` is named in
/// errors. @throws vantage::IoError on a short or non-rigid matrix.
Pose ParsePoseMatrix(std::istream& in, const std::string& name);

/// Reads a 3x3 camera matrix (9 numbers, row-major) such as 7-Scenes camera-intrinsics.txt.
/// The image size comes from the caller.
/// @throws vantage::IoError on a malformed file or a matrix that is not a pinhole K.
PinholeIntrinsics ReadIntrinsicsMatrixFile(const std::string& path, int width, int height);
/// The parsing core of ReadIntrinsicsMatrixFile. @throws vantage::IoError.
PinholeIntrinsics ParseIntrinsicsMatrix(std::istream& in, const std::string& name, int width,
                                        int height);

/// Reads Open3D's PinholeCameraIntrinsic JSON ({"width", "height", "intrinsic_matrix":
/// column-major 3x3}).
/// @throws vantage::IoError on a malformed file.
PinholeIntrinsics ReadOpen3dCameraJson(const std::string& path);
/// The parsing core of ReadOpen3dCameraJson: `text` is the file's content. The result has a
/// positive size and finite entries. @throws vantage::IoError on malformed JSON.
PinholeIntrinsics ParseOpen3dCameraJson(const std::string& text, const std::string& name);

/// True when path names an Open3D camera JSON (has "intrinsic_matrix").
bool IsOpen3dCameraJson(const std::string& path);

/// Reads intrinsics from a .json (Open3D) or a text 3x3 matrix file; width and height are used
/// for the latter.
/// @throws vantage::IoError on a malformed file.
PinholeIntrinsics ReadIntrinsicsFile(const std::string& path, int width, int height);

}  // namespace vantage::internal
