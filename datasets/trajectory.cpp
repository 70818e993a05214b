#include "datasets/trajectory.h"

#include <algorithm>
#include <string>

namespace vantage {

Trajectory::Trajectory(std::vector<TimedPose> samples) : samples_(std::move(samples)) {
    for (std::size_t i = 0; i < samples_.size(); ++i) {
        ValidatePose(samples_[i].world_from_cam, "trajectory pose " + std::to_string(i));
        VANTAGE_CHECK_ARG(i == 0 || samples_[i].t > samples_[i - 1].t,
                          "trajectory timestamps must increase strictly: sample "
                              << i << " has t = " << samples_[i].t << " ns after "
                              << samples_[i - 1].t);
    }
}

Pose InterpolatePose(const Pose& a, const Pose& b, double alpha) {
    const Eigen::Quaterniond qa(a.linear()), qb(b.linear());
    Pose out = Pose::Identity();
    out.linear() = qa.slerp(alpha, qb).normalized().toRotationMatrix();
    out.translation() = (1.0 - alpha) * a.translation() + alpha * b.translation();
    return out;
}

std::optional<Pose> Trajectory::At(Timestamp t, Timestamp max_gap_ns) const {
    if (samples_.empty() || t < samples_.front().t || t > samples_.back().t) return std::nullopt;
    const auto it = std::lower_bound(samples_.begin(), samples_.end(), t,
                                     [](const TimedPose& s, Timestamp x) { return s.t < x; });
    if (it->t == t) return it->world_from_cam;  // exact sample: no arithmetic at all
    const TimedPose& b = *it;
    const TimedPose& a = *(it - 1);
    if (max_gap_ns > 0 && b.t - a.t > max_gap_ns) return std::nullopt;
    // Integer differences first: both are exact, the ratio loses only the last bits.
    const double alpha = static_cast<double>(t - a.t) / static_cast<double>(b.t - a.t);
    return InterpolatePose(a.world_from_cam, b.world_from_cam, alpha);
}

}  // namespace vantage
