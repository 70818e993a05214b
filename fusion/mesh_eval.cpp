#include "fusion/mesh_eval.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>
#include <utility>

#include <Eigen/Geometry>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

#include "datasets/error.h"

namespace vantage {
namespace {

using Eigen::Vector3d;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// A triangle whose height is below this fraction of its longest edge is measured by its edges:
/// its plane normal would be too ill-conditioned (direction error ~1e-16 / ratio rad).
constexpr double kSliverRatio = 1e-8;

/// Unit normal of (a, b, c), or 0 for a sliver (see kSliverRatio).
Vector3d UnitNormalOrZero(const Vector3d& a, const Vector3d& b, const Vector3d& c) {
    const Vector3d n = (b - a).cross(c - a);
    const double n_norm = n.norm();  // 2 x area = height x longest edge
    const double longest2 =
        std::max({(b - a).squaredNorm(), (c - b).squaredNorm(), (a - c).squaredNorm()});
    if (!(n_norm > kSliverRatio * longest2)) return Vector3d::Zero();
    return n / n_norm;
}

/// Squared distance from p to segment [a, b] (a point if a == b).
double SegmentSquaredDistance(const Vector3d& p, const Vector3d& a, const Vector3d& b) {
    const Vector3d e = b - a;
    const Vector3d ap = p - a;
    const double ee = e.squaredNorm();
    double t = ee > 0 ? ap.dot(e) / ee : 0.0;
    t = std::clamp(t, 0.0, 1.0);
    return (ap - t * e).squaredNorm();
}

/// Squared distance from p to triangle (a, b, c) with unit normal n (0 for a sliver). The
/// closest point is p's projection onto the plane when that lies inside the triangle (the three
/// edge tests below are signed areas of the projection); otherwise it lies on an edge whose test
/// failed (the outward normal cone argument: a closest boundary point on edge k, or on a corner
/// of edge k, has p beyond edge k), so only those edges are measured.
double TriangleSquaredDistance(
    const Vector3d& p, const Vector3d& a, const Vector3d& b, const Vector3d& c, const Vector3d& n) {
    if (n.x() == 0 && n.y() == 0 && n.z() == 0) {
        return std::min({SegmentSquaredDistance(p, a, b), SegmentSquaredDistance(p, b, c),
                         SegmentSquaredDistance(p, c, a)});
    }
    const bool out_ab = (b - a).cross(p - a).dot(n) < 0;
    const bool out_bc = (c - b).cross(p - b).dot(n) < 0;
    const bool out_ca = (a - c).cross(p - c).dot(n) < 0;
    if (!out_ab && !out_bc && !out_ca) {
        const double h = (p - a).dot(n);
        return h * h;
    }
    double best = std::numeric_limits<double>::infinity();
    if (out_ab) best = std::min(best, SegmentSquaredDistance(p, a, b));
    if (out_bc) best = std::min(best, SegmentSquaredDistance(p, b, c));
    if (out_ca) best = std::min(best, SegmentSquaredDistance(p, c, a));
    return best;
}

/// Squared distance from p to an axis-aligned box (0 inside).
double BoxSquaredDistance(const Vector3d& p, const double lo[3], const double hi[3]) {
    double d2 = 0;
    for (int k = 0; k < 3; ++k) {
        const double e = std::max({lo[k] - p[k], 0.0, p[k] - hi[k]});
        d2 += e * e;
    }
    return d2;
}

/// Checks indices and corner finiteness of every triangle. `what` names the mesh.
void CheckTriangles(const TriangleMesh& mesh, const char* what) {
    const std::size_t nv = mesh.vertices.size();
    for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
        for (int k = 0; k < 3; ++k) {
            const int i = mesh.triangles[t][k];
            VANTAGE_CHECK_ARG(i >= 0 && static_cast<std::size_t>(i) < nv,
                              what << " triangle " << t << " has vertex index " << i
                                   << " outside [0, " << nv << ")");
        }
    }
    VANTAGE_CHECK_ARG(mesh.origin_m.allFinite(), what << " origin_m is not finite");
}

void CheckVertices(const TriangleMesh& mesh, const char* what) {
    VANTAGE_CHECK_ARG(mesh.origin_m.allFinite(), what << " origin_m is not finite");
    for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
        VANTAGE_CHECK_ARG(mesh.vertices[i].allFinite(),
                          what << " vertex " << i << " is not finite");
    }
}

