// The inspection stage across the looks of real stations (sim/render/looks.h): every named look
// and a set of random held-out looks (seeds the segmenter was not trained on), judged by the
// shipped network and by the classical segmentation against the renderer's truth, and the pairs
// the stage must refuse. 480 × 360 images (grooves ≈ 11 px wide) keep it to seconds; the table
// of truth vs measured per look goes to the test log.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <numbers>
#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "gtest/gtest.h"
#include "services/inspection/core/inspection.h"
#include "services/inspection/core/refusal.h"
#include "sim/render/looks.h"
#include "sim/render/renderer.h"

namespace inkcell::inspection {
namespace {

constexpr int kLookWidth = 480, kLookHeight = 360;

// The bound each look is judged within today (|measured − truth| of coverage and of the ink's
// overflow, fractions): 1 pp where that is met; elsewhere the measured error with a little
// margin, so the table cannot get worse unnoticed. A holder in front of the ball is found where
// it crosses the outline and left out of the inspected disc (it was judged groove and ink:
// 86.6 % for 78.5 %). Grooves whose mask is not of the recipe's width are refused
// (groove_width): soft, rounded groove edges (the mask ends where the groove is half dark,
// inside its physical edge: soft-edge was judged 20.3 % overflow for none, random-0 19.4 %) and
// random-2's two-colour ball whose neutral panels were partly judged groove (30.6 % for 94.2 %).
// random-1's light grey holder on a light gradient is found against the backdrop next to it (it
// was not found: 68.3 % for 80.9 %, ≈ 5 % of the disc outside the truth's) and its pink ink no
// longer takes the white ink's registration (1.7 px off).
// 5.6 mm ink in a 6 mm groove is refused (ink_edge_unresolved): its 0.24 px bare strips along the
// groove edges hide in the covered part's tolerance (a groove-edge pixel counts as covered when
// its 3 × 3 neighbourhood is 75 % darkened, InkOptions::covered_tolerance; it read 99.1 % for
// 94.2 %), but the edges are darkened 0.90 as much as the centres (ink filling the groove:
// 0.97-1.01, JPEG + blur 0.93; InkOptions::min_edge_darkening).
// random-1's pink ink on a brown ball is refused (ink_edge_unresolved) instead of read as 17.7 %
// overflow for none: the ink darkens the grooves only in green − min, where a pixel half pink,
// half brown reads as fully inked (the pink's smallest channel is green, the brown's blue), so
// the judged ink was a pixel wider than the groove along every edge. A half-inked pixel reads
// 1.00 of the way to the ink there (0.88 on the panels); on every other look 0.50-0.54
// (InkChannelOptions::max_mix_share 0.75). White and blue ink and JPEG + blur are within 1 pp:
// the white ink's pair is registered without the neutral part of the images, the blue ink judged
// in the red channel and the JPEG in the luma (ink_channel.h).
struct LookBound {
  const char* name;
  double coverage, overflow;
  const char* refusal = nullptr;  ///< the refusal code the pair must get; null: judged
};
constexpr LookBound kClassicalBounds[] = {
    {"studio", 0.01, 0.01},
    {"light", 0.01, 0.01},
    {"grey-textured", 0.01, 0.01},
    {"gradient", 0.01, 0.01},
    {"brown", 0.01, 0.01},
    {"ring-light", 0.01, 0.01},
    {"three-lights", 0.01, 0.01},
    {"reseat", 0.01, 0.01},
    {"two-colour", 0.015, 0.01},
    {"holder", 0.01, 0.01},
    // 1.12 pp since the renderer's streak is the blur's length (the old kernel rounded the
    // streak's ends to whole pixels: 1.5 px at 30° drew a 3 px box; it read 0.97 pp).
    {"jpeg-blur", 0.012, 0.01},
    {"soft-edge", 0, 0, "groove_width"},
    {"white-ink", 0.01, 0.01},
    {"blue-ink", 0.01, 0.01},
    {"light/5.6mm", 0, 0, "ink_edge_unresolved"},
    {"soft-edge/5.6mm", 0, 0, "groove_width"},
    {"random-0", 0, 0, "groove_width"},
    {"random-1", 0, 0, "ink_edge_unresolved"},
    {"random-2", 0, 0, "groove_width"},
};
struct LookPair {
  std::string name;
  render::RenderedPair pair;
};

render::PairOptions BasePair(std::uint64_t seed) {
  render::PairOptions o;
  o.camera.width = kLookWidth;
  o.camera.height = kLookHeight;
  o.seed = seed;
  o.after_shift_x_px = 5;
  o.after_shift_y_px = -3;
  o.after_roll_deg = 0.8;
  o.after_brightness = 1.08;
  return o;
}

// A path 1 mm off the grooves with a 4 mm pen and a missed stretch (coverage < 100 %, some
// overflow), or the 5.6 mm ink in a 6 mm groove (no wicking), centred.
render::InkPath LookPath(const render::BallModel& ball, bool narrow_ink) {
  render::InkPath p = render::PathFromCircles(ball);
  if (!narrow_ink) {
    render::OffsetPath(&p, ball.radius_mm, 1.0);
    render::MissStretch(&p, 200, 120);
  }
  return p;
}

LookPair RenderLook(const std::string& name, const render::PairOptions& o, bool narrow_ink) {
  const render::BallModel ball = render::BallFromPattern(sim::GroovePattern::kPaper);
  render::PairOptions opt = o;
  opt.ink.pen_width_mm = narrow_ink ? 5.6 : 4.0;
  opt.ink.wick_into_groove = !narrow_ink;
  absl::StatusOr<render::RenderedPair> p =
      render::RenderPair(ball, LookPath(ball, narrow_ink), opt);
  EXPECT_TRUE(p.ok()) << name << ": " << p.status();
  return LookPair{name, p.ok() ? *std::move(p) : render::RenderedPair{}};
}

std::vector<LookPair>& AllLooks() {
  static std::vector<LookPair> looks = [] {
    std::vector<LookPair> v;
    const double R = render::BallFromPattern(sim::GroovePattern::kPaper).radius_mm;
    // INKCELL_LOOKS (a comma-separated list of names, for working on some looks): only those.
    const char* only = std::getenv("INKCELL_LOOKS");
    auto wanted = [&](const std::string& name) {
      return only == nullptr ||
             ("," + std::string(only) + ",").find("," + name + ",") != std::string::npos;
    };
    for (const std::string& name : render::LookNames()) {
      if (!wanted(name)) continue;
      absl::StatusOr<render::PairOptions> o = render::WithLook(name, BasePair(3), R);
      EXPECT_TRUE(o.ok()) << o.status();
      if (o.ok()) v.push_back(RenderLook(name, *o, false));
    }
    // The cases: 5.6 mm ink in a 6 mm groove, on a light backdrop and with soft edges.
    for (const char* name : {"light", "soft-edge"}) {
      if (!wanted(std::string(name) + "/5.6mm")) continue;
      v.push_back(
          RenderLook(std::string(name) + "/5.6mm", *render::WithLook(name, BasePair(4), R), true));
    }
    // Held-out random looks (the training data drew its looks from other seeds).
    for (std::uint64_t s = 0; s < 3; ++s) {
      if (!wanted("random-" + std::to_string(s))) continue;
      v.push_back(RenderLook("random-" + std::to_string(s),
                             render::WithRandomLook(900000001 + s, BasePair(10 + s), R),
                             s % 3 == 2));
    }
    return v;
  }();
  return looks;
}

bool ShippedModelPresent() { return std::ifstream(INKCELL_SHIPPED_SEGMENTER).good(); }

struct Judged {
  bool ok = false;
  double coverage = 0, overflow = 0;
  std::string why;
  double registration_px = 0;  ///< worst distance from the true motion on the inspected disc
  std::string channel;         ///< the grey form the ink was judged in (classical)
  double groove_share = 0;     ///< judged groove area / inspected disc
  /// Share of the inspected disc outside the truth's (holder pixels, and the outline fit's
  /// difference along the rim).
  double outside_truth = 0;
  std::string refusal;  ///< the refusal's code when refused
  double occluded = 0;  ///< the share of the inspected disc taken for something in front
};

// How far the registration is from the camera's true motion (TrueHomography; a re-seated ball
// moves besides, so there it is not zero): the worst of 16 points on the inspected disc's rim.
double RegistrationError(const render::RenderedPair& p, const InspectionResult& r) {
  const Eigen::Matrix3d T = render::TrueHomography(p.before_camera, p.after_camera);
  double worst = 0;
  for (int i = 0; i < 16; ++i) {
    const double a = i * std::numbers::pi / 8;
    const Eigen::Vector3d x(r.ball.centre_x_px + r.ball.roi_radius_px * std::cos(a),
                            r.ball.centre_y_px + r.ball.roi_radius_px * std::sin(a), 1);
    const Eigen::Vector3d e = r.registration.H_after_before * x, t = T * x;
    worst = std::max(worst, (e.hnormalized() - t.hnormalized()).norm());
  }
  return worst;
}

Judged Judge(const render::RenderedPair& p, bool network) {
  InspectionOptions o;
  if (network) o.model_path = INKCELL_SHIPPED_SEGMENTER;
  absl::StatusOr<InspectionResult> r = Inspect(p.before, p.after, o);
  if (!r.ok()) {
    Judged j{false, 0, 0, std::string(r.status().message()), 0, "", 0, 0, ""};
    if (std::optional<Refusal> why = RefusalOf(r.status())) j.refusal = RefusalCode(*why);
    return j;
  }
  Judged j{true, r->metrics.all.coverage, r->metrics.all.overflow_of_ink, "", 0, "", 0, 0, ""};
  j.registration_px = RegistrationError(p, *r);
  j.channel = r->ink_stats.channel;
  const double inspected = std::max<double>(1, CountSet(r->inspected));
  j.groove_share = r->metrics.all.groove_px / inspected;
  double outside = 0;
  for (std::size_t i = 0; i < p.roi.data.size(); ++i)
    outside += r->inspected.data[i] && !p.roi.data[i];
  j.outside_truth = outside / inspected;
  j.occluded = r->occluded_share;
  return j;
}

TEST(InspectionLooksTest, EveryLookIsJudgedNearTheTruth) {
  const bool network = ShippedModelPresent();
  // reg.px: the classical registration's error (RegistrationError); channel: the grey form the
  // classical ink was judged in; groove: its groove area's share of the inspected disc;
  // outside: the share of the inspected disc outside the truth's (a holder's pixels judged);
  // occl.: the share of it taken for something in front of the ball and left out.
  std::printf("%-22s %8s %8s %8s | %8s %8s %8s | %7s %-9s %6s %7s %6s\n", "look", "truth",
              "network", "classic", "ovf.true", "ovf.net", "ovf.cls", "reg.px", "channel", "groove",
              "outside", "occl.");
  int net_within_1pp = 0, net_judged = 0, net_refused = 0;
  double worst_net = 0;
  for (const LookPair& l : AllLooks()) {
    const auto& t = l.pair.truth.roi;
    const Judged c = Judge(l.pair, false);
    const Judged n =
        network ? Judge(l.pair, true) : Judged{false, 0, 0, "no shipped model", 0, "", 0, 0, ""};
    std::printf(
        "%-22s %7.2f%% %7.2f%% %7.2f%% | %7.2f%% %7.2f%% %7.2f%% | %7.2f %-9s %5.1f%% %6.2f%% "
        "%5.1f%% %s%s\n",
        l.name.c_str(), 100 * t.coverage, 100 * n.coverage, 100 * c.coverage,
        100 * t.overflow_of_ink, 100 * n.overflow, 100 * c.overflow, c.registration_px,
        c.channel.c_str(), 100 * c.groove_share, 100 * c.outside_truth, 100 * c.occluded,
        n.ok ? "" : ("network: " + n.why).c_str(), c.ok ? "" : (" classical: " + c.why).c_str());
    // The ball is found on every pair, whatever the backdrop, and each is judged within its
    // bound.
    const LookBound* bound = nullptr;
    for (const LookBound& b : kClassicalBounds) bound = l.name == b.name ? &b : bound;
    ASSERT_NE(bound, nullptr) << l.name << " has no bound";
    if (bound->refusal != nullptr) {
      // A pair the classical path would judge wrong is refused, with its code.
      EXPECT_FALSE(c.ok) << l.name << " judged " << c.coverage << ", " << c.overflow;
      EXPECT_EQ(c.refusal, bound->refusal) << l.name << ": " << c.why;
    } else {
      EXPECT_TRUE(c.ok) << l.name << ": " << c.why;
      EXPECT_NEAR(c.coverage, t.coverage, bound->coverage) << l.name;
      EXPECT_NEAR(c.overflow, t.overflow_of_ink, bound->overflow) << l.name;
    }
    // The holder is no part of the inspected disc (it was judged groove and ink).
    if (l.name == "holder") {
      EXPECT_LT(c.outside_truth, 0.01);
    }
    if (!network) continue;
    // The network's grooves are held to the recipe's width too: it judges the pair or refuses it
    // for that.
    EXPECT_TRUE(n.ok || n.refusal == "groove_width") << l.name << ": " << n.why;
    net_refused += !n.ok;
    if (!n.ok) continue;
    ++net_judged;
    const double err =
        std::max(std::abs(n.coverage - t.coverage), std::abs(n.overflow - t.overflow_of_ink));
    worst_net = std::max(worst_net, err);
    net_within_1pp += err <= 0.01;
  }
  std::printf(
      "network: %d of %d pairs judged within 1 pp (coverage and overflow), worst %.2f pp; %d "
      "refused (groove_width)\n",
      net_within_1pp, net_judged, 100 * worst_net, net_refused);
  // The shipped network is not yet within the bounds (its card, segmenter.json, keeps
  // it from judging by default): only that it judges every pair or refuses it for the grooves'
  // width is asserted here.
  if (!network) GTEST_SKIP() << "no shipped model at " << INKCELL_SHIPPED_SEGMENTER;
}

// Soft groove shoulders with the camera's focal length (InspectionOptions::camera_focal_px,
// groove_edge.h): the looks the default refuses for the grooves' width are judged on grooves
// widened to the recipe's width on the ball. What that gets right: the physical groove's area
// (within 1.5 % of the truth's; the mask that was refused held 79 % of it). What it does not yet:
// the ink's edge on a shoulder reads 0.05-0.1 px (480 × 360) outside the truth's, and a bare
// strip under a pixel wide there is not seen, so coverage and overflow are within 3 pp, not 1
// (hence off by default; issue 16). A two-colour ball whose panels were partly taken for groove
// stays refused (its chords across are no band's), and so is a sharp groove judged against a
// wider recipe (no shoulder darkens the band the widening adds). A sharp look is unchanged.
TEST(InspectionLooksTest, SoftShouldersAreWidenedToTheRecipesWidthWithTheCamerasFocalLength) {
  struct Expect {
    const char* name;
    double coverage, overflow, groove_area;  ///< bounds (fractions); 0: refused
    const char* refusal = nullptr;
  };
  // random-0's mask (behind a holder) reads 3.4 % more groove than the truth's, and its coverage
  // 3.10 pp low (2.95 before the renderer's streak became the blur's true length).
  constexpr Expect kSoft[] = {{"soft-edge", 0.03, 0.03, 0.015},
                              {"soft-edge/5.6mm", 0.03, 0.03, 0.015},
                              {"random-0", 0.035, 0.03, 0.04},
                              {"random-2", 0, 0, 0, "groove_width"},
                              {"studio", 0.01, 0.01, 0.01}};
  std::printf("%-16s %8s %8s | %8s %8s | %8s %8s %6s %s %s %s\n", "look", "truth", "measured",
              "ovf.true", "ovf.meas", "groove", "g.truth", "+mm", "edge", "shoulder", "blur");
  for (const LookPair& l : AllLooks()) {
    const Expect* e = nullptr;
    for (const Expect& k : kSoft) e = l.name == k.name ? &k : e;
    if (e == nullptr) continue;
    InspectionOptions o;
    o.camera_focal_px = l.pair.before_camera.fx;
    absl::StatusOr<InspectionResult> r = Inspect(l.pair.before, l.pair.after, o);
    if (e->refusal != nullptr) {
      ASSERT_FALSE(r.ok()) << l.name;
      ASSERT_TRUE(RefusalOf(r.status()).has_value()) << r.status();
      EXPECT_EQ(RefusalCode(*RefusalOf(r.status())), e->refusal) << r.status();
      EXPECT_TRUE(absl::StrContains(r.status().message(), "no bands of one width")) << r.status();
      std::printf("%-16s refused: %s\n", l.name.c_str(), std::string(r.status().message()).c_str());
      continue;
    }
    ASSERT_TRUE(r.ok()) << l.name << ": " << r.status();
    // The physical groove's area: the judged fractions against the truth's pixels.
    double truth_px = 0, judged_px = 0;
    const PixelBox& b = r->fraction_box;
    for (int y = 0; y < b.height; ++y) {
      for (int x = 0; x < b.width; ++x) {
        if (!r->inspected.at(x + b.x0, y + b.y0)) continue;
        truth_px += l.pair.groove.at(x + b.x0, y + b.y0);
        judged_px += r->groove_fraction.at(x, y);
      }
    }
    const auto& t = l.pair.truth.roi;
    std::printf("%-16s %7.2f%% %7.2f%% | %7.2f%% %7.2f%% | %8.0f %8.0f %6.3f %s %.3f %.3f\n",
                l.name.c_str(), 100 * t.coverage, 100 * r->metrics.all.coverage,
                100 * t.overflow_of_ink, 100 * r->metrics.all.overflow_of_ink, judged_px, truth_px,
                r->groove_widened_mm, r->groove_edge.c_str(), r->shoulder_darkening,
                r->blur_darkening);
    EXPECT_NEAR(r->metrics.all.coverage, t.coverage, e->coverage) << l.name;
    EXPECT_NEAR(r->metrics.all.overflow_of_ink, t.overflow_of_ink, e->overflow) << l.name;
    EXPECT_NEAR(judged_px, truth_px, e->groove_area * truth_px) << l.name;
    if (l.name == "studio") {
      EXPECT_EQ(r->groove_edge, "observed");
      EXPECT_EQ(r->groove_widened_mm, 0);
    } else {
      EXPECT_EQ(r->groove_edge, "recipe_width") << l.name;
      // The refused mask was 0.77-0.79 of the recipe's width: 0.6-0.7 mm a side.
      EXPECT_GT(r->groove_widened_mm, 0.4) << l.name;
      EXPECT_GT(r->shoulder_darkening, o.min_shoulder_darkening) << l.name;
    }
  }
  // A sharp groove judged against a recipe 1.5 mm wider: the band the widening adds is panel.
  for (const LookPair& l : AllLooks()) {
    if (l.name != "studio") continue;
    InspectionOptions o;
    o.camera_focal_px = l.pair.before_camera.fx;
    o.groove.groove_width_mm = 7.5;
    absl::StatusOr<InspectionResult> r = Inspect(l.pair.before, l.pair.after, o);
    ASSERT_FALSE(r.ok());
    ASSERT_TRUE(RefusalOf(r.status()).has_value()) << r.status();
    EXPECT_EQ(RefusalCode(*RefusalOf(r.status())), "groove_width");
    EXPECT_TRUE(absl::StrContains(r.status().message(), "not darkened like a shoulder"))
        << r.status();
    // Without the focal length the refusal says what would judge it.
    o.camera_focal_px = 0;
    r = Inspect(l.pair.before, l.pair.after, o);
    ASSERT_FALSE(r.ok());
    EXPECT_TRUE(absl::StrContains(r.status().message(), "--focal-px")) << r.status();
  }
}

// The ink-edge check on its own: the 5.6 mm ink in a 6 mm groove is refused with the ratio it
// measured, and the pair it refuses is one the coverage reads wrong (with the check off,
// min_edge_darkening = 0, it is judged nearly full); ink that fills the groove on the same
// backdrop passes it, with its ratio recorded; a threshold outside [0, 1) is refused. And a
// pink ink whose only darkening form reads a half-inked pixel as ink is refused too.
TEST(InspectionLooksTest, AnInkWhoseEdgeCannotBePlacedIsRefused) {
  const render::BallModel ball = render::BallFromPattern(sim::GroovePattern::kPaper);
  const double R = ball.radius_mm;
  const LookPair narrow =
      RenderLook("light/5.6mm", *render::WithLook("light", BasePair(4), R), true);
  const LookPair full = RenderLook("light", *render::WithLook("light", BasePair(3), R), false);
  InspectionOptions o;
  absl::StatusOr<InspectionResult> r = Inspect(narrow.pair.before, narrow.pair.after, o);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kFailedPrecondition);
  ASSERT_TRUE(RefusalOf(r.status()).has_value()) << r.status();
  EXPECT_EQ(RefusalCode(*RefusalOf(r.status())), "ink_edge_unresolved");
  EXPECT_TRUE(absl::StrContains(r.status().message(), "at least 0.915")) << r.status();

