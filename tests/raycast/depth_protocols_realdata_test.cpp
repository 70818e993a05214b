// The depth protocols on real data: integrated depth is more complete than single-frame depth.
#include <gtest/gtest.h>

#include "datasets/readers.h"
#include "raycast/depth_protocols.h"
#include "tests/support/shared_datasets.h"

namespace vantage {
namespace {

double MeanCompleteness(const Sequence& seq,
                        DepthProtocol p,
                        std::size_t frames,
                        std::size_t every) {
    DepthProtocolOptions o;
    o.protocol = p;
    o.fusion.voxel_size_m = 0.02;
    DepthProtocolRunner runner(seq, o);
    double sum = 0;
    int n = 0;
    for (std::size_t i = 0; i < std::min(frames, seq.depth.size()); ++i) {
        const auto f = runner.Step(i, i % every == every - 1);
        if (!f) continue;
        sum += static_cast<double>(cv::countNonZero(f->depth)) / f->depth.total();
        ++n;
    }
    EXPECT_GT(n, 0);
    return n ? sum / n : 0;
}

TEST(DepthProtocolsRealData, IntegratedIsMoreCompleteOn7Scenes) {
    VANTAGE_REQUIRE_SHARED_DATASET(path, "7scenes_redkitchen");
    const Sequence seq = OpenSequence(path, {});
    const double single = MeanCompleteness(seq, DepthProtocol::kSingle, 60, 10);
    const double integrated = MeanCompleteness(seq, DepthProtocol::kIntegrated, 60, 10);
    EXPECT_GT(integrated, single + 0.01) << "single " << single << " integrated " << integrated;
}

}  // namespace
}  // namespace vantage
