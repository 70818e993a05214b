// Redwood / Open3D trajectory.log ("id id n" + 4x4 camera-to-world per frame), parsed and
// turned into a trajectory at nominal timestamps as ReadRedwood does.
#include <sstream>

#include "datasets/internal/readers_impl.h"
#include "tests/fuzz/fuzz_target.h"
#include "tests/fuzz/sanity.h"

VANTAGE_FUZZ_TARGET(redwood_log) {
    std::istringstream in(vantage::fuzz::AsString(data, size));
    vantage::internal::LineReader reader(in, "trajectory.log");
    try {
        const auto log = vantage::internal::ParseRedwoodLog(reader);
        for (const auto& entry : log) {
            VANTAGE_FUZZ_CHECK(entry.first >= 0);
            vantage::fuzz::CheckRigid(entry.second);
        }
        vantage::fuzz::CheckTrajectory(
                vantage::internal::RedwoodTrajectory(log, 1.0 / 30.0, "trajectory.log"));
    } catch (const vantage::Error&) {
    }
    return 0;
}