/// Index of the lower quantile num/den of n >= 1 sorted values: ceil(n num / den) - 1, in
/// integers so that e.g. the 0.9 quantile of 10 values is exactly the 9th.
std::size_t LowerQuantileIndex(std::size_t n, std::size_t num, std::size_t den) {
    return (n * num + den - 1) / den - 1;
}

/// Lower quantile of values (reordered in place); NaN when empty.
double LowerQuantile(std::vector<double>* values, std::size_t num, std::size_t den) {
    if (values->empty()) return kNaN;
    const auto nth =
        values->begin() + static_cast<std::ptrdiff_t>(LowerQuantileIndex(values->size(), num, den));
    std::nth_element(values->begin(), nth, values->end());
    return *nth;
}

/// A completeness sample: distance to the mesh and the GT area it stands for.
struct WeightedDistance {
    float distance_m;
    float weight_m2;
};

/// Lower weighted quantile: the smallest distance d whose cumulative weight (in distance order)
/// reaches fraction q of the total. Weighted quickselect (expected O(n)): each round partitions
/// around a pivot with nth_element and keeps the side where the cumulative weight crosses. Any
/// order consistent with the distances gives the same value, so the answer is unique even with
/// ties. Reorders samples; NaN when empty.
double WeightedLowerQuantile(std::vector<WeightedDistance>* samples, double q) {
    if (samples->empty()) return kNaN;
    double total = 0;
    for (const WeightedDistance& s : *samples) total += s.weight_m2;
    const double target = q * total;
    auto by_distance = [](const WeightedDistance& a, const WeightedDistance& b) {
        return a.distance_m < b.distance_m;
    };
    auto lo = samples->begin(), hi = samples->end();
    double below = 0;  // weight of the samples before lo (all nearer than those in [lo, hi))
    while (hi - lo > 1) {
        const auto mid = lo + (hi - lo) / 2;
        std::nth_element(lo, mid, hi, by_distance);
        double left = 0;
        for (auto it = lo; it != mid; ++it) left += it->weight_m2;
        if (below + left >= target) {
            hi = mid;  // crosses inside [lo, mid)
        } else if (below + left + mid->weight_m2 >= target) {
            return mid->distance_m;
        } else {
            below += left + mid->weight_m2;
            lo = mid + 1;
        }
    }
    // One sample left, or an empty range whose successor *lo (the previous pivot, the nearest of
    // the rest) is the answer; past the end only if rounding kept the sums below target.
    if (lo == samples->end()) {
        return std::max_element(samples->begin(), samples->end(), by_distance)->distance_m;
    }
    return lo->distance_m;
}

/// Per-GT-triangle sums of the completeness loop, reduced serially in triangle order so that the
/// totals do not depend on how TBB split the loop.
struct TriangleTally {
    std::uint32_t evaluated = 0;  // samples inside the crop
    std::uint32_t within = 0;     // of those, closer than threshold_m
    std::uint32_t beyond = 0;     // of those, >= max_distance_m
    double distance_sum_m = 0;    // sum of their distances
    double weight_m2 = 0;         // area of one sample: triangle area / k^2
};

}  // namespace

double PointTriangleDistance(const Vector3d& p,
                             const Vector3d& a,
                             const Vector3d& b,
                             const Vector3d& c) {
    return std::sqrt(TriangleSquaredDistance(p, a, b, c, UnitNormalOrZero(a, b, c)));
}

