#include "datasets/trajectory.h"

#include <gtest/gtest.h>

namespace vantage {
namespace {

Pose MakePose(double angle_z, const Eigen::Vector3d& t) {
    Pose p = Pose::Identity();
    p.linear() = Eigen::AngleAxisd(angle_z, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    p.translation() = t;
    return p;
}

TEST(Trajectory, ExactAtSamplesAndInterpolatedBetween) {
    const Pose a = MakePose(0.0, {0, 0, 0});
    const Pose b = MakePose(0.8, {1, 2, -4});
    const Trajectory traj({{1000, a}, {3000, b}});
    // At a sample the stored pose comes back bit for bit.
    EXPECT_TRUE(traj.At(1000)->matrix() == a.matrix());
    EXPECT_TRUE(traj.At(3000)->matrix() == b.matrix());
    // Halfway: half the rotation angle about the same axis, the mean translation.
    const Pose mid = *traj.At(2000);
    EXPECT_NEAR(Eigen::AngleAxisd(mid.linear()).angle(), 0.4, 1e-12);
    EXPECT_TRUE(mid.translation().isApprox(Eigen::Vector3d(0.5, 1, -2), 1e-12));
    // A quarter of the way.
    const Pose q = *traj.At(1500);
    EXPECT_NEAR(Eigen::AngleAxisd(q.linear()).angle(), 0.2, 1e-12);
    EXPECT_TRUE(q.translation().isApprox(Eigen::Vector3d(0.25, 0.5, -1), 1e-12));
}

TEST(Trajectory, NoExtrapolationPastTheEnds) {
    const Trajectory traj({{1000, Pose::Identity()}, {2000, Pose::Identity()}});
    EXPECT_FALSE(traj.At(999).has_value());
    EXPECT_FALSE(traj.At(2001).has_value());
    EXPECT_FALSE(Trajectory().At(0).has_value());
}

TEST(Trajectory, RefusesToBridgeLargeGaps) {
    const Trajectory traj({{0, Pose::Identity()}, {100, Pose::Identity()},
                           {10'000, Pose::Identity()}});
    EXPECT_TRUE(traj.At(50, 200).has_value());
    EXPECT_FALSE(traj.At(5000, 200).has_value());
    EXPECT_TRUE(traj.At(10'000, 200).has_value());  // a sample itself is always fine
    EXPECT_TRUE(traj.At(5000, 0).has_value());      // 0 disables the check
}

TEST(Trajectory, SlerpTakesTheShortArc) {
    // Quaternions q and -q are the same rotation; interpolation must not swing the long way.
    const Pose a = MakePose(3.0, {0, 0, 0});
    const Pose b = MakePose(-3.0, {0, 0, 0});  // 0.283 rad away through +-pi
    const Pose mid = InterpolatePose(a, b, 0.5);
    EXPECT_NEAR(std::abs(Eigen::AngleAxisd(mid.linear()).angle()), M_PI, 1e-9);
}

TEST(Trajectory, RejectsUnsortedOrNonRigid) {
    EXPECT_THROW(Trajectory({{2, Pose::Identity()}, {1, Pose::Identity()}}), InvalidArgument);
    EXPECT_THROW(Trajectory({{1, Pose::Identity()}, {1, Pose::Identity()}}), InvalidArgument);
    Pose bad = Pose::Identity();
    bad.linear() *= 2;
    EXPECT_THROW(Trajectory({{1, bad}}), InvalidArgument);
}

}  // namespace
}  // namespace vantage
