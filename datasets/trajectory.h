#pragma once
/// @file
/// A timestamped camera trajectory with pose interpolation (slerp for rotation, linear for
/// translation) and no extrapolation past its ends.

#include <optional>
#include <vector>

#include "datasets/types.h"

namespace vantage {

/// One pose sample: world_from_cam at time t.
struct TimedPose {
    Timestamp t = 0;
    Pose world_from_cam = Pose::Identity();
};

/// A trajectory: poses sorted by strictly increasing timestamp.
class Trajectory {
  public:
    Trajectory() = default;
    /// @throws vantage::InvalidArgument if timestamps are not strictly increasing or a pose is
    ///         not rigid (ValidatePose).
    explicit Trajectory(std::vector<TimedPose> samples);

    /// The pose at t: exactly a sample's pose when t is a sample's timestamp, otherwise slerp +
    /// linear interpolation between the two samples that bracket t. std::nullopt when t lies
    /// outside [front().t, back().t] or when the bracketing samples are more than max_gap_ns
    /// apart (a tracking dropout must not be bridged silently). max_gap_ns <= 0 disables the gap
    /// check.
    std::optional<Pose> At(Timestamp t, Timestamp max_gap_ns = 0) const;

    bool empty() const { return samples_.empty(); }
    std::size_t size() const { return samples_.size(); }
    const std::vector<TimedPose>& samples() const { return samples_; }
    const TimedPose& front() const { return samples_.front(); }
    const TimedPose& back() const { return samples_.back(); }

  private:
    std::vector<TimedPose> samples_;
};

/// Interpolates between two rigid poses: a = 0 gives a, a = 1 gives b.
Pose InterpolatePose(const Pose& a, const Pose& b, double alpha);

}  // namespace vantage
