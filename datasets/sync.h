#pragma once
/// @file
/// Synchronization of depth and colour streams (reference thesis section 4.3).

#include <cstddef>
#include <optional>
#include <vector>

#include "datasets/types.h"

namespace vantage {

/// One associated pair: indices into the two timestamp lists.
struct Association {
    std::size_t first = 0;
    std::size_t second = 0;
    Timestamp dt = 0;  // second's timestamp - first's, ns
};

/// One-to-one association by nearest timestamp within max_dt_ns, as TUM's associate.py:
/// all pairs with |t_a - t_b| < max_dt_ns (strictly) are ranked by |dt| (ties by index), taken greedily
/// while neither side is used, and returned sorted by `first`. Inputs need not be sorted.
/// @throws vantage::InvalidArgument if max_dt_ns < 0.
std::vector<Association> AssociateByTimestamp(const std::vector<Timestamp>& a,
                                              const std::vector<Timestamp>& b,
                                              Timestamp max_dt_ns);

/// Index of the latest timestamp in `sorted` that is <= t, or std::nullopt if none is.
/// `sorted` must be non-decreasing.
std::optional<std::size_t> LatestAtOrBefore(const std::vector<Timestamp>& sorted, Timestamp t);

/// The colour frame for an integrated depth map (thesis 4.3): the latest colour frame captured
/// at or before the timestamp of the last fused depth frame.
inline std::optional<std::size_t> ColorForIntegratedDepth(
        const std::vector<Timestamp>& color_sorted, Timestamp last_fused_depth_t) {
    return LatestAtOrBefore(color_sorted, last_fused_depth_t);
}

/// The colour frame for a single-frame depth map (thesis 4.3): depth arrives after the colour
/// image of the same instant, so it pairs with the last colour frame already captured when the
/// depth frame was, i.e. the latest colour frame at or before the depth timestamp.
inline std::optional<std::size_t> ColorForSingleDepth(const std::vector<Timestamp>& color_sorted,
                                                      Timestamp depth_t) {
    return LatestAtOrBefore(color_sorted, depth_t);
}

}  // namespace vantage
