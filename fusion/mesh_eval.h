#pragma once
/// @file
/// Mesh quality against a ground-truth (GT) surface, in the Middlebury MVS / Tanks and Temples /
/// NICE-SLAM tradition: accuracy (reconstruction -> GT), completeness (GT -> reconstruction),
/// precision, recall and F-score at a distance threshold. Every distance is an exact
/// point-to-triangle distance in double precision, found with an AABB tree.

#include <cstddef>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "fusion/mesh.h"

namespace vantage {

/// Distance from p to the closest point of triangle (a, b, c), all in one frame (any unit):
/// the distance to the triangle's plane when p projects inside it, else the distance to the
/// nearest edge that p lies outside of. For well-shaped triangles this is exact up to double
/// rounding (relative error ~1e-15). Slivers lose accuracy with the condition of their normal:
/// the error stays below ~1e-8 x (longest edge + distance); a triangle whose height is below
/// 1e-8 x its longest edge (collinear or coincident corners included) is measured by its edges,
/// which is off by at most that height. Pure function, thread-safe.
double PointTriangleDistance(const Eigen::Vector3d& p,
                             const Eigen::Vector3d& a,
                             const Eigen::Vector3d& b,
                             const Eigen::Vector3d& c);

/// Distances from world points to the surface of a triangle mesh (its triangles, not its
/// vertices), as computed by PointTriangleDistance. An AABB tree (median split on the longest
/// centroid axis, <= 4 triangles per leaf) is built once in O(n log n), large subtrees in
/// parallel with TBB (the tree does not depend on the thread count). A query descends nearest
/// child first and prunes every box (and every triangle plane) farther than the best distance so
/// far, so its answer is the exact minimum over all triangles. Triangles are stored in world
/// coordinates in double (96 bytes each), so meshes far from the world origin lose nothing.
/// Immutable after construction: Distance() is thread-safe.
class MeshDistanceQuery {
  public:
    /// @throws vantage::InvalidArgument if a triangle has a vertex index outside the vertex
    ///         array, or a vertex or origin_m is not finite.
    explicit MeshDistanceQuery(const TriangleMesh& mesh);

    /// min(distance from p_w to the surface, max_distance_m), m, world frame. Returns
    /// max_distance_m when nothing lies closer (in particular for a mesh without triangles), so
    /// that value is a lower bound. A smaller max_distance_m prunes more and is faster.
    double Distance(const Eigen::Vector3d& p_w, double max_distance_m) const;

    /// No seed: start of a walk.
    static constexpr std::uint32_t kNoSeed = 0xffffffffu;
    /// Distance() for a walk of nearby points: *seed names a triangle (in the tree's own order)
    /// likely to be near p_w, namely the one this call stored for the previous point, or kNoSeed.
    /// Its exact distance bounds the search from the start (~25% faster on dense samples). On
    /// return *seed holds the nearest triangle (unchanged if none lies within max_distance_m).
    /// The answer is the same exact minimum; only the order of the search depends on the seed.
    /// Each walk needs its own seed variable.
    double Distance(const Eigen::Vector3d& p_w, double max_distance_m, std::uint32_t* seed) const;

    std::size_t num_triangles() const { return triangles_.size(); }

  private:
    struct Node {
        double lo[3], hi[3];  // bounding box of the node's triangles, world, m
        std::uint32_t index;  // leaf: first triangle in triangles_; inner: right child
        std::uint32_t count;  // leaf: number of triangles (> 0); inner: 0, left child = this + 1
    };
    struct Triangle {
        Eigen::Vector3d a, b, c;  // world, m
        Eigen::Vector3d n;        // unit normal, or 0 for a sliver (measured by its edges)
    };

    static constexpr std::uint32_t kLeafSize = 4;
    /// Number of nodes of the tree over n triangles (its shape depends on n alone).
    static std::uint32_t SubtreeNodes(std::uint32_t n);
    /// Builds the subtree over order[begin, end) into nodes_[index, index + SubtreeNodes).
    void Build(std::vector<std::uint32_t>* order,
               std::uint32_t begin,
               std::uint32_t end,
               std::uint32_t index,
               const std::vector<Triangle>& tris,
               const std::vector<Eigen::Vector3d>& centroids);

