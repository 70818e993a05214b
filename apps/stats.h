#pragma once
/// @file
/// Summary statistics the commands and benchmarks report (one definition for all of them).

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <numeric>
#include <utility>
#include <vector>

namespace vantage::apps {

/// Quantile q in [0, 1] of v with linear interpolation between order statistics (numpy's
/// default); 0 for an empty v.
inline double Quantile(std::vector<double> v, double q) {
    if (v.empty()) return 0;
    std::sort(v.begin(), v.end());
    const double pos = q * (v.size() - 1);
    const auto i = static_cast<std::size_t>(std::floor(pos));
    const std::size_t j = std::min(i + 1, v.size() - 1);
    return v[i] + (v[j] - v[i]) * (pos - i);
}

/// The median (the mean of the two middle values for an even count); 0 for an empty v.
inline double Median(std::vector<double> v) { return Quantile(std::move(v), 0.5); }

/// {"median", "p90", "mean"} of per-frame times.
inline nlohmann::json TimingJson(const std::vector<double>& ms) {
    const double mean = ms.empty() ? 0 : std::accumulate(ms.begin(), ms.end(), 0.0) / ms.size();
    return {{"median", Quantile(ms, 0.5)}, {"p90", Quantile(ms, 0.9)}, {"mean", mean}};
}

}  // namespace vantage::apps
