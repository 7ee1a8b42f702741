#include "sim/render/renderer.h"

#include "gtest/gtest.h"
#include "sim/render/looks.h"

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

// Every look renders, deterministically; the truth does not depend on the look (except where a
// holder hides the ball), and each look changes the image.
TEST(RendererTest, LooksChangeTheImageNotTheTruth) {
  const BallModel ball = BallFromPattern(sim::GroovePattern::kPaper);
  const InkPath perfect = PathFromCircles(ball);
  auto studio = RenderPair(ball, perfect, Small());
  ASSERT_TRUE(studio.ok());
  for (const std::string& name : LookNames()) {
    absl::StatusOr<PairOptions> o = WithLook(name, Small(), ball.radius_mm);
    ASSERT_TRUE(o.ok()) << name;
    auto a = RenderPair(ball, perfect, *o);
    auto b = RenderPair(ball, perfect, *o);
    ASSERT_TRUE(a.ok() && b.ok()) << name << ": " << a.status();
    EXPECT_EQ(a->after.data, b->after.data) << name;
    if (name != "studio") {  // the ink's looks change the after image, the others both
      EXPECT_TRUE(a->after.data != studio->after.data || a->before.data != studio->before.data)
          << name;
    }
    if (name == "holder") {
      // The finger hides part of the ball: fewer true groove pixels, the same disc.
      EXPECT_LT(inspection::CountSet(a->groove), inspection::CountSet(studio->groove)) << name;
      EXPECT_NEAR(a->truth.radius_px, studio->truth.radius_px, 1e-9);
    } else {
      EXPECT_EQ(a->groove.data, studio->groove.data) << name;
      EXPECT_EQ(a->ink.data, studio->ink.data) << name;
    }
  }
  EXPECT_FALSE(WithLook("neon", Small(), ball.radius_mm).ok());
  // Random looks are valid and seeded.
  for (std::uint64_t s = 1; s <= 5; ++s) {
    const PairOptions r = WithRandomLook(s, Small(), ball.radius_mm);
    EXPECT_TRUE(r.Validate().ok()) << s << ": " << r.Validate();
    EXPECT_EQ(WithRandomLook(s, Small(), ball.radius_mm).look.background_rgb,
              r.look.background_rgb);
  }
}

// A re-seated ball: the after image is no homography of the before one, the truth stays in the
// before pose; a soft groove edge keeps the physical edge in the truth.
TEST(RendererTest, ReseatAndSoftEdges) {
  const BallModel ball = BallFromPattern(sim::GroovePattern::kPaper);
  const InkPath perfect = PathFromCircles(ball);
  PairOptions o = Small();
  auto still = RenderPair(ball, perfect, o);
  o.after_reseat_deg = 1.0;
  auto moved = RenderPair(ball, perfect, o);
  ASSERT_TRUE(still.ok() && moved.ok());
  EXPECT_NE(still->after.data, moved->after.data);
  EXPECT_EQ(still->ink.data, moved->ink.data);
  EXPECT_EQ(still->before.data, moved->before.data);
  PairOptions soft = Small();
  soft.look.groove_edge_soft_mm = 1.5;
  auto s = RenderPair(ball, perfect, soft);
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s->groove.data, still->groove.data);
  EXPECT_NE(s->before.data, still->before.data);
}

TEST(RendererTest, SensorOptionsAreValidated) {
  const BallModel ball = BallFromPattern(sim::GroovePattern::kPaper);
  const InkPath perfect = PathFromCircles(ball);
  auto bad = [&](auto edit, const char* field) {
    PairOptions o = Small();
    edit(o);
    auto r = RenderPair(ball, perfect, o);
    ASSERT_FALSE(r.ok()) << field;
    EXPECT_NE(std::string(r.status().message()).find(field), std::string::npos) << r.status();
  };
  bad([](PairOptions& o) { o.look.sensor.jpeg_quality = 101; }, "jpeg_quality");
  bad([](PairOptions& o) { o.look.sensor.vignetting = 2; }, "vignetting");
  bad([](PairOptions& o) { o.look.sensor.defocus_sigma_px = -1; }, "defocus_sigma_px");
  bad([](PairOptions& o) { o.look.extra_lights.resize(3); }, "extra_lights");
  bad([](PairOptions& o) { o.look.ink_rgb.x() = 1.5; }, "colours");
  bad([](PairOptions& o) { o.after_reseat_deg = 90; }, "after_reseat_deg");
  bad(
      [](PairOptions& o) {
        o.look.bit_depth = 16;
        o.look.sensor.jpeg_quality = 80;
      },
      "bit_depth");
}

}  // namespace
}  // namespace inkcell::render
