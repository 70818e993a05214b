#include "datasets/sync.h"

#include <algorithm>
#include <tuple>

namespace vantage {

std::vector<Association> AssociateByTimestamp(const std::vector<Timestamp>& a,
                                              const std::vector<Timestamp>& b,
                                              Timestamp max_dt_ns) {
    VANTAGE_CHECK_ARG(max_dt_ns >= 0, "AssociateByTimestamp max_dt_ns = " << max_dt_ns);
    // Candidates via a sorted view of b: every b within the window of each a.
    std::vector<std::size_t> order_b(b.size());
    for (std::size_t j = 0; j < b.size(); ++j) order_b[j] = j;
    std::sort(order_b.begin(), order_b.end(),
              [&](std::size_t x, std::size_t y) { return std::tie(b[x], x) < std::tie(b[y], y); });
    std::vector<std::tuple<Timestamp, std::size_t, std::size_t>> candidates;  // |dt|, i, j
    for (std::size_t i = 0; i < a.size(); ++i) {
        auto lo = std::lower_bound(order_b.begin(), order_b.end(), a[i] - max_dt_ns,
                                   [&](std::size_t j, Timestamp x) { return b[j] < x; });
        for (auto it = lo; it != order_b.end() && b[*it] - a[i] <= max_dt_ns; ++it) {
            const Timestamp dt = b[*it] - a[i];
            const Timestamp adt = dt < 0 ? -dt : dt;
            if (adt < max_dt_ns) candidates.emplace_back(adt, i, *it);  // strict, as associate.py
        }
    }
    std::sort(candidates.begin(), candidates.end());
    std::vector<char> used_a(a.size(), 0), used_b(b.size(), 0);
    std::vector<Association> out;
    for (const auto& [adt, i, j] : candidates) {
        if (used_a[i] || used_b[j]) continue;
        used_a[i] = used_b[j] = 1;
        out.push_back({i, j, b[j] - a[i]});
    }
    std::sort(out.begin(), out.end(),
              [](const Association& x, const Association& y) { return x.first < y.first; });
    return out;
}

std::optional<std::size_t> LatestAtOrBefore(const std::vector<Timestamp>& sorted, Timestamp t) {
    const auto it = std::upper_bound(sorted.begin(), sorted.end(), t);
    if (it == sorted.begin()) return std::nullopt;
    return static_cast<std::size_t>(it - sorted.begin() - 1);
}

}  // namespace vantage
