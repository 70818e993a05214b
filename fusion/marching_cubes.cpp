// Marching cubes over the TSDF's zero level, leaf by leaf.
//
// The case table is generated, not typed in: for each of the 256 sign configurations, every
// cube face contributes segments between its edge crossings (entry -> next exit walking the face
// counter-clockwise seen from outside, which separates the inside corners of an ambiguous face);
// the segments chain into loops that are fan-triangulated. Two cells sharing a face see the same
// corner signs and make the same segments there, so the mesh is watertight.
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <numeric>
#include <string>
#include <tuple>

#include "fusion/mesh.h"
#include "fusion/packed_color.h"

namespace vantage {
namespace {

using openvdb::Coord;
using FloatLeaf = openvdb::FloatGrid::TreeType::LeafNodeType;

inline int Bit(int c, int a) { return (c >> a) & 1; }

/// Edge e = axis * 4 + k, from corner kEdgeCorner[e][0] (bit `axis` clear) to [1] (set).
struct EdgeTable {
    std::array<std::array<int, 2>, 12> corners{};
    EdgeTable() {
        for (int a = 0; a < 3; ++a) {
            int k = 0;
            for (int c = 0; c < 8; ++c) {
                if (Bit(c, a)) continue;
                corners[a * 4 + k] = {c, c | (1 << a)};
                ++k;
            }
        }
    }
    int EdgeOf(int c0, int c1) const {
        for (int e = 0; e < 12; ++e) {
            if ((corners[e][0] == c0 && corners[e][1] == c1) ||
                (corners[e][0] == c1 && corners[e][1] == c0)) {
                return e;
            }
        }
        return -1;
    }
};

/// Triangles (as edge triples) for each of the 256 cases; bit c set = corner c inside (< 0).
struct CaseTable {
    EdgeTable edges;
    std::array<std::vector<std::array<int, 3>>, 256> triangles;

    CaseTable() {
        for (int cfg = 0; cfg < 256; ++cfg) Build(cfg);
    }

