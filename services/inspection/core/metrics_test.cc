#include "services/inspection/core/metrics.h"

#include "gtest/gtest.h"

namespace inkcell::inspection {
namespace {

TEST(MetricsTest, CountsAndRatiosByHand) {
  // 10 × 10: groove = columns 2..5 (40 px), ink = columns 4..7 (40 px): 20 covered, 20 overflow.
  Mask g = MakeMask(10, 10), k = MakeMask(10, 10), all = MakeMask(10, 10), polar = MakeMask(10, 10);
  for (int y = 0; y < 10; ++y)
    for (int x = 0; x < 10; ++x) {
      g.Set(x, y, x >= 2 && x <= 5);
      k.Set(x, y, x >= 4 && x <= 7);
      all.Set(x, y, true);
      polar.Set(x, y, y < 5);
    }
  InspectionMetrics m = ComputeMetrics(g, k, all, &polar, {0.95, 0.05});
  EXPECT_EQ(m.all.groove_px, 40.0);
  EXPECT_EQ(m.all.covered_px, 20.0);
  EXPECT_EQ(m.all.overflow_px, 20.0);
  EXPECT_DOUBLE_EQ(m.all.coverage, 0.5);
  EXPECT_DOUBLE_EQ(m.all.overflow_of_ink, 0.5);
  EXPECT_DOUBLE_EQ(m.all.overflow_of_groove, 0.5);
  EXPECT_EQ(m.polar.groove_px, 20.0);
  EXPECT_EQ(m.elsewhere.groove_px, 20.0);
  EXPECT_FALSE(m.pass);
  EXPECT_NE(m.verdict.find("coverage"), std::string::npos);
  // Ink exactly on the groove passes.
  m = ComputeMetrics(g, g, all, nullptr, {0.95, 0.05});
  EXPECT_TRUE(m.pass) << m.verdict;
  EXPECT_DOUBLE_EQ(m.all.coverage, 1.0);
  // No groove at all fails.
  m = ComputeMetrics(MakeMask(10, 10), k, all, nullptr, {0.95, 0.05});
  EXPECT_FALSE(m.pass);
  // The overlay uses the four colours.
  GreyImage grey{10, 10, std::vector<float>(100, 0.5f)};
  Image o = RenderOverlay(grey, g, k, all, ComputeMetrics(g, k, all, nullptr, {}));
  EXPECT_EQ(o.width, 10);
}

}  // namespace
}  // namespace inkcell::inspection