  o.ink.min_edge_darkening = 0;  // off: judged, and wrongly (the bare strips hide)
  r = Inspect(narrow.pair.before, narrow.pair.after, o);
  ASSERT_TRUE(r.ok()) << r.status();
  const double truth = narrow.pair.truth.roi.coverage;
  EXPECT_GT(r->metrics.all.coverage, truth + 0.03) << "truth " << truth;
  EXPECT_EQ(r->ink_stats.edge_darkening, 0);  // not measured

  o = InspectionOptions{};
  r = Inspect(full.pair.before, full.pair.after, o);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_GE(r->ink_stats.edge_darkening, o.ink.min_edge_darkening);
  EXPECT_LT(r->ink_stats.edge_darkening, 1.1);

  for (double bad : {1.0, -0.1, std::nan("")}) {
    o.ink.min_edge_darkening = bad;
    r = Inspect(full.pair.before, full.pair.after, o);
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << bad;
    EXPECT_TRUE(absl::StrContains(r.status().message(), "min_edge_darkening")) << r.status();
  }

  // The other way the ink's edge is lost: random-1's pink ink darkens its brown ball's grooves
  // only in green − min, where a half-inked pixel reads as ink. Refused, naming the form; with
  // the check off (max_mix_share = 1) it reads its overflow more than 10 pp above none.
  const LookPair pink =
      RenderLook("random-1", render::WithRandomLook(900000002, BasePair(11), R), false);
  o = InspectionOptions{};
  r = Inspect(pink.pair.before, pink.pair.after, o);
  ASSERT_FALSE(r.ok());
  ASSERT_TRUE(RefusalOf(r.status()).has_value()) << r.status();
  EXPECT_EQ(RefusalCode(*RefusalOf(r.status())), "ink_edge_unresolved");
  EXPECT_TRUE(absl::StrContains(r.status().message(), "only in green-min")) << r.status();
  o.ink_channel.max_mix_share = 1;
  r = Inspect(pink.pair.before, pink.pair.after, o);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->ink_stats.channel, "green-min");
  EXPECT_GT(r->metrics.all.overflow_of_ink, pink.pair.truth.roi.overflow_of_ink + 0.10);
  for (double bad : {0.4, 1.5, std::nan("")}) {
    o.ink_channel.max_mix_share = bad;
    r = Inspect(pink.pair.before, pink.pair.after, o);
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << bad;
    EXPECT_TRUE(absl::StrContains(r.status().message(), "max_mix_share")) << r.status();
  }
}

