#include "datasets/internal/parse.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <iomanip>
#include <limits>
#include <sstream>

#include <Eigen/SVD>
#include <nlohmann/json.hpp>

namespace vantage::internal {

LineReader::LineReader(std::string path)
    : path_(std::move(path)), file_(std::make_unique<std::ifstream>(path_)), in_(file_.get()) {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path_, ec) || !*file_) {
        throw IoError(path_, "cannot open the file");
    }
}

LineReader::LineReader(std::istream& in, std::string name) : path_(std::move(name)), in_(&in) {}

bool LineReader::Next(std::string& line) {
    if (!std::getline(*in_, line)) return false;
    ++line_;
    while (!line.empty() && (line.back() == '\r' || line.back() == '\n')) line.pop_back();
    return true;
}

bool LineReader::NextTokens(std::vector<std::string>& tokens) {
    std::string line;
    while (Next(line)) {
        tokens = SplitWhitespace(line);
        if (tokens.empty() || tokens[0][0] == '#') continue;
        return true;
    }
    return false;
}

void LineReader::Fail(const std::string& message) const { throw IoError(path_, line_, message); }

std::vector<std::string> SplitWhitespace(const std::string& line) {
    std::vector<std::string> out;
    std::istringstream is(line);
    std::string tok;
    while (is >> tok) out.push_back(tok);
    return out;
}

bool ParseSecondsToNanos(const std::string& text, Timestamp* nanos) {
    std::size_t i = 0;
    bool negative = false;
    if (i < text.size() && (text[i] == '-' || text[i] == '+')) negative = text[i++] == '-';
    Timestamp whole = 0;
    int whole_digits = 0;
    for (; i < text.size() && std::isdigit(static_cast<unsigned char>(text[i])); ++i) {
        if (++whole_digits > 10) return false;  // also bounds `whole` before the check below
        whole = whole * 10 + (text[i] - '0');
    }
    Timestamp frac = 0;
    int frac_digits = 0;
    if (i < text.size() && text[i] == '.') {
        ++i;
        for (; i < text.size() && std::isdigit(static_cast<unsigned char>(text[i])); ++i) {
            if (frac_digits < 9) {
                frac = frac * 10 + (text[i] - '0');
                ++frac_digits;
            } else if (text[i] != '0') {
                return false;  // below a nanosecond: refuse rather than round silently
            }
        }
    }
    if (i != text.size() || (whole_digits == 0 && frac_digits == 0)) return false;
    // Beyond the bound whole * 10^9 could overflow int64 (9999999999 s would).
    if (whole > kMaxFileTimestampSeconds || (whole == kMaxFileTimestampSeconds && frac > 0)) {
        return false;
    }
    for (int d = frac_digits; d < 9; ++d) frac *= 10;
    const Timestamp v = whole * kNanosPerSecond + frac;
    *nanos = negative ? -v : v;
    return true;
}

std::string FormatNanosAsSeconds(Timestamp nanos) {
    std::ostringstream os;
    if (nanos < 0) {
        os << '-';
        nanos = -nanos;
    }
    os << nanos / kNanosPerSecond << '.' << std::setw(9) << std::setfill('0')
       << nanos % kNanosPerSecond;
    return os.str();
}

bool ParseFiniteDouble(const std::string& text, double* value) {
    if (text.empty()) return false;
    errno = 0;
    char* end = nullptr;
    const double v = std::strtod(text.c_str(), &end);
    if (end != text.c_str() + text.size() || errno == ERANGE || !std::isfinite(v)) return false;
    *value = v;
    return true;
}

float CheckedFloat(double value, const std::string& file, const std::string& what) {
    if (!std::isfinite(value) || std::abs(value) > std::numeric_limits<float>::max()) {
        std::ostringstream os;
        os << what << " = " << value << " is not a finite single-precision number";
        throw IoError(file, os.str());
    }
    return static_cast<float>(value);
}

int CheckedImageSide(double value, const std::string& file, const std::string& what) {
    if (!(value >= 1 && value <= (1 << 20)) || value != std::floor(value)) {
        std::ostringstream os;
        os << what << " = " << value << " is not an image size in pixels (1 .. 2^20)";
        throw IoError(file, os.str());
    }
    return static_cast<int>(value);
}

