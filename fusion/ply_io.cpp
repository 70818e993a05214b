// PLY files <-> TriangleMesh (WritePly, ReadPly of fusion/mesh.h).
//
// Format reference: Greg Turk, "The PLY Polygon File Format" (1994), as written by MeshLab
// (VCGLIB), Open3D and vantage's synthetic ground truth. The reader is a small two-stage parser:
// the ASCII header becomes a list of elements and typed properties, then one body reader per
// encoding (ASCII tokens or little-endian bytes) walks the elements in file order behind one
// interface, so both encodings share every check. All multi-byte values are assembled from bytes
// with shifts, so the code does not depend on the host's byte order.
#include "fusion/mesh.h"

#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>


#include "datasets/atomic_file.h"
#include "datasets/error.h"

namespace vantage {
namespace {

namespace fs = std::filesystem;

// ---------------------------------------------------------------------------------------------
// Writing.

void AppendU8(std::string* out, std::uint8_t v) { out->push_back(static_cast<char>(v)); }

void AppendU32Le(std::string* out, std::uint32_t v) {
    for (int k = 0; k < 4; ++k) out->push_back(static_cast<char>((v >> (8 * k)) & 0xffu));
}

void AppendF32Le(std::string* out, float f) {
    std::uint32_t bits = 0;
    std::memcpy(&bits, &f, sizeof(bits));
    AppendU32Le(out, bits);
}

// ---------------------------------------------------------------------------------------------
// Header.

enum class PlyType { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

bool ParseType(std::string_view name, PlyType* type) {
    struct Entry {
        std::string_view name;
        PlyType type;
    };
    static constexpr Entry kTypes[] = {
        {"char", PlyType::kInt8},      {"int8", PlyType::kInt8},
        {"uchar", PlyType::kUint8},    {"uint8", PlyType::kUint8},
        {"short", PlyType::kInt16},    {"int16", PlyType::kInt16},
        {"ushort", PlyType::kUint16},  {"uint16", PlyType::kUint16},
        {"int", PlyType::kInt32},      {"int32", PlyType::kInt32},
        {"uint", PlyType::kUint32},    {"uint32", PlyType::kUint32},
        {"float", PlyType::kFloat32},  {"float32", PlyType::kFloat32},
        {"double", PlyType::kFloat64}, {"float64", PlyType::kFloat64},
    };
    for (const Entry& e : kTypes) {
        if (e.name == name) {
            *type = e.type;
            return true;
        }
    }
    return false;
}

std::size_t TypeSize(PlyType t) {
    switch (t) {
        case PlyType::kInt8:
        case PlyType::kUint8:
            return 1;
        case PlyType::kInt16:
        case PlyType::kUint16:
            return 2;
        case PlyType::kInt32:
        case PlyType::kUint32:
        case PlyType::kFloat32:
            return 4;
        case PlyType::kFloat64:
            return 8;
    }
    return 0;
}

bool IsInteger(PlyType t) { return t != PlyType::kFloat32 && t != PlyType::kFloat64; }

const char* TypeName(PlyType t) {
    switch (t) {
        case PlyType::kInt8:
            return "char";
        case PlyType::kUint8:
            return "uchar";
        case PlyType::kInt16:
            return "short";
        case PlyType::kUint16:
            return "ushort";
        case PlyType::kInt32:
            return "int";
        case PlyType::kUint32:
            return "uint";
        case PlyType::kFloat32:
            return "float";
        case PlyType::kFloat64:
            return "double";
    }
    return "?";
}

struct PlyProperty {
    std::string name;
    PlyType type = PlyType::kFloat32;  // value type (of the items, for a list)
    bool is_list = false;
    PlyType count_type = PlyType::kUint8;  // lists only, an integer type
    int line = 0;                          // header line, 1-based
};

struct PlyElement {
    std::string name;
    std::size_t count = 0;
    std::vector<PlyProperty> properties;
    int line = 0;