TEST(InspectionLooksTest, UnjudgeablePairsAreRefusedWithTheirCode) {
  const render::BallModel ball = render::BallFromPattern(sim::GroovePattern::kPaper);
  const render::InkPath path = render::PathFromCircles(ball);
  auto refusal = [&](const Photo& b, const Photo& a) -> std::string {
    absl::StatusOr<InspectionResult> r = Inspect(b, a, InspectionOptions{});
    if (r.ok()) return "judged";
    std::optional<Refusal> why = RefusalOf(r.status());
    EXPECT_EQ(r.status().code(), absl::StatusCode::kFailedPrecondition) << r.status();
    return why ? RefusalCode(*why)
               : std::string("not a refusal: ") + std::string(r.status().message());
  };
  const render::PairOptions base = BasePair(7);
  // No ball: an empty backdrop (with its sensor noise).
  {
    render::PairOptions o = base;
    o.camera.ball_fraction = 0.75;
    absl::StatusOr<render::RenderedPair> p = render::RenderPair(ball, path, o);
    ASSERT_TRUE(p.ok());
    Photo empty = p->before;
    for (std::size_t i = 0; i < empty.data.size(); ++i) empty.data[i] = 200 + (i * 7919 % 5);
    EXPECT_EQ(refusal(empty, empty), "ball_not_found");
  }
  // Too blurred for 11 px grooves.
  {
    render::PairOptions o = base;
    o.look.sensor.defocus_sigma_px = 6;
    absl::StatusOr<render::RenderedPair> p = render::RenderPair(ball, path, o);
    ASSERT_TRUE(p.ok());
    EXPECT_EQ(refusal(p->before, p->after), "too_blurred");
  }
  // An after image 4x over-exposed: the panels' red and green channels saturate.
  {
    render::PairOptions o = base;
    o.after_exposure = 4;
    absl::StatusOr<render::RenderedPair> p = render::RenderPair(ball, path, o);
    ASSERT_TRUE(p.ok());
    EXPECT_EQ(refusal(p->before, p->after), "exposure");
  }
  // An ink 0.75 of the groove's colour: it changes the grooves, but too little to tell ink from
  // groove in any grey form.
  {
    render::PairOptions o = base;
    o.look.ink_rgb = 0.75 * o.look.groove_rgb;
    absl::StatusOr<render::RenderedPair> p = render::RenderPair(ball, path, o);
    ASSERT_TRUE(p.ok());
    EXPECT_EQ(refusal(p->before, p->after), "low_contrast");
  }
  // A ball whose inking stopped early (here: never began, or only 150 mm of ink) changes a few
  // groove samples by noise and stray ink: it is judged, and its coverage says it is not inked
  // (a crashed execution's ball was refused low_contrast for 2.4-2.8 % of changed samples).
  for (double inked_mm : {0.0, 150.0}) {
    render::InkPath some = path;
    MissStretch(&some, inked_mm, 1e6);
    absl::StatusOr<render::RenderedPair> p = render::RenderPair(ball, some, base);
    ASSERT_TRUE(p.ok());
    absl::StatusOr<InspectionResult> r = Inspect(p->before, p->after, InspectionOptions{});
    ASSERT_TRUE(r.ok()) << inked_mm << " mm: " << r.status();
    EXPECT_LT(r->metrics.all.coverage, 0.05) << inked_mm << " mm";
    InspectionOptions strict;  // the refusal as it was: any share, any change
    strict.ink_channel.min_refused_share = 0;
    strict.ink_channel.min_darkening_ratio = 10;
    absl::StatusOr<InspectionResult> s = Inspect(p->before, p->after, strict);
    std::printf("inked %.0f mm: coverage %.4f; refusing at any share: %s\n", inked_mm,
                r->metrics.all.coverage,
                s.ok() ? "judged" : std::string(s.status().message()).c_str());
    // The case is the one the old refusal got wrong (else this test could not fail).
    if (inked_mm == 0) {
      EXPECT_FALSE(s.ok());
    }
  }
  // Another ball (12 panels, 15 % or 50 % smaller) in the after image is refused (its outline
  // is looked for at the before image's size).
  for (double fraction : {0.75 * 0.85, 0.75 * 0.5}) {
    render::PairOptions o = base;
    o.camera.ball_fraction = fraction;
    const render::BallModel other = render::BallFromPattern(sim::GroovePattern::kTwelvePanel);
    absl::StatusOr<render::RenderedPair> p = render::RenderPair(other, path, o);
    absl::StatusOr<render::RenderedPair> q = render::RenderPair(ball, path, base);
    ASSERT_TRUE(p.ok() && q.ok());
    const std::string why = refusal(q->before, p->after);
    std::printf("another ball at %.2f of the image: %s\n", fraction, why.c_str());
    EXPECT_NE(why, "judged") << fraction;
  }
  // A wide holder in front of the ball hides 73 % of the inspected disc: too little of
  // the ball is left to judge.
  {
    render::PairOptions o = base;
    o.look.background_rgb = Eigen::Vector3d(0.70, 0.70, 0.72);
    o.look.holder = render::HolderInFront(render::MakeCamera(o.camera, ball.radius_mm),
                                          ball.radius_mm, 0.0, -0.3, 0.45);
    absl::StatusOr<render::RenderedPair> p = render::RenderPair(ball, path, o);
    ASSERT_TRUE(p.ok());
    absl::StatusOr<InspectionResult> r = Inspect(p->before, p->after, InspectionOptions{});
    const double disc = std::numbers::pi * std::pow(0.92 * p->truth.radius_px, 2);
    std::printf("a holder 0.9 ball radii wide (hides %.1f %% of the disc): %s\n",
                100 * (1 - CountSet(p->roi) / disc),
                r.ok() ? "judged" : std::string(r.status().message()).c_str());
    EXPECT_EQ(refusal(p->before, p->after), "too_little_overlap");
  }
  // The ball half out of the picture.
  {
    render::PairOptions o = base;
    render::Camera cam = render::MakeCamera(o.camera, ball.radius_mm);
    cam.cx += 160;
    absl::StatusOr<render::RenderedView> v =
        render::RenderView(ball, cam, nullptr, o.ink, o.look, 1, 0, true);
    ASSERT_TRUE(v.ok());
    EXPECT_EQ(refusal(v->image, v->image), "ball_out_of_view");
  }
}

