#include "sim/render/renderer.h"

#include "gtest/gtest.h"

namespace inkcell::render {
namespace {

PairOptions Small() {
  PairOptions o;
  o.camera.width = 200;
  o.camera.height = 150;
  o.look.supersample = 1;
  return o;
}

TEST(RendererTest, DeterministicAndTruthFollowsThePath) {
  const BallModel ball = BallFromPattern(sim::GroovePattern::kPaper);
  const InkPath perfect = PathFromCircles(ball);
  auto a = RenderPair(ball, perfect, Small());
  auto b = RenderPair(ball, perfect, Small());
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->after.data, b->after.data);
  EXPECT_GT(a->truth.roi.groove_px, 200.0);
  // A 3 mm pen wicks across the 6 mm channel: the perfect path covers it all, no overflow.
  EXPECT_GT(a->truth.roi.coverage, 0.99);
  EXPECT_LT(a->truth.roi.overflow_of_ink, 0.01);
  // Sideways by half a groove width: still covered (wicking), overflow appears.
  InkPath off = perfect;
  OffsetPath(&off, ball.radius_mm, 3.0);
  auto o = RenderPair(ball, off, Small());
  ASSERT_TRUE(o.ok());
  EXPECT_GT(o->truth.roi.overflow_of_ink, 0.1);
  // A missed stretch lowers coverage.
  InkPath miss = perfect;
  MissStretch(&miss, 300, 250);
  auto m = RenderPair(ball, miss, Small());
  ASSERT_TRUE(m.ok());
  EXPECT_LT(m->truth.roi.coverage, 0.98);
  // Bad options name the field.
  PairOptions bad = Small();
  bad.ink.pen_width_mm = -1;
  auto r = RenderPair(ball, perfect, bad);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(std::string(r.status().message()).find("pen_width_mm"), std::string::npos);
}

}  // namespace
}  // namespace inkcell::render