    void Build(int cfg) {
        const auto inside = [&](int c) { return ((cfg >> c) & 1) != 0; };
        std::map<int, int> next;  // segment: entry edge -> exit edge
        for (int a = 0; a < 3; ++a) {
            const int b = (a + 1) % 3, c = (a + 2) % 3;  // e_b x e_c = e_a
            for (int side = 0; side < 2; ++side) {
                // Face corners counter-clockwise seen from outside the cube.
                std::array<std::array<int, 2>, 4> bc = {{{0, 0}, {1, 0}, {1, 1}, {0, 1}}};
                if (side == 0) bc = {{{0, 0}, {0, 1}, {1, 1}, {1, 0}}};
                std::array<int, 4> q{};
                for (int i = 0; i < 4; ++i) {
                    q[i] = (side << a) | (bc[i][0] << b) | (bc[i][1] << c);
                }
                std::vector<std::pair<int, bool>> crossings;  // edge, is_entry
                for (int i = 0; i < 4; ++i) {
                    const int c0 = q[i], c1 = q[(i + 1) % 4];
                    if (inside(c0) == inside(c1)) continue;
                    crossings.emplace_back(edges.EdgeOf(c0, c1), inside(c1));
                }
                for (std::size_t i = 0; i < crossings.size(); ++i) {
                    if (!crossings[i].second) continue;
                    const auto& exit = crossings[(i + 1) % crossings.size()];
                    next[crossings[i].first] = exit.first;
                }
            }
        }
        while (!next.empty()) {
            std::vector<int> loop;
            int e = next.begin()->first;
            while (next.count(e)) {
                loop.push_back(e);
                const int n = next[e];
                next.erase(e);
                e = n;
            }
            for (std::size_t i = 1; i + 1 < loop.size(); ++i) {
                triangles[cfg].push_back({loop[0], loop[i], loop[i + 1]});
            }
        }
    }
};

const CaseTable& Cases() {
    static const CaseTable table;
    return table;
}

struct EdgeKey {
    int x, y, z, axis;
    bool operator<(const EdgeKey& o) const {
        return std::tie(x, y, z, axis) < std::tie(o.x, o.y, o.z, o.axis);
    }
    bool operator==(const EdgeKey& o) const {
        return x == o.x && y == o.y && z == o.z && axis == o.axis;
    }
};

struct VertexRec {
    EdgeKey key;
    Eigen::Vector3f pos;  // volume frame, m
    Eigen::Vector3f bgr;
};

struct LeafOutput {
    std::vector<VertexRec> vertices;     // sorted by edge, one per edge
    std::vector<std::uint32_t> corners;  // 3 per triangle: indices into vertices
};

/// Sorts by edge and keeps the first record of each edge.
void SortUnique(std::vector<VertexRec>* v) {
    std::sort(v->begin(), v->end(),
              [](const VertexRec& a, const VertexRec& b) { return a.key < b.key; });
    v->erase(std::unique(v->begin(), v->end(),
                         [](const VertexRec& a, const VertexRec& b) { return a.key == b.key; }),
             v->end());
}

constexpr int kN = 9;  // leaf plus one layer of its +x, +y, +z neighbours
inline int Local(int x, int y, int z) { return (x * kN + y) * kN + z; }

}  // namespace

TriangleMesh ExtractMesh(const TsdfVolume& volume) {
    const CaseTable& cases = Cases();
    const auto& tsdf = volume.tsdf();
    const auto& weight = volume.weight();
    const ColorGrid* color = volume.color();
    const float min_w = volume.options().min_weight;
    const float voxel = static_cast<float>(volume.options().voxel_size_m);

    std::vector<const FloatLeaf*> leaves;
    for (auto it = tsdf.tree().cbeginLeaf(); it; ++it) leaves.push_back(&*it);
    std::vector<LeafOutput> out(leaves.size());

    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, leaves.size()),
                      [&](const tbb::blocked_range<std::size_t>& r) {
        auto tacc = tsdf.getConstAccessor();
        auto wacc = weight.getConstAccessor();
        std::unique_ptr<ColorGrid::ConstAccessor> cacc;
        if (color) cacc = std::make_unique<ColorGrid::ConstAccessor>(color->getConstAccessor());
        std::vector<EdgeKey> triangle_keys;  // the current leaf's, 3 per triangle
        std::array<float, kN * kN * kN> val{};
        std::array<char, kN * kN * kN> ok{};
        for (std::size_t li = r.begin(); li < r.end(); ++li) {
            const FloatLeaf& leaf = *leaves[li];
            const Coord o = leaf.origin();
            const FloatLeaf* wleaf = wacc.probeConstLeaf(o);
            if (!wleaf) continue;
            bool any_neg = false, any_pos = false;
            for (int x = 0; x < kN; ++x) {
                for (int y = 0; y < kN; ++y) {
                    for (int z = 0; z < kN; ++z) {
                        float t, w;
                        if (x < 8 && y < 8 && z < 8) {
                            const openvdb::Index n = (x << 6) | (y << 3) | z;
                            t = leaf.getValue(n);
                            w = wleaf->getValue(n);
                        } else {
                            const Coord c = o.offsetBy(x, y, z);
                            t = tacc.getValue(c);
                            w = wacc.getValue(c);
                        }
                        const int i = Local(x, y, z);
                        val[i] = t;
                        ok[i] = w > min_w;
                        if (ok[i]) {
                            any_neg |= t < 0.f;
                            any_pos |= t >= 0.f;
                        }
                    }
                }
            }
            if (!any_neg || !any_pos) continue;
            LeafOutput& lo = out[li];
            triangle_keys.clear();
            for (int x = 0; x < 8; ++x) {
                for (int y = 0; y < 8; ++y) {
                    for (int z = 0; z < 8; ++z) {
                        int cfg = 0;
                        bool valid = true;
                        std::array<float, 8> cv{};
                        for (int c = 0; c < 8 && valid; ++c) {
                            const int i = Local(x + Bit(c, 0), y + Bit(c, 1), z + Bit(c, 2));
                            valid = ok[i] != 0;
                            cv[c] = val[i];
                            if (val[i] < 0.f) cfg |= 1 << c;
                        }
                        if (!valid || cfg == 0 || cfg == 255) continue;
                        std::array<EdgeKey, 12> keys{};
                        std::array<bool, 12> made{};
                        for (const auto& tri : cases.triangles[cfg]) {
                            for (int e : tri) {
                                if (!made[e]) {
                                    made[e] = true;
                                    const int c0 = cases.edges.corners[e][0];
                                    const int c1 = cases.edges.corners[e][1];
                                    const int axis = e / 4;
                                    const Coord g0 = o.offsetBy(x + Bit(c0, 0), y + Bit(c0, 1),
                                                                z + Bit(c0, 2));
                                    keys[e] = {g0.x(), g0.y(), g0.z(), axis};
                                    const float s = cv[c0] / (cv[c0] - cv[c1]);  // in (0, 1]
                                    Eigen::Vector3f p(g0.x(), g0.y(), g0.z());
                                    p[axis] += s;
                                    VertexRec vr{keys[e], p * voxel, Eigen::Vector3f::Zero()};
                                    if (cacc) {
                                        const Coord g1 = g0.offsetBy(axis == 0, axis == 1,
                                                                     axis == 2);
                                        const Eigen::Vector3f a = DecodeColor(cacc->getValue(g0));
                                        const Eigen::Vector3f b = DecodeColor(cacc->getValue(g1));
                                        vr.bgr = a + (b - a) * s;
                                    }
                                    lo.vertices.push_back(vr);
                                }
                                triangle_keys.push_back(keys[e]);
                            }
                        }
                    }
                }
            }
            // Up to four cells of the leaf made each vertex: keep one (they are equal, the
            // edge's lower corner and both values being the same), so that the merge below
            // holds ~1/3 of the records, and name the triangles' corners by 4-byte indices
            // into them instead of 16-byte keys (the two were the peak of meshing).
            SortUnique(&lo.vertices);
            lo.vertices.shrink_to_fit();
            lo.corners.resize(triangle_keys.size());
            for (std::size_t i = 0; i < triangle_keys.size(); ++i) {
                lo.corners[i] = static_cast<std::uint32_t>(
                    std::lower_bound(
                        lo.vertices.begin(), lo.vertices.end(), triangle_keys[i],
                        [](const VertexRec& a, const EdgeKey& b) { return a.key < b; }) -
                    lo.vertices.begin());
            }
        }
    });

    // Merge: one vertex per cell edge, ordered by edge (deterministic). The leaves' records are
    // concatenated (each leaf's released as it is moved), ranked by edge through an index
    // permutation, and every record gets the number of its edge.
    std::vector<VertexRec> verts;
    std::vector<std::size_t> first_of_leaf(out.size() + 1, 0);
    std::size_t ncorners = 0;
    for (std::size_t li = 0; li < out.size(); ++li) {
        first_of_leaf[li + 1] = first_of_leaf[li] + out[li].vertices.size();
        ncorners += out[li].corners.size();
    }
    if (first_of_leaf.back() >= std::numeric_limits<std::uint32_t>::max()) {
        throw ResourceLimit("marching cubes: " + std::to_string(first_of_leaf.back()) +
                            " vertex records, more than 32-bit indices address");
    }
    verts.reserve(first_of_leaf.back());
    for (auto& lo : out) {
        verts.insert(verts.end(), lo.vertices.begin(), lo.vertices.end());
        std::vector<VertexRec>().swap(lo.vertices);
    }
    std::vector<std::uint32_t> order(verts.size());
    std::iota(order.begin(), order.end(), 0u);
    std::sort(order.begin(), order.end(),
              [&](std::uint32_t a, std::uint32_t b) { return verts[a].key < verts[b].key; });
    std::vector<std::uint32_t> vertex_of(verts.size());  // record -> mesh vertex
    std::vector<std::uint32_t> record_of;                // mesh vertex -> a record of its edge
    record_of.reserve(verts.size());
    for (std::size_t k = 0; k < order.size(); ++k) {
        if (k == 0 || !(verts[order[k]].key == verts[order[k - 1]].key)) {
            record_of.push_back(order[k]);
        }
        vertex_of[order[k]] = static_cast<std::uint32_t>(record_of.size() - 1);
    }
    std::vector<std::uint32_t>().swap(order);

    TriangleMesh mesh;
    mesh.origin_m = volume.origin_m();
    mesh.vertices.resize(record_of.size());
    if (color) mesh.colors.resize(record_of.size());
    for (std::size_t i = 0; i < record_of.size(); ++i) {
        const VertexRec& v = verts[record_of[i]];
        mesh.vertices[i] = v.pos;
        if (color) {
            const Eigen::Vector3f& c = v.bgr;
            const auto q = [](float v) {
                return static_cast<std::uint8_t>(std::clamp(std::lround(v), 0L, 255L));
            };
            mesh.colors[i] = {q(c.z()), q(c.y()), q(c.x())};  // BGR -> RGB
        }
    }
    std::vector<VertexRec>().swap(verts);
    std::vector<std::uint32_t>().swap(record_of);
    mesh.triangles.reserve(ncorners / 3);
    for (std::size_t li = 0; li < out.size(); ++li) {
        std::vector<std::uint32_t>& corners = out[li].corners;
        const auto index_of = [&](std::size_t i) {
            return static_cast<int>(vertex_of[first_of_leaf[li] + corners[i]]);
        };
        for (std::size_t i = 0; i + 2 < corners.size(); i += 3) {
            const Eigen::Vector3i t(index_of(i), index_of(i + 1), index_of(i + 2));
            // A vertex exactly on a corner can make two edges coincide: drop degenerate ones.
            const Eigen::Vector3f& a = mesh.vertices[t[0]];
            const Eigen::Vector3f n = (mesh.vertices[t[1]] - a).cross(mesh.vertices[t[2]] - a);
            if (n.squaredNorm() == 0.f) continue;
            mesh.triangles.push_back(t);
        }
        std::vector<std::uint32_t>().swap(corners);
    }
    // Area-weighted vertex normals, pointing to +SDF (the triangle winding's side).
    mesh.normals.assign(mesh.vertices.size(), Eigen::Vector3f::Zero());
    for (const auto& t : mesh.triangles) {
        const Eigen::Vector3f& a = mesh.vertices[t[0]];
        const Eigen::Vector3f n = (mesh.vertices[t[1]] - a).cross(mesh.vertices[t[2]] - a);
        for (int k = 0; k < 3; ++k) mesh.normals[t[k]] += n;
    }
    for (auto& n : mesh.normals) {
        const float len = n.norm();
        n = len > 0.f ? Eigen::Vector3f(n / len) : Eigen::Vector3f::Zero();
    }
    return mesh;
}

}  // namespace vantage