// The scan's grooves through the camera (groove_model.h): the camera model's pose is off by
// 0.9° and 2.2 mm (a calibration's and a seat's error) and is fitted to the grooves the classical
// segmentation finds; the ink is then judged against the projected physical band, each pixel's
// groove part at its own level in the before image (a soft shoulder is groove, lighter than the
// floor). Measured: the pose within 0.05-0.20° and 0.1-0.9 mm of the truth; the sharp looks
// within 0.5 pp (studio 81.59 % for 81.38 %, overflow 0), soft-edge 81.70 % with 2.69 % overflow
// (the default path refuses it, --focal-px reads 82.01 / 2.44), random-0 76.66 % / 1.27 % for
// 77.94 / 0. The ink-edge check, read on the physical band, refuses 5.6 mm ink in soft grooves
// (the default path: groove_width; the widening read it 96.96 % for 94.18) and also jpeg-blur
// and the two-colour ball (edge ratios 0.84-0.89, judged within 1 pp on the observed mask).
// Another ball's grooves are refused (random-2's two-colour panels taken for groove: 31 % of
// the scan's grooves are bands in the image).
TEST(InspectionLooksTest, TheScansGroovesThroughTheCameraGiveTheBallsPose) {
  const render::BallModel ball = render::BallFromPattern(sim::GroovePattern::kPaper);
  std::printf("%-16s %8s %8s | %8s %8s | %7s %7s | %7s %6s %6s %5s\n", "look", "truth", "measured",
              "ovf.true", "ovf.meas", "err.deg", "err.mm", "fit.deg", "shift", "rms.px", "seen");
  int judged = 0;
  for (const LookPair& l : AllLooks()) {
    InspectionOptions o;
    o.groove_model = render::GrooveModelOf(ball);
    const CameraModel truth = render::CameraModelOf(l.pair.before_camera);
    CameraModel c = truth;
    c.T_C_B.linear() = Eigen::AngleAxisd(0.9 * std::numbers::pi / 180,
                                         Eigen::Vector3d(0.6, -0.5, 0.62).normalized())
                           .toRotationMatrix() *
                       c.T_C_B.linear();
    c.T_C_B.translation() += Eigen::Vector3d(1.2, -0.8, 1.6);
    o.camera = c;
    const auto& t = l.pair.truth.roi;
    absl::StatusOr<InspectionResult> r = Inspect(l.pair.before, l.pair.after, o);
    if (!r.ok()) {
      std::printf("%-16s %7.2f%% %8s | %7.2f%% %8s | %s\n", l.name.c_str(), 100 * t.coverage, "-",
                  100 * t.overflow_of_ink, "-", std::string(r.status().message()).c_str());
      const std::optional<Refusal> why = RefusalOf(r.status());
      if (l.name == "random-2") {
        EXPECT_EQ(why, Refusal::kGrooveModel) << r.status();
      } else {
        EXPECT_EQ(why, Refusal::kInkEdgeUnresolved) << l.name << ": " << r.status();
        for (const char* judged_here : {"studio", "soft-edge", "random-0", "holder", "reseat"}) {
          EXPECT_NE(l.name, judged_here) << r.status();
        }
      }
      continue;
    }
    ++judged;
    EXPECT_EQ(r->groove_edge, "scan_model");
    const GroovePose& p = *r->groove_pose;
    const double err_deg =
        Eigen::AngleAxisd(p.camera.T_C_B.linear() * truth.T_C_B.linear().transpose()).angle() *
        180 / std::numbers::pi;
    const double err_mm = (p.camera.T_C_B.translation() - truth.T_C_B.translation()).norm();
    std::printf("%-16s %7.2f%% %7.2f%% | %7.2f%% %7.2f%% | %7.3f %7.2f | %7.3f %6.2f %6.2f %5.2f\n",
                l.name.c_str(), 100 * t.coverage, 100 * r->metrics.all.coverage,
                100 * t.overflow_of_ink, 100 * r->metrics.all.overflow_of_ink, err_deg, err_mm,
                p.rotation_deg, p.shift_mm, p.rms_px, p.seen_share);
    EXPECT_LT(err_deg, 0.25) << l.name;
    EXPECT_LT(err_mm, 1.0) << l.name;
    const bool soft = l.name == "soft-edge" || l.name == "random-0";
    EXPECT_NEAR(r->metrics.all.coverage, t.coverage, soft ? 0.015 : 0.006) << l.name;
    EXPECT_LT(r->metrics.all.overflow_of_ink, t.overflow_of_ink + (soft ? 0.03 : 0.005)) << l.name;
  }
  if (std::getenv("INKCELL_LOOKS") == nullptr) {
    EXPECT_EQ(judged, 13);
  }
}

}  // namespace
}  // namespace inkcell::inspection