    int Find(std::string_view prop) const {
        for (std::size_t i = 0; i < properties.size(); ++i) {
            if (properties[i].name == prop) return static_cast<int>(i);
        }
        return -1;
    }
};

enum class PlyFormat { kAscii, kBinaryLittleEndian };

struct PlyHeader {
    PlyFormat format = PlyFormat::kAscii;
    std::vector<PlyElement> elements;
    std::size_t body_offset = 0;  // first byte after "end_header\n"
    int body_line = 0;            // line number of the first body line (ASCII)
};

std::vector<std::string_view> SplitWords(std::string_view line) {
    std::vector<std::string_view> words;
    std::size_t i = 0;
    while (i < line.size()) {
        while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
        const std::size_t start = i;
        while (i < line.size() && line[i] != ' ' && line[i] != '\t') ++i;
        if (i > start) words.push_back(line.substr(start, i - start));
    }
    return words;
}

PlyHeader ParseHeader(const std::string& path, std::string_view data) {
    PlyHeader header;
    std::size_t pos = 0;
    int line_no = 0;
    bool have_format = false;
    while (true) {
        if (pos >= data.size()) {
            throw IoError(path, line_no, "the header ends without 'end_header'");
        }
        const std::size_t eol = data.find('\n', pos);
        if (eol == std::string_view::npos) {
            throw IoError(path, line_no + 1, "the header ends without 'end_header'");
        }
        std::string_view line = data.substr(pos, eol - pos);
        if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
        pos = eol + 1;
        ++line_no;
        if (line_no == 1) {
            if (line != "ply") {
                throw IoError(path, 1, "not a PLY file (the first line must be 'ply')");
            }
            continue;
        }
        const std::vector<std::string_view> w = SplitWords(line);
        if (w.empty()) continue;  // tolerated, though the format has no blank header lines
        const std::string_view key = w[0];
        if (key == "comment" || key == "obj_info") continue;
        if (key == "end_header") {
            if (!have_format) throw IoError(path, line_no, "no 'format' line before end_header");
            header.body_offset = pos;
            header.body_line = line_no + 1;
            return header;
        }
        if (key == "format") {
            if (w.size() != 3) {
                throw IoError(path, line_no, "expected 'format <encoding> 1.0'");
            }
            if (w[1] == "ascii") {
                header.format = PlyFormat::kAscii;
            } else if (w[1] == "binary_little_endian") {
                header.format = PlyFormat::kBinaryLittleEndian;
            } else if (w[1] == "binary_big_endian") {
                throw IoError(path, line_no,
                              "binary_big_endian PLY is not supported (convert it to "
                              "binary_little_endian or ascii)");
            } else {
                throw IoError(path, line_no, "unknown PLY encoding '" + std::string(w[1]) + "'");
            }
            if (w[2].substr(0, 2) != "1.") {
                throw IoError(path, line_no,
                              "unsupported PLY version '" + std::string(w[2]) + "' (need 1.x)");
            }
            have_format = true;
        } else if (key == "element") {
            if (w.size() != 3) throw IoError(path, line_no, "expected 'element <name> <count>'");
            PlyElement e;
            e.name = std::string(w[1]);
            e.line = line_no;
            const auto r = std::from_chars(w[2].data(), w[2].data() + w[2].size(), e.count);
            if (r.ec != std::errc() || r.ptr != w[2].data() + w[2].size()) {
                throw IoError(path, line_no,
                              "bad element count '" + std::string(w[2]) +
                                  "' (need an integer "
                                  ">= 0)");
            }
            for (const PlyElement& other : header.elements) {
                if (other.name == e.name) {
                    throw IoError(path, line_no, "element '" + e.name + "' appears twice");
                }
            }
            header.elements.push_back(std::move(e));
        } else if (key == "property") {
            if (header.elements.empty()) {
                throw IoError(path, line_no, "property before the first 'element' line");
            }
            PlyProperty p;
            p.line = line_no;
            if (w.size() >= 2 && w[1] == "list") {
                if (w.size() != 5) {
                    throw IoError(path, line_no,
                                  "expected 'property list <count type> <item type> <name>'");
                }
                if (!ParseType(w[2], &p.count_type)) {
                    throw IoError(path, line_no,
                                  "unknown property type '" + std::string(w[2]) + "'");
                }
                if (!IsInteger(p.count_type)) {
                    throw IoError(
                        path, line_no,
                        "a list count must have an integer type, not '" + std::string(w[2]) + "'");
                }
                if (!ParseType(w[3], &p.type)) {
                    throw IoError(path, line_no,
                                  "unknown property type '" + std::string(w[3]) + "'");
                }
                p.is_list = true;
                p.name = std::string(w[4]);
            } else {
                if (w.size() != 3)
                    throw IoError(path, line_no, "expected 'property <type> <name>'");
                if (!ParseType(w[1], &p.type)) {
                    throw IoError(path, line_no,
                                  "unknown property type '" + std::string(w[1]) + "'");
                }
                p.name = std::string(w[2]);
            }
            header.elements.back().properties.push_back(std::move(p));
        } else {
            throw IoError(path, line_no, "unknown header keyword '" + std::string(key) + "'");
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Body readers. Both expose the same interface: Scalar(type) reads one value as double, Count
// (type) one list length, Skip(type) passes over a value; errors name the element and instance.

class BinaryBody {
  public:
    BinaryBody(const std::string& path, std::string_view data, std::size_t offset)
        : path_(path), p_(data.data() + offset), end_(data.data() + data.size()) {}

    void SetContext(const char* element, std::size_t index, std::size_t count) {
        ctx_element_ = element;
        ctx_index_ = index;
        ctx_count_ = count;
    }
    std::size_t remaining() const { return static_cast<std::size_t>(end_ - p_); }

    double Scalar(PlyType t) {
        const std::size_t n = TypeSize(t);
        if (remaining() < n) Truncated();
        const auto* b = reinterpret_cast<const unsigned char*>(p_);
        p_ += n;
        switch (t) {
            case PlyType::kInt8:
                return static_cast<std::int8_t>(b[0]);
            case PlyType::kUint8:
                return b[0];
            case PlyType::kInt16:
                return static_cast<std::int16_t>(U16(b));
            case PlyType::kUint16:
                return U16(b);
            case PlyType::kInt32:
                return static_cast<std::int32_t>(U32(b));
            case PlyType::kUint32:
                return U32(b);
            case PlyType::kFloat32: {
                const std::uint32_t bits = U32(b);
                float f = 0;
                std::memcpy(&f, &bits, sizeof(f));
                return f;
            }
            case PlyType::kFloat64: {
                const std::uint64_t bits = U32(b) | (static_cast<std::uint64_t>(U32(b + 4)) << 32);
                double d = 0;
                std::memcpy(&d, &bits, sizeof(d));
                return d;
            }
        }
        return 0;
    }
    void Skip(PlyType t) {
        const std::size_t n = TypeSize(t);
        if (remaining() < n) Truncated();
        p_ += n;
    }
    void SkipN(PlyType t, std::size_t n) {
        const std::size_t bytes = TypeSize(t) * n;
        if (remaining() < bytes) Truncated();
        p_ += bytes;
    }
    /// Trailing bytes after the last element are tolerated (some writers pad).
    void Finish() {}

    [[noreturn]] void Fail(const std::string& message) const {
        std::ostringstream os;
        os << ctx_element_ << " " << ctx_index_ << " of " << ctx_count_ << ": " << message;
        throw IoError(path_, os.str());
    }

  private:
    static std::uint32_t U16(const unsigned char* b) {
        return static_cast<std::uint32_t>(b[0]) | (static_cast<std::uint32_t>(b[1]) << 8);
    }
    static std::uint32_t U32(const unsigned char* b) {
        return static_cast<std::uint32_t>(b[0]) | (static_cast<std::uint32_t>(b[1]) << 8) |
               (static_cast<std::uint32_t>(b[2]) << 16) | (static_cast<std::uint32_t>(b[3]) << 24);
    }
    [[noreturn]] void Truncated() const { Fail("the file is truncated"); }

    const std::string& path_;
    const char* p_;
    const char* end_;
    const char* ctx_element_ = "";
    std::size_t ctx_index_ = 0, ctx_count_ = 0;
};

class AsciiBody {
  public:
    AsciiBody(const std::string& path, std::string_view data, std::size_t offset, int line)
        : path_(path), p_(data.data() + offset), end_(data.data() + data.size()), line_(line) {}

    void SetContext(const char* element, std::size_t index, std::size_t count) {
        ctx_element_ = element;
        ctx_index_ = index;
        ctx_count_ = count;
    }
    /// A lower bound on the number of values left (each takes at least one byte).
    std::size_t remaining() const { return static_cast<std::size_t>(end_ - p_); }

    double Scalar(PlyType t) {
        const std::string_view tok = Next();
        std::string_view digits = tok;
        if (!digits.empty() && digits.front() == '+')
            digits.remove_prefix(1);  // from_chars: no '+'
        double v = 0;
        const auto r = std::from_chars(digits.data(), digits.data() + digits.size(), v);
        if (r.ec == std::errc::result_out_of_range) {
            Fail("value '" + std::string(tok) + "' is out of range");
        }
        if (r.ec != std::errc() || r.ptr != digits.data() + digits.size()) {
            Fail("'" + std::string(tok) + "' is not a number");
        }
        if (IsInteger(t) && v != std::floor(v)) {
            Fail("'" + std::string(tok) + "' is not an integer (property type " +
                 std::string(TypeName(t)) + ")");
        }
        return v;
    }
    void Skip(PlyType /*t*/) { Next(); }
    void SkipN(PlyType t, std::size_t n) {
        for (std::size_t i = 0; i < n; ++i) Skip(t);
    }
    void Finish() {
        SkipSpace();
        if (p_ != end_) {
            throw IoError(path_, line_,
                          "unexpected data after the last element (an element count in the header "
                          "is too small?)");
        }
    }

    [[noreturn]] void Fail(const std::string& message) const {
        std::ostringstream os;
        os << ctx_element_ << " " << ctx_index_ << " of " << ctx_count_ << ": " << message;
        throw IoError(path_, line_, os.str());
    }

  private:
    /// Skips white space, counting the newlines it passes into pending_lines_: line_ only moves
    /// when the next token starts, so that an error at the end of the file names the last line
    /// that has data.
    void SkipSpace() {
        while (p_ != end_ && (*p_ == ' ' || *p_ == '\t' || *p_ == '\r' || *p_ == '\n')) {
            if (*p_ == '\n') ++pending_lines_;
            ++p_;
        }
        if (p_ != end_) {
            line_ += pending_lines_;
            pending_lines_ = 0;
        }
    }
    std::string_view Next() {
        SkipSpace();
        if (p_ == end_) Fail("the file ends early (truncated, or an element count is too large)");
        const char* start = p_;
        while (p_ != end_ && *p_ != ' ' && *p_ != '\t' && *p_ != '\r' && *p_ != '\n') ++p_;
        return {start, static_cast<std::size_t>(p_ - start)};
    }

    const std::string& path_;
    const char* p_;
    const char* end_;
    int line_;  // of the current token
    int pending_lines_ = 0;
    const char* ctx_element_ = "";
    std::size_t ctx_index_ = 0, ctx_count_ = 0;
};

// ---------------------------------------------------------------------------------------------
// Element readers, shared by both encodings.

/// What the vertex element's properties mean to us.
enum class VertexRole : std::uint8_t { kIgnore, kX, kY, kZ, kNx, kNy, kNz, kRed, kGreen, kBlue };

struct VertexLayout {
    std::vector<VertexRole> roles;  // one per property
    bool normals = false;
    bool colors = false;
};

VertexLayout PlanVertices(const std::string& path, const PlyElement& e) {
    VertexLayout layout;
    layout.roles.assign(e.properties.size(), VertexRole::kIgnore);
    auto scalar = [&](const char* name) {
        const int i = e.Find(name);
        if (i >= 0 && e.properties[i].is_list) {
            throw IoError(path, e.properties[i].line,
                          std::string("vertex property '") + name + "' must not be a list");
        }
        return i;
    };
    const int x = scalar("x"), y = scalar("y"), z = scalar("z");
    for (const auto& [idx, name] : {std::pair{x, "x"}, std::pair{y, "y"}, std::pair{z, "z"}}) {
        if (idx < 0) {
            throw IoError(path, e.line,
                          std::string("element vertex has no property '") + name + "'");
        }
    }
    layout.roles[x] = VertexRole::kX;
    layout.roles[y] = VertexRole::kY;
    layout.roles[z] = VertexRole::kZ;
    const int nx = scalar("nx"), ny = scalar("ny"), nz = scalar("nz");
    if (nx >= 0 && ny >= 0 && nz >= 0) {
        layout.roles[nx] = VertexRole::kNx;
        layout.roles[ny] = VertexRole::kNy;
        layout.roles[nz] = VertexRole::kNz;
        layout.normals = true;
    }
    const int r = scalar("red"), g = scalar("green"), b = scalar("blue");
    if (r >= 0 && g >= 0 && b >= 0) {
        for (const int i : {r, g, b}) {
            if (e.properties[i].type != PlyType::kUint8) {
                throw IoError(path, e.properties[i].line,
                              "colour property '" + e.properties[i].name + "' has type " +
                                  TypeName(e.properties[i].type) +
                                  "; only uchar colours are supported");
            }
        }
        layout.roles[r] = VertexRole::kRed;
        layout.roles[g] = VertexRole::kGreen;
        layout.roles[b] = VertexRole::kBlue;
        layout.colors = true;
    }
    return layout;
}

/// Reads one list length and checks it.
template <class Body>
std::size_t ReadCount(Body& body, const PlyProperty& p) {
    const double n = body.Scalar(p.count_type);
    if (n < 0) body.Fail("negative list length for property '" + p.name + "'");
    // Every item takes at least one byte: a longer list cannot fit (and is garbage).
    if (n > static_cast<double>(body.remaining())) {
        body.Fail("list '" + p.name + "' is longer than the rest of the file (truncated?)");
    }
    return static_cast<std::size_t>(n);
}

template <class Body>
void SkipProperty(Body& body, const PlyProperty& p) {
    if (p.is_list) {
        body.SkipN(p.type, ReadCount(body, p));
    } else {
        body.Skip(p.type);
    }
}

/// Smallest byte size of one instance (lists counted as empty), to reject absurd counts before
/// allocating.
std::size_t MinInstanceBytes(const PlyElement& e, PlyFormat format) {
    std::size_t bytes = 0;
    for (const PlyProperty& p : e.properties) {
        // A binary value takes its size; an ASCII value at least one character and a separator
        // (the last one of the file may lack the separator, hence the slack below).
        bytes += format == PlyFormat::kAscii ? 2 : TypeSize(p.is_list ? p.count_type : p.type);
    }
    return bytes;
}

template <class Body>
void CheckCountFits(const std::string& path, Body& body, const PlyElement& e, PlyFormat format) {
    const std::size_t per = MinInstanceBytes(e, format);
    if (per == 0 || e.count == 0) return;
    const std::size_t available = body.remaining() + (format == PlyFormat::kAscii ? 1 : 0);
    if (e.count > available / per) {
        std::ostringstream os;
        os << "element '" << e.name << "' declares " << e.count
           << " instances but the file has room for at most " << available / per
           << " (truncated, or a corrupt header)";
        throw IoError(path, e.line, os.str());
    }
}

template <class Body>
void ReadVertices(Body& body, const PlyElement& e, const VertexLayout& layout, TriangleMesh* mesh) {
    mesh->vertices.resize(e.count);
    if (layout.normals) mesh->normals.resize(e.count);
    if (layout.colors) mesh->colors.resize(e.count);
    for (std::size_t i = 0; i < e.count; ++i) {
        body.SetContext("vertex", i, e.count);
        double xyz[3] = {0, 0, 0};
        for (std::size_t k = 0; k < e.properties.size(); ++k) {
            const PlyProperty& p = e.properties[k];
            const VertexRole role = layout.roles[k];
            if (role == VertexRole::kIgnore) {
                SkipProperty(body, p);
                continue;
            }
            const double v = body.Scalar(p.type);
            switch (role) {
                case VertexRole::kX:
                    xyz[0] = v;
                    break;
                case VertexRole::kY:
                    xyz[1] = v;
                    break;
                case VertexRole::kZ:
                    xyz[2] = v;
                    break;
                case VertexRole::kNx:
                    mesh->normals[i].x() = static_cast<float>(v);
                    break;
                case VertexRole::kNy:
                    mesh->normals[i].y() = static_cast<float>(v);
                    break;
                case VertexRole::kNz:
                    mesh->normals[i].z() = static_cast<float>(v);
                    break;
                case VertexRole::kRed:
                case VertexRole::kGreen:
                case VertexRole::kBlue:
                    if (v < 0 || v > 255) body.Fail("colour value out of [0, 255]");
                    mesh->colors[i][static_cast<int>(role) - static_cast<int>(VertexRole::kRed)] =
                        static_cast<std::uint8_t>(v);
                    break;
                case VertexRole::kIgnore:
                    break;
            }
        }
        const Eigen::Vector3f pf(static_cast<float>(xyz[0]), static_cast<float>(xyz[1]),
                                 static_cast<float>(xyz[2]));
        if (!pf.allFinite()) body.Fail("non-finite vertex position");
        mesh->vertices[i] = pf;
    }
}

template <class Body>
void ReadFaces(const std::string& path,
               Body& body,
               const PlyElement& e,
               std::size_t num_vertices,
               TriangleMesh* mesh) {
    int list = e.Find("vertex_indices");
    if (list < 0) list = e.Find("vertex_index");  // older writers' name
    if (list < 0) {
        throw IoError(path, e.line, "element face has no list property 'vertex_indices'");
    }
    const PlyProperty& lp = e.properties[list];
    if (!lp.is_list) {
        throw IoError(path, lp.line, "face property '" + lp.name + "' must be a list");
    }
    if (!IsInteger(lp.type)) {
        throw IoError(
            path, lp.line,
            "face indices must have an integer type, not " + std::string(TypeName(lp.type)));
    }
    mesh->triangles.reserve(mesh->triangles.size() + e.count);
    std::vector<int> poly;
    for (std::size_t f = 0; f < e.count; ++f) {
        body.SetContext("face", f, e.count);
        for (std::size_t k = 0; k < e.properties.size(); ++k) {
            const PlyProperty& p = e.properties[k];
            if (static_cast<int>(k) != list) {
                SkipProperty(body, p);
                continue;
            }
            const std::size_t n = ReadCount(body, p);
            poly.clear();
            for (std::size_t j = 0; j < n; ++j) {
                const double idx = body.Scalar(p.type);
                if (idx < 0 || idx >= static_cast<double>(num_vertices)) {
                    std::ostringstream os;
                    os << "vertex index " << idx << " out of range [0, " << num_vertices << ")";
                    body.Fail(os.str());
                }
                poly.push_back(static_cast<int>(idx));
            }
            // Fan triangulation keeps the polygon's winding. Fewer than 3 indices (points,
            // lines) make no surface and are skipped.
            for (std::size_t j = 1; j + 1 < poly.size(); ++j) {
                mesh->triangles.emplace_back(poly[0], poly[j], poly[j + 1]);
            }
        }
    }
}

template <class Body>
TriangleMesh ReadBody(const std::string& path, const PlyHeader& header, Body& body) {
    const PlyElement* vertex = nullptr;
    for (const PlyElement& e : header.elements) {
        if (e.name == "vertex") vertex = &e;
    }
    if (vertex == nullptr) throw IoError(path, "the header declares no 'vertex' element");
    if (vertex->count > static_cast<std::size_t>(std::numeric_limits<int>::max())) {
        throw IoError(path, vertex->line, "too many vertices for int indices");
    }
    const VertexLayout layout = PlanVertices(path, *vertex);

    TriangleMesh mesh;
    for (const PlyElement& e : header.elements) {
        CheckCountFits(path, body, e, header.format);
        if (&e == vertex) {
            ReadVertices(body, e, layout, &mesh);
        } else if (e.name == "face") {
            ReadFaces(path, body, e, vertex->count, &mesh);
        } else {
            // Other elements (edges, materials, ...) are skipped value by value.
            for (std::size_t i = 0; i < e.count; ++i) {
                body.SetContext(e.name.c_str(), i, e.count);
                for (const PlyProperty& p : e.properties) SkipProperty(body, p);
            }
        }
    }
    body.Finish();
    return mesh;
}

std::string ReadWholeFile(const std::string& path) {
    std::error_code ec;
    if (!fs::is_regular_file(path, ec)) throw IoError(path, "file does not exist");
    const std::uintmax_t size = fs::file_size(path, ec);
    if (ec) throw IoError(path, "cannot read the file size: " + ec.message());
    std::ifstream in(path, std::ios::binary);
    if (!in) throw IoError(path, "cannot open the file");
    std::string data(static_cast<std::size_t>(size), '\0');
    in.read(data.data(), static_cast<std::streamsize>(size));
    if (static_cast<std::uintmax_t>(in.gcount()) != size) throw IoError(path, "read error");
    return data;
}

}  // namespace

void WritePly(const std::string& path, const TriangleMesh& mesh) {
    const std::size_t nv = mesh.vertices.size();
    VANTAGE_CHECK_ARG(mesh.normals.empty() || mesh.normals.size() == nv,
                      "WritePly: " << mesh.normals.size() << " normals for " << nv << " vertices");
    VANTAGE_CHECK_ARG(mesh.colors.empty() || mesh.colors.size() == nv,
                      "WritePly: " << mesh.colors.size() << " colours for " << nv << " vertices");
    VANTAGE_CHECK_ARG(nv <= static_cast<std::size_t>(std::numeric_limits<int>::max()),
                      "WritePly: " << nv << " vertices");
    const bool normals = !mesh.normals.empty() && nv > 0;
    const bool colors = !mesh.colors.empty() && nv > 0;

    std::string bytes =
        "ply\n"
        "format binary_little_endian 1.0\n"
        "comment vantage TriangleMesh: world frame, metres\n"
        "element vertex " +
        std::to_string(nv) +
        "\n"
        "property float x\n"
        "property float y\n"
        "property float z\n";
    if (normals) bytes += "property float nx\nproperty float ny\nproperty float nz\n";
    if (colors) bytes += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
    bytes += "element face " + std::to_string(mesh.triangles.size()) +
             "\nproperty list uchar int vertex_indices\nend_header\n";
    bytes.reserve(bytes.size() + nv * (12 + (normals ? 12 : 0) + (colors ? 3 : 0)) +
                  mesh.triangles.size() * 13);

    for (std::size_t i = 0; i < nv; ++i) {
        // World position in double, then one rounding to float (the file's precision).
        const Eigen::Vector3f p_w = mesh.World(i).cast<float>();
        VANTAGE_CHECK_ARG(p_w.allFinite(),
                          "WritePly: vertex " << i << " is not finite in float world coordinates");
        for (int k = 0; k < 3; ++k) AppendF32Le(&bytes, p_w[k]);
        if (normals) {
            for (int k = 0; k < 3; ++k) AppendF32Le(&bytes, mesh.normals[i][k]);
        }
        if (colors) {
            for (int k = 0; k < 3; ++k) AppendU8(&bytes, mesh.colors[i][k]);
        }
    }
    for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
        const Eigen::Vector3i& tri = mesh.triangles[t];
        AppendU8(&bytes, 3);
        for (int k = 0; k < 3; ++k) {
            VANTAGE_CHECK_ARG(tri[k] >= 0 && static_cast<std::size_t>(tri[k]) < nv,
                              "WritePly: triangle " << t << " has vertex index " << tri[k]
                                                    << " outside [0, " << nv << ")");
            AppendU32Le(&bytes, static_cast<std::uint32_t>(tri[k]));
        }
    }
    WriteFileAtomic(path, bytes);
}

TriangleMesh ReadPly(const std::string& path) {
    const std::string data = ReadWholeFile(path);
    const PlyHeader header = ParseHeader(path, data);
    if (header.format == PlyFormat::kAscii) {
        AsciiBody body(path, data, header.body_offset, header.body_line);
        return ReadBody(path, header, body);
    }
    BinaryBody body(path, data, header.body_offset);
    return ReadBody(path, header, body);
}

}  // namespace vantage
