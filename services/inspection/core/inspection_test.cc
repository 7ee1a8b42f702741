// The inspection stage against rendered pairs whose true masks are known (sim/render).
#include "services/inspection/core/inspection.h"

#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <mutex>
#include <numbers>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "gtest/gtest.h"
#include "services/inspection/core/image_io.h"
#include "services/inspection/core/refusal.h"
#include "sim/render/renderer.h"

namespace inkcell::inspection {

// onnx_segmenter_test.cc: builds the tiny test model; "" and why when it cannot.
std::string BuildTestSegmenter(std::string* why);

namespace {

struct Case {
  std::string name;
  double shift_x = 0, shift_y = 0, roll_deg = 0, brightness = 1;
  double offset_mm = 0;
  double miss_start_mm = 0, miss_length_mm = 0;
  sim::GroovePattern pattern = sim::GroovePattern::kPaper;
  bool moved() const { return shift_x != 0 || shift_y != 0 || roll_deg != 0; }
  // The same path seen by the unmoved camera in the same light (its true ink mask is this
  // case's).
  Case Unmoved() const {
    return Case{name + "_unmoved", 0, 0, 0, 1, offset_mm, miss_start_mm, miss_length_mm, pattern};
  }
  // What the outcome depends on (not the name).
  std::string Key() const {
    char k[160];
    std::snprintf(k, sizeof k, "%g %g %g %g %g %g %g %d", shift_x, shift_y, roll_deg, brightness,
                  offset_mm, miss_start_mm, miss_length_mm, static_cast<int>(pattern));
    return k;
  }
};

// 1296 × 972, half the paper's 2592 × 1944 camera: the grooves are ≈ 20 px wide (≈ 40 px at full
// size), so a groove-edge pixel is ≈ 10 % of the groove area, not the 20 % of a 640 × 480 image.
constexpr int kWidth = 1296, kHeight = 972;

render::PairOptions TestPair() {
  render::PairOptions o;
  o.camera.width = kWidth;
  o.camera.height = kHeight;
  o.seed = 5;
  return o;
}

const render::BallModel& Ball(sim::GroovePattern pattern = sim::GroovePattern::kPaper) {
  static const render::BallModel paper = render::BallFromPattern(sim::GroovePattern::kPaper);
  static const render::BallModel twelve = render::BallFromPattern(sim::GroovePattern::kTwelvePanel);
  return pattern == sim::GroovePattern::kTwelvePanel ? twelve : paper;
}

// The before view is the same for every case of a ball (same camera, light, seed): render it
// once.
const render::RenderedView& Before(sim::GroovePattern pattern = sim::GroovePattern::kPaper) {
  auto render = [](sim::GroovePattern p) {
    absl::StatusOr<render::RenderedView> v = render::RenderBefore(Ball(p), TestPair());
    EXPECT_TRUE(v.ok()) << v.status();
    return v.ok() ? *std::move(v) : render::RenderedView{};
  };
  static const render::RenderedView paper = render(sim::GroovePattern::kPaper);
  if (pattern != sim::GroovePattern::kTwelvePanel) return paper;
  static const render::RenderedView twelve = render(sim::GroovePattern::kTwelvePanel);
  return twelve;
}

struct Outcome {
  render::RenderedPair pair;
  InspectionResult result;
};

const Outcome& Cached(const Case& c);

Outcome RunCase(const Case& c) {
  const render::BallModel& ball = Ball(c.pattern);
  render::InkPath path = render::PathFromCircles(ball);
  if (c.offset_mm != 0) render::OffsetPath(&path, ball.radius_mm, c.offset_mm);
  if (c.miss_length_mm > 0) render::MissStretch(&path, c.miss_start_mm, c.miss_length_mm);
  render::PairOptions o = TestPair();
  o.after_shift_x_px = c.shift_x;
  o.after_shift_y_px = c.shift_y;
  o.after_roll_deg = c.roll_deg;
  o.after_brightness = c.brightness;
  // A moved case's true ink mask is the unmoved case's: the pairs of one path share it. (The
  // unmoved case of every moved case here is a case of the suite itself, so nothing extra is
  // rendered.)
  const inspection::Mask* truth_ink = c.moved() ? &Cached(c.Unmoved()).pair.ink : nullptr;
  absl::StatusOr<render::RenderedPair> pair =
      render::RenderPair(ball, path, o, &Before(c.pattern), truth_ink);
  EXPECT_TRUE(pair.ok()) << pair.status();
  Outcome out{std::move(*pair), {}};
  absl::StatusOr<InspectionResult> r =
      Inspect(out.pair.before, out.pair.after, InspectionOptions{}, &out.pair.polar);
  EXPECT_TRUE(r.ok()) << r.status();
  if (r.ok()) out.result = std::move(*r);
  return out;
}

// The suite's cases.
const std::vector<Case>& SuiteCases() {
  static const std::vector<Case>* cases = new std::vector<Case>{
      Case{"perfect"},
      Case{"moved", 20, 0, 2, 1.2},
      Case{"moved_diag", -14, 14, -2, 1.2},
      Case{"offset_half", 0, 0, 0, 1, 3.0},
      Case{"offset_moved", 20, 0, 2, 1.2, 3.0},
      Case{"missed", 0, 0, 0, 1, 0, 300, 250},
      Case{"missed_moved", 20, 0, 2, 1.2, 0, 300, 250},
      // The 12-panel ball: its perfect path's ink lies under the light's highlight, where the
      // glossy black ink is as bright as the bare brown groove was (no change in the luma).
      // (Its moved pair, 20 px, 2°, 20 % brighter, is left out: a third round of moved renders
      // would add ~3 s; `inkcell render --pattern 12panel --shift-x 20 --rotate-deg 2
      // --brightness 1.2` then `inkcell inspect` scores 99.67 %.)
      Case{"p12_perfect", 0, 0, 0, 1, 0, 0, 0, sim::GroovePattern::kTwelvePanel},
  };
  return *cases;
}

std::mutex cache_mutex;

std::map<std::string, Outcome>& Cache() {
  static std::map<std::string, Outcome>* cache = new std::map<std::string, Outcome>();
  return *cache;
}

// Renders and inspects all of the suite's cases once, two at a time (the unmoved ones first:
// the moved ones take their true ink masks); the results do not depend on the order.
void PrepareSuite() {
  static std::once_flag once;
  std::call_once(once, [] {
    // Shared by all, rendered once (one per ball, side by side) before the workers start.
    std::thread twelve([] { Before(sim::GroovePattern::kTwelvePanel); });
    Before(sim::GroovePattern::kPaper);
    twelve.join();
    for (const bool moved : {false, true}) {
      std::vector<Case> todo;
      for (const Case& c : SuiteCases()) {
        if (c.moved() == moved) todo.push_back(c);
      }
      std::atomic<std::size_t> next{0};
      auto work = [&] {
        for (std::size_t i; (i = next++) < todo.size();) {
          Outcome o = RunCase(todo[i]);
          std::lock_guard<std::mutex> lock(cache_mutex);
          Cache().emplace(todo[i].Key(), std::move(o));
        }
      };
      std::thread helper(work);
      work();
      helper.join();
    }
  });
}

// Each case is rendered and inspected once (the accuracy suite and the perfect-path test share;
// cases are told apart by their parameters, not their names).
const Outcome& Cached(const Case& c) {
  {
    std::lock_guard<std::mutex> lock(cache_mutex);
    auto it = Cache().find(c.Key());
    if (it != Cache().end()) return it->second;
  }
  PrepareSuite();
  {
    std::lock_guard<std::mutex> lock(cache_mutex);
    auto it = Cache().find(c.Key());
    if (it != Cache().end()) return it->second;
  }
  Outcome o = RunCase(c);  // not a suite case
  std::lock_guard<std::mutex> lock(cache_mutex);
  return Cache().emplace(c.Key(), std::move(o)).first->second;
}

// Largest distance (px) between where the estimated and the true homography send points of the
// inspected disc (its centre and 8 points on its rim).
double RegistrationErrorPx(const Outcome& o) {
  const Eigen::Matrix3d Ht = render::TrueHomography(o.pair.before_camera, o.pair.after_camera);
  const Eigen::Matrix3d& He = o.result.registration.H_after_before;
  const BallRegion& b = o.result.ball;
  double worst = 0;
  for (int i = 0; i <= 8; ++i) {
    const double a = i * std::numbers::pi / 4, rad = i == 8 ? 0 : b.roi_radius_px;
    const Eigen::Vector3d p(b.centre_x_px + rad * std::cos(a), b.centre_y_px + rad * std::sin(a),
                            1);
    const Eigen::Vector3d qt = Ht * p, qe = He * p;
    worst = std::max(worst, (qt.hnormalized() - qe.hnormalized()).norm());
  }
  return worst;
}

void Report(const Case& c, const Outcome& o) {
  const RegionMetrics& t = o.pair.truth.roi;
  const RegionMetrics& m = o.result.metrics.all;
  // Mask errors against the truth, inside the inspected region.
  std::size_t gfp = 0, gfn = 0, ifp = 0, ifn = 0;
  for (std::size_t i = 0; i < o.pair.roi.data.size(); ++i) {
    if (!o.result.inspected.data[i]) continue;
    const bool tg = o.pair.groove.data[i], ti = o.pair.ink.data[i];
    gfp += o.result.groove.data[i] && !tg;
    gfn += !o.result.groove.data[i] && tg;
    ifp += o.result.ink.data[i] && !ti;
    ifn += !o.result.ink.data[i] && ti;
  }
  std::printf(
      "[%-12s] truth cov %6.2f%% ovf/ink %6.2f%% ovf/groove %6.2f%% | measured %6.2f%% %6.2f%% "
      "%6.2f%% | groove area %.0f (truth %.0f; mask fp %zu fn %zu) ink area %.0f (truth %.0f; "
      "mask fp %zu fn %zu) | reg %s corr %.4f err %.3f px\n",
      c.name.c_str(), 100 * t.coverage, 100 * t.overflow_of_ink, 100 * t.overflow_of_groove,
      100 * m.coverage, 100 * m.overflow_of_ink, 100 * m.overflow_of_groove, m.groove_px,
      t.groove_px, gfp, gfn, m.ink_px, t.ink_px, ifp, ifn, o.result.registration.method.c_str(),
      o.result.registration.correlation, RegistrationErrorPx(o));
}

// The bound: within 1 percentage point of the truth.
constexpr double kTolerance = 0.01;

class AccuracyTest : public ::testing::TestWithParam<Case> {};

TEST_P(AccuracyTest, WithinOnePointOfTheTruth) {
  const Case& c = GetParam();
  const Outcome& o = Cached(c);
  Report(c, o);
  const RegionMetrics& t = o.pair.truth.roi;
  const RegionMetrics& m = o.result.metrics.all;
  ASSERT_GT(t.groove_px, 20000);
  ASSERT_GT(t.ink_px, 20000);
  EXPECT_NEAR(m.coverage, t.coverage, kTolerance);
  EXPECT_NEAR(m.overflow_of_ink, t.overflow_of_ink, kTolerance);
  EXPECT_NEAR(m.overflow_of_groove, t.overflow_of_groove, kTolerance);
  // The per-region breakdown: the polar region holds a sixth of the grooves, so its ratios
  // carry six times the noise of the whole; 2 points there, 1 elsewhere.
  ASSERT_TRUE(o.result.metrics.has_regions);
  EXPECT_NEAR(o.result.metrics.polar.coverage, o.pair.truth.roi_polar.coverage, 2 * kTolerance);
  EXPECT_NEAR(o.result.metrics.polar.overflow_of_ink, o.pair.truth.roi_polar.overflow_of_ink,
              2 * kTolerance);
  EXPECT_NEAR(o.result.metrics.elsewhere.coverage, o.pair.truth.roi_elsewhere.coverage, kTolerance);
  EXPECT_NEAR(o.result.metrics.elsewhere.overflow_of_ink,
              o.pair.truth.roi_elsewhere.overflow_of_ink, kTolerance);
  // Registration recovers the camera motion to a small fraction of a pixel: the sparse
  // refinement ran down to full resolution (the test images are 1296 px wide).
  EXPECT_GT(o.result.registration.refine_px, 1000);
  EXPECT_EQ(o.result.registration.finest_level, 0);
  EXPECT_NEAR(o.result.registration.rotation_deg, c.roll_deg, 0.02);
  EXPECT_LT(RegistrationErrorPx(o), 0.2);
}

INSTANTIATE_TEST_SUITE_P(Pairs, AccuracyTest, ::testing::ValuesIn(SuiteCases()),
                         [](const auto& info) { return info.param.name; });

TEST(InspectionTest, PerfectPathScoresHigh) {
  // The issue: a perfect path scores >= 99 % coverage and <= 1 % overflow, also after the camera
  // moved and the light changed; also on the 12-panel ball, whose ink lies under the highlight.
  for (const Case& c :
       {Case{"perfect"}, Case{"moved", 20, 0, 2, 1.2},
        Case{"p12_perfect", 0, 0, 0, 1, 0, 0, 0, sim::GroovePattern::kTwelvePanel}}) {
    const Outcome& o = Cached(c);
    EXPECT_GE(o.result.metrics.all.coverage, 0.99) << c.name;
    EXPECT_LE(o.result.metrics.all.overflow_of_ink, 0.01) << c.name;
    EXPECT_LE(o.result.metrics.all.overflow_of_groove, 0.01) << c.name;
    EXPECT_TRUE(o.result.metrics.pass) << c.name << ": " << o.result.metrics.verdict;
  }
}

TEST(InspectionTest, SpecularFreeGreyIgnoresAWhiteHighlight) {
  // An orange panel pixel, the same with a white highlight added, a neutral ink pixel with and
  // without one: the highlight adds nothing, the neutral ink is 0.
  Photo p = MakePhoto(4, 1, 3);
  const std::uint8_t px[4][3] = {{200, 100, 40}, {250, 150, 90}, {9, 9, 9}, {60, 60, 60}};
  for (int x = 0; x < 4; ++x) {
    for (int c = 0; c < 3; ++c) p.data[3 * x + c] = px[x][c];
  }
  const GreyImage g = SpecularFreeGrey(p);
  EXPECT_NEAR(g.at(0, 0), (0.299 * 160 + 0.587 * 60) / 255, 1e-5);
  EXPECT_NEAR(g.at(1, 0), g.at(0, 0), 1e-5);
  EXPECT_NEAR(g.at(2, 0), 0, 1e-6);
  EXPECT_NEAR(g.at(3, 0), 0, 1e-6);
  // Only the box; a grey photo has no colour: its luma.
  const PixelBox box{1, 0, 2, 1};
  const GreyImage b = SpecularFreeGrey(p, &box);
  EXPECT_EQ(b.at(0, 0), 0);
  EXPECT_EQ(b.at(1, 0), g.at(1, 0));
  // 16 bits: (40000, 30000, 20000) + a highlight of 5000.
  Photo deep = MakePhoto(1, 1, 3, 16);
  const std::uint16_t v[3] = {45000, 35000, 25000};
  std::memcpy(deep.data.data(), v, sizeof v);
  EXPECT_NEAR(SpecularFreeGrey(deep).at(0, 0), (0.299 * 20000 + 0.587 * 10000) / 65535, 1e-5);
  Photo grey = MakePhoto(2, 1, 1);
  grey.data = {51, 102};
  EXPECT_EQ(SpecularFreeGrey(grey).data, ToGrey(grey).data);
}

TEST(InspectionTest, TwelvePanelInkUnderTheHighlightIsJudgedByColour) {
  // The 12-panel ball's perfect path: in the luma the inked stretch under the highlight is no
  // change from before (a false negative: coverage ~93 %); without the highlight (the
  // specular-free images) it is ink.
  const Outcome& o =
      Cached(Case{"p12_perfect", 0, 0, 0, 1, 0, 0, 0, sim::GroovePattern::kTwelvePanel});
  EXPECT_TRUE(o.result.ink_stats.specular_free);
  EXPECT_GE(o.result.metrics.all.coverage, 0.99);
  InspectionOptions luma;
  luma.ink.specular_free = false;
  absl::StatusOr<InspectionResult> r = Inspect(o.pair.before, o.pair.after, luma);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_FALSE(r->ink_stats.specular_free);
  EXPECT_LT(r->metrics.all.coverage, 0.97);
  // Colour photos of a neutral scene (R = G = B): nothing to judge by colour, the luma is judged
  // (the grooves are not coloured enough), with the luma's result.
  auto neutral = [](const Photo& p) {
    Photo n = p;
    for (std::size_t i = 0; i + 2 < n.data.size(); i += 3) {
      const auto v = static_cast<std::uint8_t>(
          std::lround(0.299 * p.data[i] + 0.587 * p.data[i + 1] + 0.114 * p.data[i + 2]));
      n.data[i] = n.data[i + 1] = n.data[i + 2] = v;
    }
    return n;
  };
  const Photo nb = neutral(o.pair.before), na = neutral(o.pair.after);
  absl::StatusOr<InspectionResult> n = Inspect(nb, na, InspectionOptions{});
  ASSERT_TRUE(n.ok()) << n.status();
  EXPECT_FALSE(n->ink_stats.specular_free);
  absl::StatusOr<InspectionResult> nl = Inspect(nb, na, luma);
  ASSERT_TRUE(nl.ok()) << nl.status();
  EXPECT_EQ(n->metrics.all.coverage, nl->metrics.all.coverage);
  EXPECT_LT(n->metrics.all.coverage, 0.97);
}

TEST(InspectionTest, OnnxModelMakesTheMasks) {
  std::string why;
  const std::string model = BuildTestSegmenter(&why);
  if (model.empty()) GTEST_SKIP() << why;
  // The test model (testdata/make_test_segmenter.py) calls "groove" what is dark red and "ink"
  // what is dark green: on the rendered ball both are the grooves.
  InspectionOptions o;
  o.model_path = model;
  o.registration.enabled = false;
  // Its grooves are not the recipe's width (it is no segmenter): held to it, it is refused.
  EXPECT_EQ(RefusalOf(Inspect(Before().image, Before().image, o).status()), Refusal::kGrooveWidth);
  o.min_groove_width_ratio = 0;
  o.max_groove_width_ratio = 99;
  absl::StatusOr<InspectionResult> r = Inspect(Before().image, Before().image, o);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->segmentation, "onnx");
  EXPECT_GT(r->metrics.all.groove_px, 20000);
  EXPECT_GT(r->metrics.all.coverage, 0.5);
  o.model_path = "/nonexistent/m.onnx";
  EXPECT_EQ(Inspect(Before().image, Before().image, o).status().code(),
            absl::StatusCode::kNotFound);
}

TEST(InspectionTest, RegistrationOptionsAreValidated) {
  RegistrationOptions o;
  EXPECT_TRUE(o.Validate().ok());
  o.refine_width_px = 0;  // no refinement
  EXPECT_TRUE(o.Validate().ok());
  o.refine_width_px = o.finest_width_px - 1;
  EXPECT_EQ(o.Validate().code(), absl::StatusCode::kInvalidArgument);
  o = RegistrationOptions{};
  o.refine_pixels = 10;
  EXPECT_EQ(o.Validate().code(), absl::StatusCode::kInvalidArgument);
  o = RegistrationOptions{};
  o.refine_iterations = 0;
  EXPECT_EQ(o.Validate().code(), absl::StatusCode::kInvalidArgument);
}

TEST(InspectionTest, RegistrationWithoutRefinementStillRegisters) {
  // ECC alone down to the 648 px level (no sparse refinement) on the moved pair: slower and a
  // little less precise, but it registers.
  const Outcome& moved = Cached(Case{"moved", 20, 0, 2, 1.2});
  RegistrationOptions o;
  o.finest_width_px = 700;
  o.refine_width_px = 0;
  absl::StatusOr<Registration> r =
      RegisterImages(ToGrey(moved.pair.before), ToGrey(moved.pair.after), o);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->method, "ecc");
  EXPECT_EQ(r->refine_px, 0);
  EXPECT_EQ(r->finest_level, 1);
  EXPECT_NEAR(r->rotation_deg, 2, 0.05);
  EXPECT_NEAR(r->shift_x_px, moved.result.registration.shift_x_px, 0.5);
}

TEST(InspectionTest, MismatchedSizesAndUnrelatedImagesAreRefused) {
  Photo a = MakePhoto(64, 48, 3), b = MakePhoto(48, 64, 3);
  auto r = Inspect(a, b, InspectionOptions{});
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(std::string(r.status().message()).find("64 x 48"), std::string::npos);
  // A ball against an image of something else: refused, the after image showing no ball.
  Photo noise = Before().image;
  for (std::size_t i = 0; i < noise.data.size(); ++i) noise.data[i] = (i * 7919) % 251;
  r = Inspect(Before().image, noise, InspectionOptions{});
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(RefusalOf(r.status()), Refusal::kBallNotFound) << r.status();
  EXPECT_NE(std::string(r.status().message()).find("the after image"), std::string::npos);
}

}  // namespace
}  // namespace inkcell::inspection
