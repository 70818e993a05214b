// Replica / NICE-SLAM traj.txt (one row-major 4x4 camera-to-world per line).
#include <sstream>

#include "datasets/internal/readers_impl.h"
#include "tests/fuzz/fuzz_target.h"
#include "tests/fuzz/sanity.h"

VANTAGE_FUZZ_TARGET(replica_traj) {
    std::istringstream in(vantage::fuzz::AsString(data, size));
    vantage::internal::LineReader reader(in, "traj.txt");
    try {
        vantage::fuzz::CheckTrajectory(
                vantage::internal::ParseReplicaTrajectory(reader, 1.0 / 30.0));
    } catch (const vantage::Error&) {
    }
    return 0;
}