Pose PoseFromRowMajor4x4(const double m[16], const std::string& file, int line, double tol) {
    Eigen::Matrix4d mat;
    for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) mat(r, c) = m[4 * r + c];
    if (!mat.allFinite()) throw IoError(file, line, "pose has non-finite entries");
    const Eigen::RowVector4d last = mat.row(3);
    if ((last - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > 1e-6) {
        throw IoError(file, line, "pose matrix's last row is not (0 0 0 1)");
    }
    const Eigen::Matrix3d r = mat.topLeftCorner<3, 3>();
    const double err = (r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
    if (err > tol) {
        std::ostringstream os;
        os << "pose rotation is not orthonormal (max |R^T R - I| = " << err << " > " << tol << ")";
        throw IoError(file, line, os.str());
    }
    if (r.determinant() < 0) throw IoError(file, line, "pose rotation is a reflection (det < 0)");
    // Nearest rotation (polar decomposition through the SVD).
    const Eigen::JacobiSVD<Eigen::Matrix3d> svd(r, Eigen::ComputeFullU | Eigen::ComputeFullV);
    Pose pose = Pose::Identity();
    pose.linear() = svd.matrixU() * svd.matrixV().transpose();
    pose.translation() = mat.topRightCorner<3, 1>();
    return pose;
}

Pose PoseFromTum(const double v[7], const std::string& file, int line) {
    for (int i = 0; i < 7; ++i) {
        if (!std::isfinite(v[i])) throw IoError(file, line, "pose has non-finite entries");
    }
    Eigen::Quaterniond q(v[6], v[3], v[4], v[5]);  // Eigen's constructor order is w, x, y, z
    const double n = q.norm();
    if (std::abs(n - 1.0) > 0.01) {
        std::ostringstream os;
        os << "quaternion norm " << n << " is not 1 (rotation is not orthonormal)";
        throw IoError(file, line, os.str());
    }
    Pose pose = Pose::Identity();
    pose.linear() = q.normalized().toRotationMatrix();
    pose.translation() = Eigen::Vector3d(v[0], v[1], v[2]);
    return pose;
}

namespace {

std::vector<double> ReadAllNumbers(LineReader& reader, std::size_t expected) {
    const std::string& path = reader.path();
    std::vector<double> values;
    std::vector<std::string> tokens;
    while (reader.NextTokens(tokens)) {
        for (const auto& tok : tokens) {
            double x = 0;
            if (!ParseFiniteDouble(tok, &x)) {
                if (tok == "inf" || tok == "-inf" || tok == "nan" || tok == "-nan") {
                    reader.Fail("non-finite value '" + tok + "'");
                }
                reader.Fail("not a number: '" + tok + "'");
            }
            values.push_back(x);
        }
        if (values.size() > expected) reader.Fail("more than " + std::to_string(expected) +
                                                  " numbers");
    }
    if (values.size() != expected) {
        throw IoError(path, reader.line(),
                      "expected " + std::to_string(expected) + " numbers, found " +
                          std::to_string(values.size()) + " (truncated file?)");
    }
    return values;
}

PinholeIntrinsics FromMatrix(const double k[9], int width, int height, const std::string& path) {
    const bool pinhole = k[1] == 0 && k[3] == 0 && k[6] == 0 && k[7] == 0 && k[8] == 1;
    if (!pinhole) throw IoError(path, "not a pinhole camera matrix [fx 0 cx; 0 fy cy; 0 0 1]");
    PinholeIntrinsics K;
    K.fx = CheckedFloat(k[0], path, "fx");
    K.fy = CheckedFloat(k[4], path, "fy");
    K.cx = CheckedFloat(k[2], path, "cx");
    K.cy = CheckedFloat(k[5], path, "cy");
    K.width = width;
    K.height = height;
    return K;
}

}  // namespace

Pose ReadPoseMatrixFile(const std::string& path) {
    LineReader reader(path);
    const std::vector<double> v = ReadAllNumbers(reader, 16);
    return PoseFromRowMajor4x4(v.data(), path, 1);
}

Pose ParsePoseMatrix(std::istream& in, const std::string& name) {
    LineReader reader(in, name);
    const std::vector<double> v = ReadAllNumbers(reader, 16);
    return PoseFromRowMajor4x4(v.data(), name, 1);
}

PinholeIntrinsics ReadIntrinsicsMatrixFile(const std::string& path, int width, int height) {
    LineReader reader(path);
    const std::vector<double> v = ReadAllNumbers(reader, 9);
    return FromMatrix(v.data(), width, height, path);
}

PinholeIntrinsics ParseIntrinsicsMatrix(std::istream& in, const std::string& name, int width,
                                        int height) {
    LineReader reader(in, name);
    const std::vector<double> v = ReadAllNumbers(reader, 9);
    return FromMatrix(v.data(), width, height, name);
}

bool IsOpen3dCameraJson(const std::string& path) {
    std::ifstream in(path);
    if (!in) return false;
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str().find("\"intrinsic_matrix\"") != std::string::npos;
}

PinholeIntrinsics ReadOpen3dCameraJson(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw IoError(path, "cannot open the file");
    std::stringstream ss;
    ss << in.rdbuf();
    return ParseOpen3dCameraJson(ss.str(), path);
}

PinholeIntrinsics ParseOpen3dCameraJson(const std::string& text, const std::string& path) {
    nlohmann::json j;
    try {
        j = nlohmann::json::parse(text);
        const auto& m = j.at("intrinsic_matrix");
        if (!m.is_array() || m.size() != 9) {
            throw IoError(path, "\"intrinsic_matrix\" must hold 9 numbers");
        }
        // Open3D stores the 3x3 matrix column-major.
        double k[9];
        for (int c = 0; c < 3; ++c)
            for (int r = 0; r < 3; ++r) k[3 * r + c] = m.at(3 * c + r).get<double>();
        return FromMatrix(k, CheckedImageSide(j.at("width").get<double>(), path, "width"),
                          CheckedImageSide(j.at("height").get<double>(), path, "height"), path);
    } catch (const nlohmann::json::exception& e) {
        throw IoError(path, std::string("malformed camera JSON: ") + e.what());
    }
}

PinholeIntrinsics ReadIntrinsicsFile(const std::string& path, int width, int height) {
    if (std::filesystem::path(path).extension() == ".json") return ReadOpen3dCameraJson(path);
    return ReadIntrinsicsMatrixFile(path, width, height);
}

}  // namespace vantage::internal
