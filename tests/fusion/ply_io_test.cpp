// WritePly / ReadPly: round trips (exact near the origin, float-quantised far from it), ASCII
// and binary variants seen in the wild, every error path with its file and line, and the real
// Replica GT mesh and the synthetic scene's GT mesh.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>

#include "datasets/synthetic.h"
#include "fusion/mesh.h"
#include "tests/support/shared_datasets.h"
#include "tests/support/temp_dir.h"

namespace vantage {
namespace {

namespace fs = std::filesystem;
using testing::TempDir;
using testing::WriteFile;

/// Two triangles sharing an edge, with normals and colours.
TriangleMesh SmallMesh() {
    TriangleMesh m;
    m.vertices = {{0.f, 0.f, 0.f}, {1.f, 0.f, 0.f}, {0.f, 1.f, 0.f}, {1.25f, 1.5f, -0.125f}};
    m.normals = {{0.f, 0.f, 1.f}, {0.f, 0.f, 1.f}, {0.f, 0.6f, 0.8f}, {1.f, 0.f, 0.f}};
    m.colors = {{255, 0, 0}, {0, 255, 0}, {0, 0, 255}, {1, 2, 3}};
    m.triangles = {{0, 1, 2}, {1, 3, 2}};
    return m;
}

/// Binary little-endian builders for hand-made files.
void PutU8(std::string* s, std::uint8_t v) { s->push_back(static_cast<char>(v)); }
void PutU16(std::string* s, std::uint16_t v) {
    for (int k = 0; k < 2; ++k) s->push_back(static_cast<char>((v >> (8 * k)) & 0xff));
}
void PutU32(std::string* s, std::uint32_t v) {
    for (int k = 0; k < 4; ++k) s->push_back(static_cast<char>((v >> (8 * k)) & 0xff));
}
void PutF32(std::string* s, float f) {
    std::uint32_t b;
    std::memcpy(&b, &f, 4);
    PutU32(s, b);
}
void PutF64(std::string* s, double d) {
    std::uint64_t b;
    std::memcpy(&b, &d, 8);
    PutU32(s, static_cast<std::uint32_t>(b));
    PutU32(s, static_cast<std::uint32_t>(b >> 32));
}

/// Expects ReadPly(path) to throw IoError naming path, at `line` (0 = no line), with a message
/// containing `needle`.
void ExpectIoError(const std::string& path, int line, const std::string& needle) {
    try {
        ReadPly(path);
        ADD_FAILURE() << "no IoError for " << path;
    } catch (const IoError& e) {
        EXPECT_EQ(e.file(), path);
        EXPECT_EQ(e.line(), line) << e.what();
        EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
}

// ---------------------------------------------------------------------------------------------
// Round trips.

TEST(PlyIo, BinaryRoundTripIsExactNearTheOrigin) {
    TempDir dir;
    const TriangleMesh m = SmallMesh();
    WritePly(dir.file("m.ply"), m);
    const TriangleMesh r = ReadPly(dir.file("m.ply"));
    EXPECT_EQ(r.origin_m, Eigen::Vector3d::Zero());
    EXPECT_EQ(r.vertices, m.vertices);
    EXPECT_EQ(r.normals, m.normals);
    EXPECT_EQ(r.colors, m.colors);
    EXPECT_EQ(r.triangles, m.triangles);
    // Atomic write: nothing but the file itself is left in the folder.
    EXPECT_EQ(std::distance(fs::directory_iterator(dir.path()), fs::directory_iterator()), 1);
}

TEST(PlyIo, OptionalAttributesStayAbsent) {
    TempDir dir;
    TriangleMesh m = SmallMesh();
    m.normals.clear();
    m.colors.clear();
    WritePly(dir.file("m.ply"), m);
    const TriangleMesh r = ReadPly(dir.file("m.ply"));
    EXPECT_EQ(r.vertices, m.vertices);
    EXPECT_TRUE(r.normals.empty());
    EXPECT_TRUE(r.colors.empty());
    EXPECT_EQ(r.triangles, m.triangles);
}

TEST(PlyIo, EmptyMeshRoundTrips) {
    TempDir dir;
    WritePly(dir.file("e.ply"), TriangleMesh{});
    const TriangleMesh r = ReadPly(dir.file("e.ply"));
    EXPECT_TRUE(r.vertices.empty());
    EXPECT_TRUE(r.triangles.empty());
}

TEST(PlyIo, OverwritesAnExistingFile) {
    TempDir dir;
    WriteFile(dir.file("m.ply"), "old contents");
    WritePly(dir.file("m.ply"), SmallMesh());
    EXPECT_EQ(ReadPly(dir.file("m.ply")).vertices.size(), 4u);
}

// The file stores float WORLD coordinates (what Open3D and MeshLab expect). 10 km from the origin
// a float has a spacing of 2^-10 m ~ 0.98 mm, so positions come back rounded to within half of
// that: the honest contract is "exactly float(world)", not the float offsets of the input.
TEST(PlyIo, FarOriginComesBackAsFloatWorldCoordinates) {
    TempDir dir;
    TriangleMesh m;
    m.origin_m = {10000.0, -20.0, 3.0};
    m.vertices = {
        {0.f, 0.f, 0.f}, {0.0123f, 0.f, 0.f}, {0.f, 0.0456f, 0.001f}, {-0.5f, 0.25f, 0.f}};
    m.triangles = {{0, 1, 2}, {0, 2, 3}};
    WritePly(dir.file("far.ply"), m);
    const TriangleMesh r = ReadPly(dir.file("far.ply"));
    ASSERT_EQ(r.vertices.size(), m.vertices.size());
    const double half_ulp_at_1e4 = std::ldexp(1.0, -11);  // 0.49 mm
    for (std::size_t i = 0; i < m.vertices.size(); ++i) {
        const Eigen::Vector3d world = m.World(i);
        EXPECT_EQ(r.vertices[i], world.cast<float>()) << i;  // one rounding, from double
        EXPECT_LE((r.World(i) - world).cwiseAbs().maxCoeff(), half_ulp_at_1e4) << i;
    }
    EXPECT_EQ(r.triangles, m.triangles);
}

// ---------------------------------------------------------------------------------------------
// Variants of the format.

TEST(PlyIo, ReadsAsciiWithExtraPropertiesPolygonsAndOtherElements) {
    TempDir dir;
    const std::string path = dir.file("a.ply");
    WriteFile(path,
              "ply\n"
              "format ascii 1.0\n"
              "comment written by hand\n"
              "obj_info nothing\n"
              "element vertex 5\n"
              "property double x\n"
              "property double y\n"
              "property double z\n"
              "property float nx\n"
              "property float ny\n"
              "property float nz\n"
              "property uchar red\n"
              "property uchar green\n"
              "property uchar blue\n"
              "property uint8 alpha\n"
              "property int16 quality\n"
              "element face 3\n"
              "property list uchar int vertex_indices\n"
              "property uchar flags\n"
              "element edge 1\n"
              "property int vertex1\n"
              "property int vertex2\n"
              "end_header\n"
              "0 0 0 0 0 1 10 20 30 255 -7\n"
              "1 0 0 0 0 1 11 21 31 255 3\n"
              "1 1 0 0 0 1 12 22 32 255 0\n"
              "0 1 +0.5 0 0 1 13 23 33 0 1\n"
              "2.5e-1 -1e0 0 0 0 -1 14 24 34 1 2\n"
              "4 0 1 2 3 7\n"  // a quad: fan -> (0 1 2) (0 2 3)
              "3 4 1 0 0\n"
              "2 0 1 0\n"  // two indices: no surface, skipped
              "0 1\n");
    const TriangleMesh m = ReadPly(path);
    ASSERT_EQ(m.vertices.size(), 5u);
    EXPECT_EQ(m.vertices[3], Eigen::Vector3f(0.f, 1.f, 0.5f));
    EXPECT_EQ(m.vertices[4], Eigen::Vector3f(0.25f, -1.f, 0.f));
    ASSERT_EQ(m.normals.size(), 5u);
    EXPECT_EQ(m.normals[4], Eigen::Vector3f(0.f, 0.f, -1.f));
    ASSERT_EQ(m.colors.size(), 5u);
    EXPECT_EQ(m.colors[2], (Eigen::Matrix<std::uint8_t, 3, 1>(12, 22, 32)));
    const std::vector<Eigen::Vector3i> tris = {{0, 1, 2}, {0, 2, 3}, {4, 1, 0}};
    EXPECT_EQ(m.triangles, tris);
}

TEST(PlyIo, ReadsAsciiWithCrlfAndNoFinalNewline) {
    TempDir dir;
    const std::string path = dir.file("crlf.ply");
    WriteFile(path,
              "ply\r\nformat ascii 1.0\r\nelement vertex 3\r\nproperty float x\r\n"
              "property float y\r\nproperty float z\r\nelement face 1\r\n"
              "property list uchar uint vertex_index\r\nend_header\r\n"
              "0 0 0\r\n1 0 0\r\n0 1 0\r\n3 0 1 2");
    const TriangleMesh m = ReadPly(path);
    EXPECT_EQ(m.vertices.size(), 3u);
    EXPECT_EQ(m.triangles, std::vector<Eigen::Vector3i>{Eigen::Vector3i(0, 1, 2)});
}

TEST(PlyIo, ReadsBinaryWithDoublesOddTypesAndSkippedLists) {
    TempDir dir;
    const std::string path = dir.file("b.ply");
    std::string s =
        "ply\nformat binary_little_endian 1.0\n"
        "element vertex 3\n"
        "property double x\nproperty double y\nproperty double z\n"
        "property ushort tag\nproperty list uchar float texcoord\n"
        "property uchar red\nproperty uchar green\nproperty uchar blue\nproperty float alpha\n"
        "element material 1\nproperty list int char name\nproperty uint id\n"
        "element face 1\nproperty int32 flags\nproperty list int uint vertex_indices\n"
        "end_header\n";
    const double xyz[3][3] = {{1e3, 2.0, 3.0}, {1e3 + 1, 2.0, 3.0}, {1e3, 3.0, 3.0}};
    for (int i = 0; i < 3; ++i) {
        for (int k = 0; k < 3; ++k) PutF64(&s, xyz[i][k]);
        PutU16(&s, 65535);
        PutU8(&s, 2);
        PutF32(&s, 0.5f);
        PutF32(&s, 0.25f);
        PutU8(&s, static_cast<std::uint8_t>(100 + i));
        PutU8(&s, 0);
        PutU8(&s, 255);
        PutF32(&s, 1.f);
    }
    PutU32(&s, 3);  // material name: 3 chars
    s += "abc";
    PutU32(&s, 42);
    PutU32(&s, 0xdeadbeef);  // face flags
    PutU32(&s, 3);           // int count
    PutU32(&s, 2);
    PutU32(&s, 1);
    PutU32(&s, 0);
    WriteFile(path, s);
    const TriangleMesh m = ReadPly(path);
    ASSERT_EQ(m.vertices.size(), 3u);
    EXPECT_EQ(m.vertices[1], Eigen::Vector3f(1001.f, 2.f, 3.f));
    EXPECT_TRUE(m.normals.empty());
    ASSERT_EQ(m.colors.size(), 3u);
    EXPECT_EQ(m.colors[2], (Eigen::Matrix<std::uint8_t, 3, 1>(102, 0, 255)));
    EXPECT_EQ(m.triangles, std::vector<Eigen::Vector3i>{Eigen::Vector3i(2, 1, 0)});
}

// ---------------------------------------------------------------------------------------------
// Errors: every one is an IoError naming the file (and the line for text problems).

constexpr const char* kTriangleHeader =
    "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
    "property float y\nproperty float z\nelement face 1\n"
    "property list uchar int vertex_indices\nend_header\n";

std::string TriangleBody(std::uint32_t last_index) {
    std::string s;
    const float v[3][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
    for (const auto& p : v) {
        for (const float f : p) PutF32(&s, f);
    }
    PutU8(&s, 3);
    PutU32(&s, 0);
    PutU32(&s, 1);
    PutU32(&s, last_index);
    return s;
}

TEST(PlyIo, MissingFile) {
    TempDir dir;
    ExpectIoError(dir.file("none.ply"), 0, "does not exist");
}

TEST(PlyIo, NotAPlyFile) {
    TempDir dir;
    WriteFile(dir.file("x.ply"), "OFF\n3 1 0\n");
    ExpectIoError(dir.file("x.ply"), 1, "not a PLY file");
    WriteFile(dir.file("empty.ply"), "");
    ExpectIoError(dir.file("empty.ply"), 0, "end_header");
}

TEST(PlyIo, BadHeaders) {
    TempDir dir;
    const std::string p = dir.file("h.ply");
    WriteFile(p, "ply\nformat binary_big_endian 1.0\nelement vertex 0\nend_header\n");
    ExpectIoError(p, 2, "big_endian");
    WriteFile(p, "ply\nformat ascii 2.0\nend_header\n");
    ExpectIoError(p, 2, "version");
    WriteFile(p, "ply\nformat ascii 1.0\nelement vertex 1\nproperty float128 x\nend_header\n");
    ExpectIoError(p, 4, "unknown property type 'float128'");
    WriteFile(p, "ply\nformat ascii 1.0\nelement vertex -3\nend_header\n");
    ExpectIoError(p, 3, "bad element count");
    WriteFile(p, "ply\nformat ascii 1.0\nproperty float x\nend_header\n");
    ExpectIoError(p, 3, "before the first 'element'");
    WriteFile(p, "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n");
    ExpectIoError(p, 4, "end_header");
    WriteFile(p, "ply\nformat ascii 1.0\nelemnt vertex 1\nend_header\n");
    ExpectIoError(p, 3, "unknown header keyword 'elemnt'");
    WriteFile(p, "ply\nelement vertex 0\nend_header\n");
    ExpectIoError(p, 3, "no 'format' line");
    WriteFile(p,
              "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
              "end_header\n0 0\n");
    ExpectIoError(p, 3, "no property 'z'");
    WriteFile(p,
              "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
              "property float z\nproperty float red\nproperty float green\nproperty float blue\n"
              "end_header\n0 0 0 1 1 1\n");
    ExpectIoError(p, 7, "only uchar colours");
    WriteFile(p,
              "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\n"
              "property float z\nelement face 0\nproperty list float int vertex_indices\n"
              "end_header\n");
    ExpectIoError(p, 8, "integer type");
    WriteFile(p,
              "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\n"
              "property float z\nelement face 0\nproperty int material\nend_header\n");
    ExpectIoError(p, 7, "no list property 'vertex_indices'");
    WriteFile(p, "ply\nformat ascii 1.0\nelement face 0\nend_header\n");
    ExpectIoError(p, 0, "no 'vertex' element");
}

TEST(PlyIo, TruncatedBinaryAtEveryByte) {
    TempDir dir;
    const std::string full = std::string(kTriangleHeader) + TriangleBody(2);
    WriteFile(dir.file("ok.ply"), full);
    EXPECT_EQ(ReadPly(dir.file("ok.ply")).triangles.size(), 1u);
    const std::size_t header = std::strlen(kTriangleHeader);
    for (std::size_t n = header; n < full.size(); ++n) {
        // Built by appending: GCC 12 warns falsely (-Wrestrict) on "t" + std::string in C++20.
        std::string name = std::to_string(n);
        name += ".ply";
        const std::string p = dir.file(name);
        WriteFile(p, full.substr(0, n));
        try {
            ReadPly(p);
            ADD_FAILURE() << "no error at " << n << " bytes";
        } catch (const IoError& e) {
            EXPECT_EQ(e.file(), p);
            const std::string what = e.what();
            EXPECT_TRUE(what.find("truncated") != std::string::npos) << what;
        }
    }
}

TEST(PlyIo, AbsurdCountsFailBeforeAllocating) {
    TempDir dir;
    std::string s = kTriangleHeader;
    s.replace(s.find("vertex 3"), 8, "vertex 400000000");
    WriteFile(dir.file("big.ply"), s + TriangleBody(2));
    ExpectIoError(dir.file("big.ply"), 3, "room for at most");
}

TEST(PlyIo, IndexOutOfRange) {
    TempDir dir;
    WriteFile(dir.file("b.ply"), std::string(kTriangleHeader) + TriangleBody(3));
    ExpectIoError(dir.file("b.ply"), 0, "vertex index 3 out of range [0, 3)");
    WriteFile(dir.file("n.ply"), std::string(kTriangleHeader) + TriangleBody(0xffffffffu));
    ExpectIoError(dir.file("n.ply"), 0, "out of range");  // int -1
    WriteFile(dir.file("a.ply"),
              "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
              "property float z\nelement face 2\nproperty list uchar int vertex_indices\n"
              "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 1 7\n");
    ExpectIoError(dir.file("a.ply"), 14, "face 1 of 2: vertex index 7 out of range");
}

TEST(PlyIo, MalformedAsciiBodiesNameTheLine) {
    TempDir dir;
    const std::string head =
        "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
        "property float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n"
        "element face 0\nproperty list uchar int vertex_indices\nend_header\n";
    const std::string p = dir.file("m.ply");
    WriteFile(p, head + "0 0 0 1 2 3\n0 zero 0 1 2 3\n");
    ExpectIoError(p, 14, "vertex 1 of 2: 'zero' is not a number");
    WriteFile(p, head + "0 0 0 1 2 3\n0 0 0 1 2.5 3\n");
    ExpectIoError(p, 14, "not an integer");
    WriteFile(p, head + "0 0 0 1 2 3\n0 0 0 1 2 300\n");
    ExpectIoError(p, 14, "out of [0, 255]");
    WriteFile(p, head + "0 0 0 1 2 3\n0 0 nan 1 2 3\n");
    ExpectIoError(p, 14, "non-finite");
    WriteFile(p, head + "10.5 20.5 30.5 1 2 3\n0.25 0.5\n");
    ExpectIoError(p, 14, "vertex 1 of 2: the file ends early");
    // Too short for the declared count even at one character per value: caught at the header.
    WriteFile(p, head + "0 0 0 1 2 3\n0 0\n");
    ExpectIoError(p, 3, "room for at most 1");
    WriteFile(p, head + "0 0 0 1 2 3\n0 0 0 1 2 3\n9\n");
    ExpectIoError(p, 15, "after the last element");
}

TEST(PlyIo, NegativeListLength) {
    TempDir dir;
    WriteFile(dir.file("n.ply"),
              "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
              "property float z\nelement face 1\nproperty list char int vertex_indices\n"
              "end_header\n0 0 0\n-1\n");
    ExpectIoError(dir.file("n.ply"), 11, "negative list length");
}

TEST(PlyIo, WriteErrors) {
    TempDir dir;
    const std::string bad = dir.file("no/such/folder/m.ply");
    try {
        WritePly(bad, SmallMesh());
        ADD_FAILURE() << "no IoError";
    } catch (const IoError& e) {
        EXPECT_EQ(e.file(), bad);
    }
    TriangleMesh m = SmallMesh();
    m.normals.pop_back();
    EXPECT_THROW(WritePly(dir.file("m.ply"), m), InvalidArgument);
    m = SmallMesh();
    m.triangles.push_back({0, 1, 4});
    EXPECT_THROW(WritePly(dir.file("m.ply"), m), InvalidArgument);
    m = SmallMesh();
    m.origin_m.x() = 1e39;  // beyond float
    EXPECT_THROW(WritePly(dir.file("m.ply"), m), InvalidArgument);
    EXPECT_FALSE(fs::exists(dir.file("m.ply")));
}

// ---------------------------------------------------------------------------------------------
// Real files.

TEST(PlyIo, ReadsTheReplicaGroundTruthMesh) {
    const std::string folder = testing::SharedDatasetPath("replica_office0");
    VANTAGE_REQUIRE_DATASET_PATH(folder);
    const TriangleMesh m = ReadPly(folder + "/office0_mesh.ply");  // VCGLIB: xyz float + RGBA
    EXPECT_EQ(m.vertices.size(), 25149u);
    EXPECT_EQ(m.triangles.size(), 50000u);
    EXPECT_EQ(m.colors.size(), 25149u);
    EXPECT_TRUE(m.normals.empty());
    // An office a few metres across.
    Eigen::AlignedBox3f box;
    for (const auto& v : m.vertices) box.extend(v);
    EXPECT_GT(box.sizes().minCoeff(), 1.f);
    EXPECT_LT(box.sizes().maxCoeff(), 20.f);
    // Our writer's output reads back identically.
    TempDir dir;
    WritePly(dir.file("office0.ply"), m);
    const TriangleMesh r = ReadPly(dir.file("office0.ply"));
    EXPECT_EQ(r.vertices, m.vertices);
    EXPECT_EQ(r.colors, m.colors);
    EXPECT_EQ(r.triangles, m.triangles);
}

TEST(PlyIo, ReadsTheSyntheticGroundTruthMesh) {
    TempDir dir;
    const SyntheticScene scene = SyntheticScene::CreateDefault(1);
    scene.WriteGroundTruthMesh(dir.file("mesh_gt.ply"));
    const SynthMesh ref = scene.GroundTruthMesh();
    const TriangleMesh m = ReadPly(dir.file("mesh_gt.ply"));
    ASSERT_EQ(m.vertices.size(), ref.vertices_w.size());
    ASSERT_EQ(m.triangles.size(), ref.faces.size());
    ASSERT_EQ(m.colors.size(), ref.colors.size());
    for (std::size_t i = 0; i < m.vertices.size(); ++i) {
        ASSERT_EQ(m.vertices[i], ref.vertices_w[i].cast<float>()) << i;
        for (int k = 0; k < 3; ++k) ASSERT_EQ(m.colors[i][k], ref.colors[i][k]) << i;
    }
    for (std::size_t t = 0; t < m.triangles.size(); ++t) {
        ASSERT_EQ(m.triangles[t],
                  Eigen::Vector3i(ref.faces[t][0], ref.faces[t][1], ref.faces[t][2]));
    }
}

}  // namespace
}  // namespace vantage