MeshDistanceQuery::MeshDistanceQuery(const TriangleMesh& mesh) {
    CheckTriangles(mesh, "MeshDistanceQuery: mesh");
    const std::size_t n = mesh.triangles.size();
    VANTAGE_CHECK_ARG(n < std::numeric_limits<std::uint32_t>::max() / 2,
                      "MeshDistanceQuery: " << n << " triangles");
    for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
        VANTAGE_CHECK_ARG(mesh.vertices[i].allFinite(),
                          "MeshDistanceQuery: vertex " << i << " is not finite");
    }
    std::vector<Triangle> tris(n);
    std::vector<Vector3d> centroids(n);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 4096),
                      [&](const tbb::blocked_range<std::size_t>& range) {
                          for (std::size_t t = range.begin(); t != range.end(); ++t) {
                              const Eigen::Vector3i& f = mesh.triangles[t];
                              Triangle& tri = tris[t];
                              tri.a = mesh.World(static_cast<std::size_t>(f[0]));
                              tri.b = mesh.World(static_cast<std::size_t>(f[1]));
                              tri.c = mesh.World(static_cast<std::size_t>(f[2]));
                              tri.n = UnitNormalOrZero(tri.a, tri.b, tri.c);
                              centroids[t] = (tri.a + tri.b + tri.c) / 3.0;
                          }
                      });
    if (n == 0) return;
    std::vector<std::uint32_t> order(n);
    std::iota(order.begin(), order.end(), 0u);
    const auto count = static_cast<std::uint32_t>(n);
    nodes_.resize(SubtreeNodes(count));
    Build(&order, 0, count, 0, tris, centroids);
    triangles_.resize(n);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 4096),
                      [&](const tbb::blocked_range<std::size_t>& range) {
                          for (std::size_t i = range.begin(); i != range.end(); ++i) {
                              triangles_[i] = tris[order[i]];
                          }
                      });
}

std::uint32_t MeshDistanceQuery::SubtreeNodes(std::uint32_t n) {
    return n <= kLeafSize ? 1 : 1 + SubtreeNodes(n / 2) + SubtreeNodes(n - n / 2);
}

void MeshDistanceQuery::Build(std::vector<std::uint32_t>* order,
                              std::uint32_t begin,
                              std::uint32_t end,
                              std::uint32_t index,
                              const std::vector<Triangle>& tris,
                              const std::vector<Vector3d>& centroids) {
    // Measured on Replica office0 (50k and 800k triangles): a binned SAH build answered only
    // ~10% faster, float or two-children-per-node boxes were slower (the traversal is bound by
    // branches, not memory), and leaves of 2-16 triangles performed alike.
    Node& node = nodes_[index];
    Eigen::AlignedBox3d box, centroid_box;
    for (std::uint32_t i = begin; i < end; ++i) {
        const Triangle& t = tris[(*order)[i]];
        box.extend(t.a).extend(t.b).extend(t.c);
        centroid_box.extend(centroids[(*order)[i]]);
    }
    for (int k = 0; k < 3; ++k) {
        node.lo[k] = box.min()[k];
        node.hi[k] = box.max()[k];
    }
    if (end - begin <= kLeafSize) {
        node.index = begin;
        node.count = end - begin;
        return;
    }
    // Median split on the longest axis of the centroids: balanced (depth <= log2(n)), so a
    // fixed traversal stack suffices, and the tree's shape depends on n alone, so every node's
    // index is known before its subtree is built (left child = index + 1, right child after the
    // left subtree): large subtrees are built in parallel with the same result. Ties break by
    // triangle index: the tree is a function of the mesh alone.
    int axis = 0;
    centroid_box.sizes().maxCoeff(&axis);
    const std::uint32_t mid = begin + (end - begin) / 2;
    std::nth_element(order->begin() + begin, order->begin() + mid, order->begin() + end,
                     [&](std::uint32_t l, std::uint32_t r) {
                         const double cl = centroids[l][axis], cr = centroids[r][axis];
                         return cl < cr || (cl == cr && l < r);
                     });
    const std::uint32_t left = index + 1, right = left + SubtreeNodes(mid - begin);
    node.index = right;
    node.count = 0;
    auto build_left = [&] { Build(order, begin, mid, left, tris, centroids); };
    auto build_right = [&] { Build(order, mid, end, right, tris, centroids); };
    if (end - begin > 16384) {
        tbb::parallel_invoke(build_left, build_right);
    } else {
        build_left();
        build_right();
    }
}

double MeshDistanceQuery::Distance(const Vector3d& p_w, double max_distance_m) const {
    std::uint32_t seed = kNoSeed;
    return Distance(p_w, max_distance_m, &seed);
}

