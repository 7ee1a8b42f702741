#include "services/inspection/core/inspection.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "common/status_macros.h"
#include "common/stopwatch.h"
#include "nlohmann/json.hpp"

namespace inkcell::inspection {
namespace {

nlohmann::json RegionJson(const RegionMetrics& r) {
  return {{"coverage", r.coverage},
          {"overflow_of_ink", r.overflow_of_ink},
          {"overflow_of_groove", r.overflow_of_groove},
          {"groove_px", r.groove_px},
          {"ink_px", r.ink_px},
          {"covered_px", r.covered_px},
          {"missed_px", r.missed_px},
          {"overflow_px", r.overflow_px}};
}

// m &= with inside `box` (where m may be set; it must be clear outside).
void AndInto(Mask& m, const Mask& with, const PixelBox& box) {
  for (int y = box.y0; y < box.y0 + box.height; ++y) {
    const std::size_t row = static_cast<std::size_t>(y) * m.width;
    for (int x = box.x0; x < box.x0 + box.width; ++x) {
      m.data[row + x] = m.data[row + x] && with.data[row + x];
    }
  }
}

// The part of `m` inside `box`, as a box-sized mask.
Mask Crop(const Mask& m, const PixelBox& box) {
  Mask c = MakeMask(box.width, box.height);
  for (int y = 0; y < box.height; ++y) {
    const std::uint8_t* row =
        m.data.data() + static_cast<std::size_t>(y + box.y0) * m.width + box.x0;
    std::copy(row, row + box.width, c.data.begin() + static_cast<std::size_t>(y) * box.width);
  }
  return c;
}

GreyImage MaskFraction(const Mask& m) {
  GreyImage g{m.width, m.height, std::vector<float>(m.data.size())};
  for (std::size_t i = 0; i < m.data.size(); ++i) g.data[i] = m.data[i] ? 1.0f : 0.0f;
  return g;
}

}  // namespace

InspectionOptions InspectionOptions::ForRecipe(const Recipe& recipe) {
  InspectionOptions o;
  o.thresholds.min_coverage = recipe.min_coverage;
  o.thresholds.max_overflow = recipe.max_overflow;
  o.groove.groove_width_mm = recipe.groove_width_mm;
  o.groove.ball_radius_mm = recipe.nominal_radius_mm();
  return o;
}

absl::Status InspectionOptions::Validate() const {
  INKCELL_RETURN_IF_ERROR(registration.Validate());
  INKCELL_RETURN_IF_ERROR(ball.Validate());
  INKCELL_RETURN_IF_ERROR(groove.Validate());
  INKCELL_RETURN_IF_ERROR(ink.Validate());
  INKCELL_RETURN_IF_ERROR(onnx.Validate());
  if (!(thresholds.min_coverage >= 0 && thresholds.min_coverage <= 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("thresholds.min_coverage ", thresholds.min_coverage, " not in [0, 1]"));
  }
  if (!(thresholds.max_overflow >= 0 && thresholds.max_overflow <= 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("thresholds.max_overflow ", thresholds.max_overflow, " not in [0, 1]"));
  }
  return absl::OkStatus();
}

absl::StatusOr<InspectionResult> Inspect(const Photo& before, const Photo& after,
                                         const InspectionOptions& o, const Mask* polar) {
  INKCELL_RETURN_IF_ERROR(o.Validate());
  if (absl::Status s = before.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("before: ", s.message()));
  }
  if (absl::Status s = after.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("after: ", s.message()));
  }
  if (before.width != after.width || before.height != after.height) {
    return absl::InvalidArgumentError(absl::StrCat("image sizes differ: before ", before.width,
                                                   " x ", before.height, ", after ", after.width,
                                                   " x ", after.height));
  }
  if (polar != nullptr && (polar->width != before.width || polar->height != before.height)) {
    return absl::InvalidArgumentError(absl::StrCat("polar mask is ", polar->width, " x ",
                                                   polar->height, ", images are ", before.width,
                                                   " x ", before.height));
  }
  InspectionResult r;
  auto t = Clock::now();
  auto lap = [&](const char* step) {
    const auto now = Clock::now();
    r.timings_ms.emplace_back(step, MillisecondsBetween(t, now));
    t = now;
  };
  const auto t_start = t;
  const GreyImage gb = ToGrey(before), ga = ToGrey(after);
  lap("grey");
  // The ball first: the warp resamples only its bounding box.
  INKCELL_ASSIGN_OR_RETURN(r.ball, FindBall(gb, o.ball));
  lap("ball");
  const PixelBox ball_box{r.ball.box_x0, r.ball.box_y0, r.ball.box_width, r.ball.box_height};
  INKCELL_ASSIGN_OR_RETURN(r.registration, RegisterImages(gb, ga, o.registration));
  lap("register");
  Mask valid;
  // The segmentation works in the box grown by 2 pixels (segmentation.cc); a few more spare.
  constexpr int kPad = 4;
  const PixelBox warp_box{ball_box.x0 - kPad, ball_box.y0 - kPad, ball_box.width + 2 * kPad,
                          ball_box.height + 2 * kPad};
  const GreyImage ga_w = WarpToBefore(ga, r.registration, &valid, &warp_box);
  r.inspected = r.ball.roi;  // inside the ball's box
  AndInto(r.inspected, valid, ball_box);
  lap("warp");
  if (o.model_path.empty()) {
    INKCELL_ASSIGN_OR_RETURN(GrooveSegmentation grooves, SegmentGrooves(gb, r.ball, o.groove));
    lap("grooves");
    INKCELL_ASSIGN_OR_RETURN(InkSegmentation ink,
                             SegmentInk(gb, ga_w, valid, r.ball, grooves, o.ink));
    lap("ink");
    r.groove = std::move(grooves.mask);
    r.fraction_box = grooves.box;
    r.groove_fraction = std::move(grooves.fraction);
    r.ink = std::move(ink.mask);
    r.ink_fraction = std::move(ink.fraction);
    r.covered_fraction = std::move(ink.covered);
    r.ink_stats = ink.stats;
  } else {
    r.segmentation = "onnx";
    INKCELL_ASSIGN_OR_RETURN(OnnxSegmenter seg, OnnxSegmenter::Load(o.model_path, o.onnx));
    INKCELL_ASSIGN_OR_RETURN(r.groove, seg.Segment(before, OnnxSegmenter::kGroove));
    lap("grooves");
    const Photo after_w = WarpPhotoToBefore(after, r.registration);
    INKCELL_ASSIGN_OR_RETURN(r.ink, seg.Segment(after_w, OnnxSegmenter::kInk));
    lap("ink");
  }
  if (r.segmentation != "onnx") {
    // The classical masks are clear outside the grooves' box (which holds the ball's).
    AndInto(r.groove, r.inspected, r.fraction_box);
    AndInto(r.ink, r.inspected, r.fraction_box);
  } else {
    r.fraction_box = PixelBox{0, 0, before.width, before.height};
    AndInto(r.groove, r.inspected, r.fraction_box);
    AndInto(r.ink, r.inspected, r.fraction_box);
    r.groove_fraction = MaskFraction(r.groove);
    r.ink_fraction = MaskFraction(r.ink);
    r.covered_fraction = r.groove_fraction;
    for (std::size_t i = 0; i < r.covered_fraction.data.size(); ++i) {
      r.covered_fraction.data[i] = std::min(r.covered_fraction.data[i], r.ink_fraction.data[i]);
    }
  }
  // The fractions are 0 outside their box, which holds the inspected disc: count inside it.
  const Mask inspected_box = Crop(r.inspected, r.fraction_box);
  Mask polar_box;
  if (polar != nullptr) polar_box = Crop(*polar, r.fraction_box);
  r.metrics = ComputeMetrics(r.groove_fraction, r.ink_fraction, &r.covered_fraction,
                             inspected_box, polar != nullptr ? &polar_box : nullptr,
                             o.thresholds);
  lap("metrics");
  r.timings_ms.emplace_back("total", MillisecondsSince(t_start));
  return r;
}

