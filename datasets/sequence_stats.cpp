#include "datasets/sequence_stats.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace vantage {
namespace {

template <typename T>
T Median(std::vector<T> v) {
    if (v.empty()) return T{};
    const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
    std::nth_element(v.begin(), mid, v.end());
    return *mid;
}

/// Depth at sub-pixel (u, v): bilinear where the four neighbours are valid and within 5 cm of
/// each other (a smooth surface), else the nearest pixel, so that occlusions still count as
/// outliers instead of being blended away. std::nullopt outside the image or on invalid depth.
std::optional<double> SampleDepth(const DepthImage& d, float u, float v) {
    const int un = static_cast<int>(std::lround(u)), vn = static_cast<int>(std::lround(v));
    if (un < 0 || vn < 0 || un >= d.cols || vn >= d.rows) return std::nullopt;
    const int u0 = static_cast<int>(std::floor(u)), v0 = static_cast<int>(std::floor(v));
    if (u0 >= 0 && v0 >= 0 && u0 + 1 < d.cols && v0 + 1 < d.rows) {
        const float z00 = d(v0, u0), z01 = d(v0, u0 + 1), z10 = d(v0 + 1, u0),
                    z11 = d(v0 + 1, u0 + 1);
        const float lo = std::min({z00, z01, z10, z11}), hi = std::max({z00, z01, z10, z11});
        if (IsValidDepth(lo) && IsValidDepth(hi) && hi - lo < 0.05f) {
            const double fu = u - u0, fv = v - v0;
            return (1 - fv) * ((1 - fu) * z00 + fu * z01) + fv * ((1 - fu) * z10 + fu * z11);
        }
    }
    const float zn = d(vn, un);
    if (!IsValidDepth(zn)) return std::nullopt;
    return zn;
}

}  // namespace

DepthStats ComputeDepthStats(const Sequence& seq, int max_frames) {
    DepthStats stats;
    const std::size_t n = seq.depth.size();
    if (n == 0 || max_frames <= 0) return stats;
    const std::size_t count = std::min<std::size_t>(n, static_cast<std::size_t>(max_frames));
    std::size_t valid = 0, total = 0;
    float lo = std::numeric_limits<float>::max(), hi = 0;
    std::vector<float> sample;
    for (std::size_t k = 0; k < count; ++k) {
        const std::size_t i = count == 1 ? 0 : k * (n - 1) / (count - 1);
        const DepthImage d = seq.ReadDepth(i);
        for (int v = 0; v < d.rows; ++v) {
            const float* row = d[v];
            for (int u = 0; u < d.cols; ++u) {
                const float z = row[u];
                if (!IsValidDepth(z)) continue;
                ++valid;
                lo = std::min(lo, z);
                hi = std::max(hi, z);
                if (((u ^ v) & 7) == 0) sample.push_back(z);
            }
        }
        total += d.total();
        ++stats.frames_sampled;
    }
    stats.valid_fraction = total ? static_cast<double>(valid) / total : 0;
    if (valid) {
        stats.min_m = lo;
        stats.max_m = hi;
        stats.median_m = Median(sample);
    }
    return stats;
}

AssociationStats ComputeAssociationStats(const Sequence& seq, Timestamp max_dt_ns) {
    AssociationStats s;
    s.max_dt_ns = max_dt_ns;
    const auto pairs = seq.AssociateDepthToColor(max_dt_ns);
    s.pairs = pairs.size();
    s.unmatched_depth = seq.depth.size() - pairs.size();
    s.unmatched_color = seq.color.size() - pairs.size();
    std::vector<Timestamp> adt;
    long double sum = 0;
    for (const auto& p : pairs) {
        adt.push_back(p.dt < 0 ? -p.dt : p.dt);
        sum += p.dt;
        s.max_abs_dt_ns = std::max(s.max_abs_dt_ns, adt.back());
    }
    s.median_abs_dt_ns = Median(adt);
    s.mean_dt_ns = pairs.empty() ? 0 : static_cast<Timestamp>(std::llround(sum / pairs.size()));
    return s;
}

PoseCoverage ComputePoseCoverage(const Sequence& seq) {
    PoseCoverage c;
    for (const auto& d : seq.depth) c.depth_with_pose += seq.DepthPoseAt(d.t).has_value();
    for (const auto& col : seq.color) c.color_with_pose += seq.ColorPoseAt(col.t).has_value();
    if (!seq.trajectory.empty()) {
        c.trajectory_begin_ns = seq.trajectory.front().t;
        c.trajectory_end_ns = seq.trajectory.back().t;
        const auto& s = seq.trajectory.samples();
        for (std::size_t i = 1; i < s.size(); ++i) {
            c.path_length_m +=
                    (s[i].world_from_cam.translation() - s[i - 1].world_from_cam.translation())
                            .norm();
        }
    }
    return c;
}

ReprojectionCheck CheckReprojection(const DepthFrame& a, const DepthFrame& b, int stride) {
    VANTAGE_CHECK_ARG(stride > 0, "CheckReprojection stride = " << stride);
    VANTAGE_CHECK_ARG(a.depth.cols == a.K.width && a.depth.rows == a.K.height,
                      "frame a's depth size differs from its intrinsics");
    VANTAGE_CHECK_ARG(b.depth.cols == b.K.width && b.depth.rows == b.K.height,
                      "frame b's depth size differs from its intrinsics");
    const Eigen::Isometry3d b_from_a = b.world_from_cam.inverse() * a.world_from_cam;
    std::vector<double> dz;
    for (int v = 0; v < a.depth.rows; v += stride) {
        const float* row = a.depth[v];
        for (int u = 0; u < a.depth.cols; u += stride) {
            if (!IsValidDepth(row[u])) continue;
            const Eigen::Vector3d p_a = a.K.Unproject(u, v, row[u]).cast<double>();
            const Eigen::Vector3d p_b = b_from_a * p_a;
            if (p_b.z() <= 0) continue;
            const Eigen::Vector2f px = b.K.Project(p_b.cast<float>());
            const auto zb = SampleDepth(b.depth, px.x(), px.y());
            if (!zb) continue;
            dz.push_back(std::abs(*zb - p_b.z()));
        }
    }
    ReprojectionCheck r;
    r.points = dz.size();
    if (dz.empty()) return r;
    r.inlier_fraction =
            static_cast<double>(std::count_if(dz.begin(), dz.end(), [](double x) { return x < 0.05; })) /
            dz.size();
    r.median_abs_dz_m = Median(dz);
    return r;
}

}  // namespace vantage