double MeshDistanceQuery::Distance(const Vector3d& p_w,
                                   double max_distance_m,
                                   std::uint32_t* seed) const {
    double best2 = max_distance_m * max_distance_m;
    if (nodes_.empty()) return max_distance_m;
    // The seed's exact distance is an upper bound on the answer: the search then prunes every
    // box beyond it from the start. The answer itself is still the minimum over all triangles.
    std::uint32_t best_index = kNoSeed;
    if (*seed < triangles_.size()) {
        const Triangle& t = triangles_[*seed];
        const double d2 = TriangleSquaredDistance(p_w, t.a, t.b, t.c, t.n);
        if (d2 < best2) {
            best2 = d2;
            best_index = *seed;
        }
    }
    struct Entry {
        std::uint32_t node;
        double d2;
    };
    // Depth <= log2(#triangles) + 1 < 33 and each level leaves at most one entry behind.
    Entry stack[64];
    int top = 0;
    stack[top++] = {0, BoxSquaredDistance(p_w, nodes_[0].lo, nodes_[0].hi)};
    while (top > 0) {
        const Entry e = stack[--top];
        if (e.d2 >= best2) continue;  // found something closer since it was pushed
        const Node& node = nodes_[e.node];
        if (node.count > 0) {
            for (std::uint32_t i = node.index; i < node.index + node.count; ++i) {
                const Triangle& t = triangles_[i];
                const double h = (p_w - t.a).dot(t.n);  // plane distance: a cheap lower bound
                if (h * h >= best2) continue;
                const double d2 = TriangleSquaredDistance(p_w, t.a, t.b, t.c, t.n);
                if (d2 < best2) {
                    best2 = d2;
                    best_index = i;
                }
            }
            continue;
        }
        const std::uint32_t l = e.node + 1, r = node.index;
        const double dl = BoxSquaredDistance(p_w, nodes_[l].lo, nodes_[l].hi);
        const double dr = BoxSquaredDistance(p_w, nodes_[r].lo, nodes_[r].hi);
        // Push the farther child first so that the nearer one is searched first.
        const Entry near = dl <= dr ? Entry{l, dl} : Entry{r, dr};
        const Entry far = dl <= dr ? Entry{r, dr} : Entry{l, dl};
        if (far.d2 < best2) stack[top++] = far;
        if (near.d2 < best2) stack[top++] = near;
    }
    if (best_index != kNoSeed) *seed = best_index;
    return std::min(std::sqrt(best2), max_distance_m);
}

void MeshEvalOptions::Validate() const {
    VANTAGE_CHECK_ARG(std::isfinite(threshold_m) && threshold_m > 0,
                      "MeshEvalOptions::threshold_m = " << threshold_m);
    VANTAGE_CHECK_ARG(std::isfinite(sample_spacing_m) && sample_spacing_m > 0,
                      "MeshEvalOptions::sample_spacing_m = " << sample_spacing_m);
    VANTAGE_CHECK_ARG(std::isfinite(max_distance_m) && max_distance_m >= threshold_m,
                      "MeshEvalOptions::max_distance_m = " << max_distance_m
                                                           << ", threshold_m = " << threshold_m);
    VANTAGE_CHECK_ARG(std::isfinite(crop_margin_m) && crop_margin_m >= 0,
                      "MeshEvalOptions::crop_margin_m = " << crop_margin_m);
    VANTAGE_CHECK_ARG(
        max_gt_samples > 0 && max_gt_samples <= std::numeric_limits<std::uint32_t>::max(),
        "MeshEvalOptions::max_gt_samples = " << max_gt_samples);
}

