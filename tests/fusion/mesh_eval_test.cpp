// Point-to-triangle distance against an independent long-double oracle, the AABB tree against
// brute force, and EvaluateMesh on analytic cases (identity, a 3 mm offset, a half-cut plane,
// the synthetic scene's mesh at two chord errors) and the Replica GT mesh.
#include "fusion/mesh_eval.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "datasets/synthetic.h"
#include "fusion/mesh.h"
#include "tests/support/shared_datasets.h"

namespace vantage {
namespace {

namespace fs = std::filesystem;
using Eigen::Vector3d;
using Vector3L = Eigen::Matrix<long double, 3, 1>;

// ---------------------------------------------------------------------------------------------
// Oracle: the closest point of a triangle is either the interior critical point of
// |p - (a + s ab + t ac)|^2 (solved by Cramer's rule on the 2x2 normal equations) when that lies
// inside, or the closest point of one of the three edges. Take the minimum over all candidates,
// in long double (64-bit mantissa). No Voronoi regions, no shared code with the library.

long double OracleSegment2(const Vector3L& p, const Vector3L& a, const Vector3L& b) {
    const Vector3L e = b - a;
    const long double ee = e.squaredNorm();
    long double t = ee > 0 ? (p - a).dot(e) / ee : 0.0L;
    t = std::min(1.0L, std::max(0.0L, t));
    return (p - a - t * e).squaredNorm();
}

double OracleDistance(const Vector3d& pd,
                      const Vector3d& ad,
                      const Vector3d& bd,
                      const Vector3d& cd) {
    const Vector3L p = pd.cast<long double>(), a = ad.cast<long double>(),
                   b = bd.cast<long double>(), c = cd.cast<long double>();
    long double best =
        std::min({OracleSegment2(p, a, b), OracleSegment2(p, b, c), OracleSegment2(p, c, a)});
    const Vector3L u = b - a, v = c - a, w = p - a;
    const long double uu = u.dot(u), uv = u.dot(v), vv = v.dot(v), wu = w.dot(u), wv = w.dot(v);
    const long double det = uu * vv - uv * uv;
    if (det > 0) {
        const long double s = (wu * vv - wv * uv) / det, t = (wv * uu - wu * uv) / det;
        if (s >= 0 && t >= 0 && s + t <= 1) {
            best = std::min(best, (w - s * u - t * v).squaredNorm());
        }
    }
    return static_cast<double>(std::sqrt(best));
}

Vector3d RandomPoint(std::mt19937* rng, double scale) {
    std::uniform_real_distribution<double> u(-scale, scale);
    return {u(*rng), u(*rng), u(*rng)};
}

class PointTriangleDistanceSeeds : public ::testing::TestWithParam<unsigned> {};

TEST_P(PointTriangleDistanceSeeds, MatchesOracleOnRandomTriangles) {
    std::mt19937 rng(GetParam());
    double worst = 0;
    for (int it = 0; it < 20000; ++it) {
        const Vector3d a = RandomPoint(&rng, 1), b = RandomPoint(&rng, 1), c = RandomPoint(&rng, 1);
        // Points near the triangle (every Voronoi region) and far from it.
        const Vector3d p = RandomPoint(&rng, it % 2 ? 1.5 : 20);
        const double d = PointTriangleDistance(p, a, b, c);
        const double ref = OracleDistance(p, a, b, c);
        worst = std::max(worst, std::abs(d - ref) / std::max(1.0, ref));
    }
    EXPECT_LT(worst, 1e-13);
}

TEST_P(PointTriangleDistanceSeeds, NeverExceedsTheDistanceToAnyPointOfTheTriangle) {
    std::mt19937 rng(GetParam() + 100);
    std::uniform_real_distribution<double> u01(0, 1);
    for (int it = 0; it < 500; ++it) {
        const Vector3d a = RandomPoint(&rng, 1), b = RandomPoint(&rng, 1), c = RandomPoint(&rng, 1);
        const Vector3d p = RandomPoint(&rng, 2);
        const double d = PointTriangleDistance(p, a, b, c);
        double sampled = std::numeric_limits<double>::infinity();
        for (int s = 0; s < 400; ++s) {
            double x = u01(rng), y = u01(rng);
            if (x + y > 1) x = 1 - x, y = 1 - y;
            sampled = std::min(sampled, (p - (a + x * (b - a) + y * (c - a))).norm());
        }
        ASSERT_LE(d, sampled + 1e-12);
        ASSERT_GE(d,
                  sampled - 0.2);  // 400 samples on a unit triangle land within ~0.1 of any point
    }
}

INSTANTIATE_TEST_SUITE_P(Seeds, PointTriangleDistanceSeeds, ::testing::Values(1u, 2u, 3u, 4u));

TEST(PointTriangleDistance, DegenerateTriangles) {
    const Vector3d a(0, 0, 0), b(1, 0, 0), c(0.25, 0, 0), p(0.5, 2, 0);
    EXPECT_DOUBLE_EQ(PointTriangleDistance(p, a, b, c), 2.0);                   // collinear
    EXPECT_DOUBLE_EQ(PointTriangleDistance(Vector3d(3, 0, 4), a, a, a), 5.0);   // a point
    EXPECT_DOUBLE_EQ(PointTriangleDistance(Vector3d(-1, 0, 0), a, b, b), 1.0);  // a segment
    EXPECT_DOUBLE_EQ(PointTriangleDistance(Vector3d(2, 1, 0), a, a, b), std::sqrt(2.0));
}

TEST(PointTriangleDistance, SliversStayWithinTheirBound) {
    // The documented bound: 1e-8 x (longest edge + distance), whichever branch a sliver takes.
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u(-1, 1);
    for (const double height : {1e-3, 1e-6, 1e-8, 1e-9, 1e-12, 0.0}) {
        double worst = 0;
        for (int it = 0; it < 20000; ++it) {
            const Vector3d a = RandomPoint(&rng, 1), dir = RandomPoint(&rng, 1).normalized();
            const Vector3d perp = dir.unitOrthogonal();
            const Vector3d b = a + u(rng) * dir, c = a + u(rng) * dir + height * u(rng) * perp;
            const Vector3d p = it % 2 ? Vector3d(a + 0.5 * RandomPoint(&rng, 1))
                                      : Vector3d(a + 0.5 * (b - a) + 0.3 * height * perp +
                                                 1e-3 * u(rng) * dir.cross(perp));
            const double d = PointTriangleDistance(p, a, b, c);
            const double ref = OracleDistance(p, a, b, c);
            const double longest = std::max({(b - a).norm(), (c - b).norm(), (a - c).norm()});
            worst = std::max(worst, std::abs(d - ref) / (longest + ref + 1e-300));
        }
        EXPECT_LT(worst, 1e-8) << "height " << height;
    }
}

// ---------------------------------------------------------------------------------------------
// MeshDistanceQuery.

TriangleMesh RandomSoup(std::mt19937* rng, int n, double extent, double size) {
    TriangleMesh m;
    for (int t = 0; t < n; ++t) {
        const Vector3d centre = RandomPoint(rng, extent);
        for (int k = 0; k < 3; ++k)
            m.vertices.push_back((centre + RandomPoint(rng, size)).cast<float>());
        m.triangles.emplace_back(3 * t, 3 * t + 1, 3 * t + 2);
    }
    return m;
}

double BruteForce(const TriangleMesh& m, const Vector3d& p) {
    double best = std::numeric_limits<double>::infinity();
    for (const auto& f : m.triangles) {
        best =
            std::min(best, PointTriangleDistance(p, m.World(f[0]), m.World(f[1]), m.World(f[2])));
    }
    return best;
}

TEST(MeshDistanceQuery, MatchesBruteForce) {
    std::mt19937 rng(11);
    TriangleMesh m = RandomSoup(&rng, 400, 2.0, 0.2);
    m.origin_m = {-3000.0, 250.0, 7.5};  // the tree works in world coordinates
    const MeshDistanceQuery q(m);
    EXPECT_EQ(q.num_triangles(), 400u);
    for (int i = 0; i < 1000; ++i) {
        const Vector3d p = m.origin_m + RandomPoint(&rng, 3.0);
        const double ref = BruteForce(m, p);
        ASSERT_NEAR(q.Distance(p, 1e9), ref, 1e-12);
        // The radius only clamps.
        ASSERT_NEAR(q.Distance(p, 0.1), std::min(ref, 0.1), 1e-12);
    }
}

TEST(MeshDistanceQuery, LargeTreesBuildTheSameWithOneThread) {
    // Above 16384 triangles subtrees are built in parallel; the tree must not notice.
    std::mt19937 rng(13);
    const TriangleMesh m = RandomSoup(&rng, 40000, 5.0, 0.05);
    std::vector<Vector3d> points;
    for (int i = 0; i < 2000; ++i) points.push_back(RandomPoint(&rng, 5.5));
    std::vector<double> serial, parallel;
    std::vector<std::uint32_t> serial_seeds, parallel_seeds;
    {
        tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
        const MeshDistanceQuery q(m);
        for (const auto& p : points) {
            std::uint32_t seed = MeshDistanceQuery::kNoSeed;
            serial.push_back(q.Distance(p, 1.0, &seed));
            serial_seeds.push_back(seed);
        }
    }
    const MeshDistanceQuery q(m);
    for (const auto& p : points) {
        std::uint32_t seed = MeshDistanceQuery::kNoSeed;
        parallel.push_back(q.Distance(p, 1.0, &seed));
        parallel_seeds.push_back(seed);
    }
    EXPECT_EQ(serial, parallel);
    EXPECT_EQ(serial_seeds, parallel_seeds);  // same triangle order: the same tree
    for (int i = 0; i < 50; ++i)
        EXPECT_NEAR(parallel[i], std::min(1.0, BruteForce(m, points[i])), 1e-12);
}

TEST(MeshDistanceQuery, EmptyMeshAndBadInput) {
    const MeshDistanceQuery empty{TriangleMesh{}};
    EXPECT_EQ(empty.Distance(Vector3d::Zero(), 0.25), 0.25);
    TriangleMesh m;
    m.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
    m.triangles = {{0, 1, 3}};
    EXPECT_THROW(MeshDistanceQuery{m}, InvalidArgument);
    m.triangles = {{0, 1, 2}};
    m.vertices[2].x() = std::numeric_limits<float>::quiet_NaN();
    EXPECT_THROW(MeshDistanceQuery{m}, InvalidArgument);
}

// ---------------------------------------------------------------------------------------------
// EvaluateMesh.

/// A square [0, size]^2 in the plane z = 0 of a frame (rotation R, translation t), n x n cells of
/// two triangles each, counter-clockwise seen from +z. Vertices are stored relative to
/// origin_m = t, so the test exercises large origins.
TriangleMesh Plane(int n,
                   double size,
                   const Eigen::Matrix3d& R = Eigen::Matrix3d::Identity(),
                   const Vector3d& t = Vector3d::Zero()) {
    TriangleMesh m;
    m.origin_m = t;
    for (int j = 0; j <= n; ++j) {
        for (int i = 0; i <= n; ++i) {
            m.vertices.push_back((R * Vector3d(size * i / n, size * j / n, 0)).cast<float>());
        }
    }
    for (int j = 0; j < n; ++j) {
        for (int i = 0; i < n; ++i) {
            const int v = j * (n + 1) + i;
            m.triangles.emplace_back(v, v + 1, v + n + 2);
            m.triangles.emplace_back(v, v + n + 2, v + n + 1);
        }
    }
    return m;
}

TEST(EvaluateMesh, IdenticalMeshesArePerfect) {
    const TriangleMesh gt = Plane(20, 1.0);
    const MeshEvalResult r = EvaluateMesh(gt, gt, MeshEvalOptions{});
    EXPECT_EQ(r.vertices_evaluated, gt.vertices.size());
    EXPECT_NEAR(r.accuracy_mean_m, 0, 1e-12);
    EXPECT_NEAR(r.accuracy_median_m, 0, 1e-12);
    EXPECT_NEAR(r.accuracy_p90_m, 0, 1e-12);
    EXPECT_EQ(r.precision, 1.0);
    EXPECT_EQ(r.completeness, 1.0);
    EXPECT_NEAR(r.completeness_median_m, 0, 1e-7);
    EXPECT_EQ(r.f_score, 1.0);
    EXPECT_NEAR(r.gt_area_m2, 1.0, 1e-9);
    // 800 right triangles, legs 5 cm: k = ceil(sqrt(12.5 cm^2) / 5 mm) = ceil(7.07) = 8 (and
    // ceil(7.07 cm / 1 cm) = 8), 64 samples each.
    EXPECT_EQ(r.gt_samples, 800u * 64u);
    EXPECT_EQ(r.vertices_beyond_max + r.gt_samples_beyond_max, 0u);
}

TEST(EvaluateMesh, OffsetAlongTheNormalFarFromTheOrigin) {
    // A tilted plane 10 km from the origin, and the same plane moved 3 mm along its normal.
    const Eigen::Matrix3d R =
        Eigen::AngleAxisd(0.3, Vector3d(1, 2, 3).normalized()).toRotationMatrix();
    const Vector3d t(1e4, -5e3, 20);
    const TriangleMesh gt = Plane(16, 2.0, R, t);
    const TriangleMesh mesh = Plane(16, 2.0, R, t + 0.003 * R.col(2));
    MeshEvalOptions o;
    o.sample_spacing_m = 0.02;
    const MeshEvalResult r = EvaluateMesh(mesh, gt, o);
    EXPECT_NEAR(r.accuracy_median_m, 0.003, 1e-6);
    EXPECT_NEAR(r.accuracy_mean_m, 0.003, 1e-6);
    EXPECT_NEAR(r.accuracy_p90_m, 0.003, 1e-6);
    EXPECT_NEAR(r.completeness_median_m, 0.003, 1e-6);
    EXPECT_NEAR(r.completeness_mean_m, 0.003, 1e-6);
    EXPECT_EQ(r.completeness, 1.0);
    EXPECT_EQ(r.precision, 1.0);
    // A threshold below the offset: nothing is an inlier.
    o.threshold_m = 0.002;
    const MeshEvalResult strict = EvaluateMesh(mesh, gt, o);
    EXPECT_EQ(strict.precision, 0.0);
    EXPECT_EQ(strict.completeness, 0.0);
    EXPECT_EQ(strict.f_score, 0.0);
}

TEST(EvaluateMesh, HalfCutMeshIsHalfComplete) {
    const TriangleMesh gt = Plane(20, 1.0);
    TriangleMesh half = gt;
    half.triangles.clear();
    for (const auto& f : gt.triangles) {
        const double cx = (gt.World(f[0]).x() + gt.World(f[1]).x() + gt.World(f[2]).x()) / 3;
        if (cx < 0.5) half.triangles.push_back(f);
    }
    MeshEvalOptions o;
    o.threshold_m = 0.01;
    o.sample_spacing_m = 0.005;
    const MeshEvalResult r = EvaluateMesh(half, gt, o);
    // GT points with x < 0.5 + threshold are within the threshold of the half mesh. Only the
    // sub-triangles that the line x = 0.51 crosses can be misjudged: with k = 8 (see
    // IdenticalMeshesArePerfect) they fill a strip 5 cm / 8 wide, of area 0.00625.
    EXPECT_NEAR(r.completeness, 0.5 + o.threshold_m, 0.05 / 8);
    // Unused vertices of the cut-off half still lie on the GT: accuracy and precision are perfect.
    EXPECT_EQ(r.precision, 1.0);
    EXPECT_NEAR(r.accuracy_p90_m, 0, 1e-12);
    EXPECT_LT(r.completeness_median_m, 1e-3);  // half the area is at distance 0
    EXPECT_NEAR(r.f_score, 2 * r.completeness / (1 + r.completeness), 1e-12);

    // Cropping to the reconstruction's extent: GT it never attempted is no longer judged.
    const TriangleMesh quarter = Plane(10, 0.5);  // [0, 0.5]^2 of the GT plane
    o.crop_to_mesh = true;
    o.crop_margin_m = 0.0;
    const MeshEvalResult cropped = EvaluateMesh(quarter, gt, o);
    EXPECT_NEAR(cropped.gt_area_m2, 0.25, 1e-9);
    EXPECT_EQ(cropped.completeness, 1.0);
    EXPECT_EQ(cropped.precision, 1.0);
}

/// Appends mesh b to mesh a (same origin).
void Append(TriangleMesh* a, const TriangleMesh& b) {
    const int offset = static_cast<int>(a->vertices.size());
    for (const auto& v : b.vertices)
        a->vertices.push_back((b.origin_m - a->origin_m).cast<float>() + v);
    for (const auto& f : b.triangles) a->triangles.push_back(f + Eigen::Vector3i::Constant(offset));
}

TEST(EvaluateMesh, CompletenessIsAreaWeightedNotSampleWeighted) {
    // GT: 1 m^2 of tiny triangles 1 mm above the mesh plane and 3 m^2 in two big triangles 5 mm
    // above it. With a 5 cm pitch the tiny triangles get one sample each (20000 samples) and the
    // big ones 32^2 each (2048): a count-weighted median would say 1 mm, the area says 5 mm.
    const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
    TriangleMesh gt = Plane(100, 1.0, I, Vector3d(0, 0, 0.001));
    TriangleMesh big;
    big.origin_m = Vector3d(0, 1, 0.005);
    big.vertices = {{0, 0, 0}, {1, 0, 0}, {1, 3, 0}, {0, 3, 0}};
    big.triangles = {{0, 1, 2}, {0, 2, 3}};
    Append(&gt, big);
    TriangleMesh mesh = Plane(1, 1.0);
    Append(&mesh, Plane(1, 1.0, I, Vector3d(0, 1, 0)));
    Append(&mesh, Plane(1, 1.0, I, Vector3d(0, 2, 0)));
    Append(&mesh, Plane(1, 1.0, I, Vector3d(0, 3, 0)));
    MeshEvalOptions o;
    o.sample_spacing_m = 0.05;
    const MeshEvalResult r = EvaluateMesh(mesh, gt, o);
    EXPECT_EQ(r.gt_samples, 20000u + 2u * 32u * 32u);
    EXPECT_NEAR(r.gt_area_m2, 4.0, 1e-9);
    EXPECT_NEAR(r.completeness_median_m, 0.005, 1e-6);
    EXPECT_NEAR(r.completeness_mean_m, (1 * 0.001 + 3 * 0.005) / 4.0, 1e-6);
    o.threshold_m = 0.003;
    EXPECT_NEAR(EvaluateMesh(mesh, gt, o).completeness, 0.25, 1e-9);
}

TEST(EvaluateMesh, DistancesBeyondTheRadiusAreClampedAndCounted) {
    const TriangleMesh gt = Plane(4, 1.0);
    const TriangleMesh mesh = Plane(4, 1.0, Eigen::Matrix3d::Identity(), Vector3d(0, 0, 0.8));
    MeshEvalOptions o;
    o.max_distance_m = 0.5;
    const MeshEvalResult r = EvaluateMesh(mesh, gt, o);
    EXPECT_EQ(r.vertices_beyond_max, mesh.vertices.size());
    EXPECT_EQ(r.gt_samples_beyond_max, r.gt_samples);
    EXPECT_EQ(r.accuracy_median_m, 0.5);
    EXPECT_EQ(r.completeness_mean_m, 0.5);
    EXPECT_EQ(r.completeness, 0.0);
}

TEST(EvaluateMesh, EmptyReconstruction) {
    const TriangleMesh gt = Plane(4, 1.0);
    const MeshEvalResult r = EvaluateMesh(TriangleMesh{}, gt, MeshEvalOptions{});
    EXPECT_EQ(r.vertices_evaluated, 0u);
    EXPECT_TRUE(std::isnan(r.accuracy_median_m));
    EXPECT_TRUE(std::isnan(r.precision));
    EXPECT_EQ(r.completeness, 0.0);
    EXPECT_EQ(r.f_score, 0.0);
    MeshEvalOptions crop;
    crop.crop_to_mesh = true;  // an empty box: nothing to judge
    const MeshEvalResult c = EvaluateMesh(TriangleMesh{}, gt, crop);
    EXPECT_EQ(c.gt_samples, 0u);
    EXPECT_TRUE(std::isnan(c.completeness));
    EXPECT_TRUE(std::isnan(c.f_score));
}

TEST(EvaluateMesh, IndependentOfTheThreadCount) {
    std::mt19937 rng(5);
    const TriangleMesh gt = RandomSoup(&rng, 400, 1.0, 0.2);
    TriangleMesh mesh = RandomSoup(&rng, 400, 1.0, 0.2);
    MeshEvalOptions o;
    o.sample_spacing_m = 0.02;
    o.threshold_m = 0.05;
    MeshEvalResult one;
    {
        tbb::global_control serial(tbb::global_control::max_allowed_parallelism, 1);
        one = EvaluateMesh(mesh, gt, o);
    }
    const MeshEvalResult many = EvaluateMesh(mesh, gt, o);
    EXPECT_EQ(one.accuracy_mean_m, many.accuracy_mean_m);
    EXPECT_EQ(one.accuracy_median_m, many.accuracy_median_m);
    EXPECT_EQ(one.completeness, many.completeness);
    EXPECT_EQ(one.completeness_mean_m, many.completeness_mean_m);
    EXPECT_EQ(one.completeness_median_m, many.completeness_median_m);
    EXPECT_EQ(one.gt_samples, many.gt_samples);
    EXPECT_GT(many.completeness, 0.0);
    EXPECT_LT(many.completeness, 1.0);
}

TEST(EvaluateMesh, SyntheticSceneAtTwoChordErrors) {
    // Every vertex of the fine tessellation lies on the analytic surface, and the coarse one is
    // within its chord error of that surface (SynthMesh's two-sided Hausdorff bound): the fine
    // mesh's accuracy against the coarse one is bounded by the coarse chord error.
    const SyntheticScene scene = SyntheticScene::CreateDefault(1);
    auto to_mesh = [](const SynthMesh& s) {
        TriangleMesh m;
        for (const auto& v : s.vertices_w) m.vertices.push_back(v.cast<float>());
        for (const auto& f : s.faces) m.triangles.emplace_back(f[0], f[1], f[2]);
        return m;
    };
    const SynthMesh coarse = scene.GroundTruthMesh(2e-3);
    const TriangleMesh fine = to_mesh(scene.GroundTruthMesh(1e-4));
    MeshEvalOptions o;
    o.threshold_m = 0.005;
    o.sample_spacing_m = 0.05;
    const MeshEvalResult r = EvaluateMesh(fine, to_mesh(coarse), o);
    // Vertices are rounded to float (room coordinates of a few metres: < 0.5 um).
    EXPECT_LE(r.accuracy_p90_m, coarse.max_chord_error_m + 1e-6);
    EXPECT_EQ(r.precision, 1.0);
    EXPECT_EQ(r.completeness, 1.0);
    EXPECT_LT(r.completeness_mean_m, coarse.max_chord_error_m);
}

TEST(EvaluateMesh, ReplicaGroundTruthAgainstItself) {
    const std::string folder = testing::SharedDatasetPath("replica_office0");
    VANTAGE_REQUIRE_DATASET_PATH(folder);
    const TriangleMesh gt = ReadPly(folder + "/office0_mesh.ply");
    MeshEvalOptions o;
    o.sample_spacing_m = 0.05;
    const MeshEvalResult r = EvaluateMesh(gt, gt, o);
    EXPECT_EQ(r.vertices_evaluated, 25149u);
    EXPECT_NEAR(r.accuracy_p90_m, 0, 1e-9);
    EXPECT_EQ(r.precision, 1.0);
    EXPECT_EQ(r.completeness, 1.0);
    EXPECT_GT(r.gt_area_m2, 10.0);
}

TEST(EvaluateMesh, InvalidArguments) {
    const TriangleMesh gt = Plane(2, 1.0);
    auto with = [](auto edit) {
        MeshEvalOptions o;
        edit(&o);
        return o;
    };
    EXPECT_THROW(with([](MeshEvalOptions* o) { o->threshold_m = 0; }).Validate(), InvalidArgument);
    EXPECT_THROW(with([](MeshEvalOptions* o) { o->threshold_m = NAN; }).Validate(),
                 InvalidArgument);
    EXPECT_THROW(with([](MeshEvalOptions* o) { o->sample_spacing_m = -1; }).Validate(),
                 InvalidArgument);
    EXPECT_THROW(with([](MeshEvalOptions* o) { o->max_distance_m = 0.01; }).Validate(),
                 InvalidArgument);  // below threshold_m
    EXPECT_THROW(with([](MeshEvalOptions* o) { o->crop_margin_m = -0.1; }).Validate(),
                 InvalidArgument);
    EXPECT_THROW(with([](MeshEvalOptions* o) { o->max_gt_samples = 0; }).Validate(),
                 InvalidArgument);
    EXPECT_THROW(EvaluateMesh(gt, gt, with([](MeshEvalOptions* o) { o->threshold_m = -1; })),
                 InvalidArgument);
    // Too fine a sampling is refused before allocating.
    EXPECT_THROW(EvaluateMesh(gt, gt, with([](MeshEvalOptions* o) {
                                  o->sample_spacing_m = 1e-6;
                                  o->max_gt_samples = 1000;
                              })),
                 InvalidArgument);
    // GT without area, bad indices, non-finite vertices.
    TriangleMesh flat = gt;
    for (auto& v : flat.vertices) v.y() = 0;
    EXPECT_THROW(EvaluateMesh(gt, flat, MeshEvalOptions{}), InvalidArgument);
    EXPECT_THROW(EvaluateMesh(gt, TriangleMesh{}, MeshEvalOptions{}), InvalidArgument);
    TriangleMesh bad = gt;
    bad.triangles[0][1] = 99;
    EXPECT_THROW(EvaluateMesh(gt, bad, MeshEvalOptions{}), InvalidArgument);
    EXPECT_THROW(EvaluateMesh(bad, gt, MeshEvalOptions{}), InvalidArgument);
    bad = gt;
    bad.vertices[0].z() = std::numeric_limits<float>::infinity();
    EXPECT_THROW(EvaluateMesh(bad, gt, MeshEvalOptions{}), InvalidArgument);
}

}  // namespace
}  // namespace vantage