std::string InspectionReportJson(const InspectionResult& r) {
  const InspectionMetrics& m = r.metrics;
  const Registration& g = r.registration;
  nlohmann::json H = nlohmann::json::array();
  for (int i = 0; i < 3; ++i) {
    H.push_back({g.H_after_before(i, 0), g.H_after_before(i, 1), g.H_after_before(i, 2)});
  }
  nlohmann::json timings = nlohmann::json::object();
  for (const auto& [k, v] : r.timings_ms) timings[k] = v;
  nlohmann::json j = {
      {"coverage", m.all.coverage},
      {"overflow_of_ink", m.all.overflow_of_ink},
      {"overflow_of_groove", m.all.overflow_of_groove},
      {"pass", m.pass},
      {"verdict", m.verdict},
      {"thresholds",
       {{"min_coverage", m.thresholds.min_coverage}, {"max_overflow", m.thresholds.max_overflow}}},
      {"pixels", RegionJson(m.all)},
      {"registration",
       {{"method", g.method},
        {"correlation", g.correlation},
        {"residual", g.residual},
        {"shift_px", {g.shift_x_px, g.shift_y_px}},
        {"rotation_deg", g.rotation_deg},
        {"scale", g.scale},
        {"pyramid_levels", g.levels},
        {"finest_level", g.finest_level},
        {"H_after_before", H}}},
      {"ball",
       {{"centre_px", {r.ball.centre_x_px, r.ball.centre_y_px}},
        {"radius_px", r.ball.radius_px},
        {"inspected_radius_px", r.ball.roi_radius_px}}},
      {"ink_match",
       {{"gain", r.ink_stats.gain},
        {"offset", r.ink_stats.offset},
        {"ink_level", r.ink_stats.ink_level},
        {"local_gain", {r.ink_stats.local_gain_min, r.ink_stats.local_gain_max}}}},
      {"segmentation", r.segmentation},
      {"timings_ms", timings}};
  if (m.has_regions) {
    j["regions"] = {{"polar", RegionJson(m.polar)}, {"elsewhere", RegionJson(m.elsewhere)}};
  }
  return j.dump(2) + "\n";
}

}  // namespace inkcell::inspection