MeshEvalResult EvaluateMesh(const TriangleMesh& mesh,
                            const TriangleMesh& gt,
                            const MeshEvalOptions& options) {
    const auto start = std::chrono::steady_clock::now();
    options.Validate();
    CheckVertices(mesh, "EvaluateMesh: mesh");
    CheckTriangles(gt, "EvaluateMesh: gt");
    const double tau = options.threshold_m;
    const double radius = options.max_distance_m;

    // GT sampling plan: k^2 congruent sub-triangles per GT triangle (see the header), planned
    // serially so that every sample has a fixed slot.
    const std::size_t ngt = gt.triangles.size();
    std::vector<std::uint32_t> subdivisions(ngt, 0);
    std::vector<std::size_t> first_sample(ngt + 1, 0);
    double planned = 0;
    for (std::size_t t = 0; t < ngt; ++t) {
        const Eigen::Vector3i& f = gt.triangles[t];
        const Vector3d a = gt.World(static_cast<std::size_t>(f[0]));
        const Vector3d b = gt.World(static_cast<std::size_t>(f[1]));
        const Vector3d c = gt.World(static_cast<std::size_t>(f[2]));
        VANTAGE_CHECK_ARG(a.allFinite() && b.allFinite() && c.allFinite(),
                          "EvaluateMesh: gt triangle " << t << " has a non-finite corner");
        const double area = 0.5 * (b - a).cross(c - a).norm();
        std::uint32_t k = 0;
        if (area > 0) {
            const double longest = std::sqrt(
                std::max({(b - a).squaredNorm(), (c - b).squaredNorm(), (a - c).squaredNorm()}));
            // At most s^2 of area per sample (about one per s^2, like a square grid of pitch s)
            // and sub-triangle edges <= 2 s, so that slivers are sampled along their length too.
            const double s = options.sample_spacing_m;
            const double kd =
                std::max({1.0, std::ceil(std::sqrt(area) / s), std::ceil(longest / (2 * s))});
            planned += kd * kd;
            VANTAGE_CHECK_ARG(planned <= static_cast<double>(options.max_gt_samples),
                              "EvaluateMesh: sample_spacing_m = "
                                  << options.sample_spacing_m << " needs more than "
                                  << options.max_gt_samples
                                  << " GT samples (MeshEvalOptions::max_gt_samples)");
            k = static_cast<std::uint32_t>(kd);
        }
        subdivisions[t] = k;
        first_sample[t + 1] = first_sample[t] + static_cast<std::size_t>(k) * k;
    }
    VANTAGE_CHECK_ARG(first_sample[ngt] > 0, "EvaluateMesh: gt has no triangle of positive area");

    const MeshDistanceQuery gt_query(gt);
    const MeshDistanceQuery mesh_query(mesh);

    MeshEvalResult result;

    // Accuracy: each vertex against the GT surface. One slot per vertex: deterministic.
    const std::size_t nv = mesh.vertices.size();
    // Vertices are queried in index order, each seeded with its predecessor's nearest triangle
    // (marching cubes emits vertices leaf by leaf: neighbours in the array are mostly neighbours
    // in space). The seed chain restarts at fixed blocks, so that results do not depend on how
    // TBB splits the loop.
    constexpr std::size_t kVertexBlock = 64;
    std::vector<double> accuracy(nv);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, (nv + kVertexBlock - 1) / kVertexBlock, 4),
                      [&](const tbb::blocked_range<std::size_t>& blocks) {
                          for (std::size_t b = blocks.begin(); b != blocks.end(); ++b) {
                              std::uint32_t seed = MeshDistanceQuery::kNoSeed;
                              const std::size_t end = std::min(nv, (b + 1) * kVertexBlock);
                              for (std::size_t i = b * kVertexBlock; i < end; ++i) {
                                  accuracy[i] = gt_query.Distance(mesh.World(i), radius, &seed);
                              }
                          }
                      });
    result.vertices_evaluated = nv;
    double accuracy_sum = 0;
    std::size_t vertices_within = 0;
    for (const double d : accuracy) {  // serial, in vertex order
        accuracy_sum += d;
        vertices_within += d < tau;
        result.vertices_beyond_max += d >= radius;
    }
    result.accuracy_mean_m = nv > 0 ? accuracy_sum / static_cast<double>(nv) : kNaN;
    result.precision =
        nv > 0 ? static_cast<double>(vertices_within) / static_cast<double>(nv) : kNaN;
    result.accuracy_median_m = LowerQuantile(&accuracy, 1, 2);
    result.accuracy_p90_m = LowerQuantile(&accuracy, 9, 10);

    // Completeness: the crop box is the AABB of the mesh vertices, dilated.
    Eigen::AlignedBox3d crop;  // empty
    if (options.crop_to_mesh) {
        for (std::size_t i = 0; i < nv; ++i) crop.extend(mesh.World(i));
        if (!crop.isEmpty()) {
            crop.min().array() -= options.crop_margin_m;
            crop.max().array() += options.crop_margin_m;
        }
    }
    std::vector<WeightedDistance> samples(first_sample[ngt]);
    std::vector<TriangleTally> tallies(ngt);
    tbb::parallel_for(
        tbb::blocked_range<std::size_t>(0, ngt, 16),
        [&](const tbb::blocked_range<std::size_t>& range) {
            for (std::size_t t = range.begin(); t != range.end(); ++t) {
                const std::uint32_t k = subdivisions[t];
                if (k == 0) continue;
                const Eigen::Vector3i& f = gt.triangles[t];
                const Vector3d a = gt.World(static_cast<std::size_t>(f[0]));
                const Vector3d ab = gt.World(static_cast<std::size_t>(f[1])) - a;
                const Vector3d ac = gt.World(static_cast<std::size_t>(f[2])) - a;
                const double weight = 0.5 * ab.cross(ac).norm() / (double(k) * double(k));
                const double inv = 1.0 / (3.0 * k);
                TriangleTally tally;
                tally.weight_m2 = weight;
                std::uint32_t seed = MeshDistanceQuery::kNoSeed;  // a walk per triangle
                WeightedDistance* out = samples.data() + first_sample[t];
                // Lattice points a + (i/k) ab + (j/k) ac; the upward sub-triangle at (i, j)
                // has its centroid at ((3i+1)/3k, (3j+1)/3k), the downward one (i+j <= k-2)
                // at ((3i+2)/3k, (3j+2)/3k): k(k+1)/2 + k(k-1)/2 = k^2 centroids.
                auto sample = [&](double u, double v) {
                    const Vector3d q = a + u * ab + v * ac;
                    if (options.crop_to_mesh && !crop.contains(q)) {
                        *out++ = {-1.f, 0.f};  // outside the crop: marked, not counted
                        return;
                    }
                    const double d = mesh_query.Distance(q, radius, &seed);
                    *out++ = {static_cast<float>(d), static_cast<float>(weight)};
                    ++tally.evaluated;
                    tally.within += d < tau;
                    tally.beyond += d >= radius;
                    tally.distance_sum_m += d;
                };
                // Row i alternates up(0), down(0), up(1), ..., up(k-1-i): 2(k-i)-1 centroids,
                // each next to the one before. Odd rows run backwards (a serpentine), so the
                // walk never jumps.
                for (std::uint32_t i = 0; i < k; ++i) {
                    const std::uint32_t m = 2 * (k - i) - 1;
                    for (std::uint32_t e = 0; e < m; ++e) {
                        const std::uint32_t item = i % 2 == 0 ? e : m - 1 - e;
                        const std::uint32_t j = item / 2;
                        if (item % 2 == 0) {
                            sample((3.0 * i + 1) * inv, (3.0 * j + 1) * inv);  // up
                        } else {
                            sample((3.0 * i + 2) * inv, (3.0 * j + 2) * inv);  // down
                        }
                    }
                }
                tallies[t] = tally;
            }
        });

    double area = 0, area_within = 0, weighted_distance = 0;
    for (std::size_t t = 0; t < ngt; ++t) {  // serial, in triangle order
        const TriangleTally& tally = tallies[t];
        if (tally.evaluated == 0) continue;
        const double w = tally.weight_m2;
        result.gt_samples += tally.evaluated;
        result.gt_samples_beyond_max += tally.beyond;
        area += w * tally.evaluated;
        area_within += w * tally.within;
        weighted_distance += w * tally.distance_sum_m;
    }
    result.gt_area_m2 = area;
    result.completeness = result.gt_samples > 0 ? area_within / area : kNaN;
    result.completeness_mean_m = result.gt_samples > 0 ? weighted_distance / area : kNaN;

    // Area-weighted lower median of the evaluated samples.
    samples.erase(std::remove_if(samples.begin(), samples.end(),
                                 [](const WeightedDistance& s) { return s.distance_m < 0.f; }),
                  samples.end());
    result.completeness_median_m = WeightedLowerQuantile(&samples, 0.5);

    const double p = result.precision, r = result.completeness;
    result.f_score = (p == 0 || r == 0) ? 0.0 : 2 * p * r / (p + r);
    result.seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return result;
}

}  // namespace vantage