    std::vector<Node> nodes_;          // depth-first; nodes_[0] is the root
    std::vector<Triangle> triangles_;  // in leaf order
};

/// Options of EvaluateMesh (units in the names).
struct MeshEvalOptions {
    double threshold_m = 0.02;        // inlier distance of precision and completeness, m, > 0
    double sample_spacing_m = 0.005;  // GT sampling pitch s, m, > 0: a sample stands for at most
                                      // s^2 of GT area and every GT point lies within 4/3 s of one
    double max_distance_m = 0.5;      // search radius, m, >= threshold_m: farther distances are
                                      // reported as max_distance_m (lower bounds in the stats)
    bool crop_to_mesh = false;        // evaluate only GT samples inside the AABB of the mesh's
                                      // vertices dilated by crop_margin_m (GT that the
                                      // reconstruction never attempted does not count as missed)
    double crop_margin_m = 0.05;      // dilation of that box, m, >= 0
    std::size_t max_gt_samples = 200'000'000;  // refuse finer sampling than this (memory:
                                               // ~8 bytes per sample), > 0

    /// @throws vantage::InvalidArgument naming the field, its value and the violated range.
    void Validate() const;
};

/// Quality numbers of EvaluateMesh. Distances are in metres. Statistics of clamped distances
/// (see *_beyond_max) are lower bounds. Quantiles are lower quantiles (the smallest distance d
/// with at least the given fraction of the count or weight at or below d). A statistic over an
/// empty set is NaN (JSON null).
struct MeshEvalResult {
    // Accuracy: every mesh vertex's distance to the GT surface (vertices, not area samples:
    // marching-cubes vertices are spread at about one per voxel face crossing).
    std::size_t vertices_evaluated = 0;   // all vertices of the mesh
    std::size_t vertices_beyond_max = 0;  // of those, >= max_distance_m from the GT surface
    double accuracy_mean_m = 0;
    double accuracy_median_m = 0;
    double accuracy_p90_m = 0;
    double precision = 0;  // fraction of vertices within threshold_m of the GT surface

    // Completeness: area-weighted distance of the GT surface to the mesh surface.
    std::size_t gt_samples = 0;             // GT samples evaluated (inside the crop, if any)
    std::size_t gt_samples_beyond_max = 0;  // of those, >= max_distance_m from the mesh
    double gt_area_m2 = 0;                  // GT area those samples represent
    double completeness = 0;                // area fraction of the GT within threshold_m (recall)
    double completeness_mean_m = 0;         // area-weighted mean distance
    double completeness_median_m = 0;       // area-weighted median distance

    double f_score = 0;  // 2 precision completeness / (precision + completeness); 0 when either
                         // is 0, NaN when either is undefined (NaN) and neither is 0
    double seconds = 0;  // wall time of EvaluateMesh
};

/// Compares a reconstruction with a ground-truth mesh, both in world coordinates (each with its
/// own origin_m).
/// - Accuracy: for each mesh vertex (World(i)), the exact distance to the GT triangles.
/// - Completeness: the GT surface is sampled deterministically, without random numbers: each GT
///   triangle (area A, longest edge L) is split into k^2 congruent sub-triangles, k = max(1,
///   ceil(sqrt(A) / s), ceil(L / 2s)) with s = sample_spacing_m, and each sub-triangle's
///   centroid is a sample weighted by its area A / k^2 (<= s^2), so that sums are midpoint-rule
///   area integrals. Zero-area GT triangles get no samples. Each sample's exact distance to the
///   mesh triangles gives completeness (area fraction within threshold_m), its mean and its median.
/// An empty reconstruction is a valid input (accuracy NaN, completeness 0). Parallel with TBB;
/// the result does not depend on the thread count. Thread-safe (reentrant).
/// @throws vantage::InvalidArgument if options are invalid, gt has no triangle of positive
///         area, either mesh has an out-of-range index or a non-finite vertex, or the sampling
///         would need more than options.max_gt_samples samples.
MeshEvalResult EvaluateMesh(const TriangleMesh& mesh,
                            const TriangleMesh& gt,
                            const MeshEvalOptions& options);

}  // namespace vantage
