#include "datasets/sync.h"

#include <gtest/gtest.h>

namespace vantage {
namespace {

TEST(Associate, NearestOneToOneWithinWindow) {
    // Depth at 10 Hz, colour at 30 Hz offset by 5 ms: each depth pairs with the colour 5 ms off.
    const std::vector<Timestamp> depth = {0, 100, 200};
    const std::vector<Timestamp> color = {-28, 5, 38, 72, 105, 138, 172, 205};
    const auto pairs = AssociateByTimestamp(depth, color, 20);
    ASSERT_EQ(pairs.size(), 3u);
    EXPECT_EQ(pairs[0].first, 0u);
    EXPECT_EQ(pairs[0].second, 1u);
    EXPECT_EQ(pairs[0].dt, 5);
    EXPECT_EQ(pairs[1].second, 4u);
    EXPECT_EQ(pairs[2].second, 7u);
}

TEST(Associate, GreedyByDifferenceIsOneToOne) {
    // Both a's are nearest to b = 10; the closer a (12) wins it, the other takes the next best.
    const std::vector<Timestamp> a = {5, 12};
    const std::vector<Timestamp> b = {10, 0};
    const auto pairs = AssociateByTimestamp(a, b, 10);
    ASSERT_EQ(pairs.size(), 2u);
    EXPECT_EQ(pairs[0].first, 0u);
    EXPECT_EQ(pairs[0].second, 1u);  // 5 -> 0, |dt| = 5
    EXPECT_EQ(pairs[1].first, 1u);
    EXPECT_EQ(pairs[1].second, 0u);  // 12 -> 10, |dt| = 2
}

TEST(Associate, WindowIsStrictAsInAssociatePy) {
    EXPECT_TRUE(AssociateByTimestamp({0}, {20}, 20).empty());
    EXPECT_EQ(AssociateByTimestamp({0}, {19}, 20).size(), 1u);
    EXPECT_TRUE(AssociateByTimestamp({0}, {0}, 0).empty());
    EXPECT_TRUE(AssociateByTimestamp({}, {1, 2}, 5).empty());
    EXPECT_THROW(AssociateByTimestamp({0}, {0}, -1), InvalidArgument);
}

TEST(Sync, LatestAtOrBefore) {
    const std::vector<Timestamp> color = {0, 33, 66, 100};
    EXPECT_FALSE(LatestAtOrBefore(color, -1).has_value());
    EXPECT_EQ(*LatestAtOrBefore(color, 0), 0u);
    EXPECT_EQ(*LatestAtOrBefore(color, 32), 0u);
    EXPECT_EQ(*LatestAtOrBefore(color, 33), 1u);
    EXPECT_EQ(*LatestAtOrBefore(color, 1000), 3u);
    EXPECT_FALSE(LatestAtOrBefore({}, 5).has_value());
}

TEST(Sync, ThesisRulesPickTheCapturedColourFrame) {
    // Colour at 30 Hz; depth captured 20 ms after a colour frame (arrives later, Tango-style).
    std::vector<Timestamp> color;
    for (int i = 0; i < 10; ++i) color.push_back(i * 33'333'333LL);
    const Timestamp depth_t = 3 * 33'333'333LL + 20'000'000;
    EXPECT_EQ(*ColorForSingleDepth(color, depth_t), 3u);
    // Integrated: the last fused depth frame decides, never a colour frame from its future.
    EXPECT_EQ(*ColorForIntegratedDepth(color, depth_t), 3u);
    EXPECT_EQ(*ColorForIntegratedDepth(color, 4 * 33'333'333LL), 4u);
    EXPECT_FALSE(ColorForIntegratedDepth(color, -1).has_value());
}

}  // namespace
}  // namespace vantage
