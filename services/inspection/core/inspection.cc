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

void AndInto(Mask& m, const Mask& with) {
  for (std::size_t i = 0; i < m.data.size(); ++i) m.data[i] = m.data[i] && with.data[i];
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
  INKCELL_ASSIGN_OR_RETURN(r.registration, RegisterImages(gb, ga, o.registration));
  lap("register");
  Mask valid;
  const GreyImage ga_w = WarpToBefore(ga, r.registration, &valid);
  lap("warp");
  INKCELL_ASSIGN_OR_RETURN(r.ball, FindBall(gb, o.ball));
  r.inspected = r.ball.roi;
  AndInto(r.inspected, valid);
  lap("ball");
  if (o.model_path.empty()) {
    INKCELL_ASSIGN_OR_RETURN(GrooveSegmentation grooves, SegmentGrooves(gb, r.ball, o.groove));
    lap("grooves");
    INKCELL_ASSIGN_OR_RETURN(InkSegmentation ink,
                             SegmentInk(gb, ga_w, valid, r.ball, grooves, o.ink));
    lap("ink");
    r.groove = std::move(grooves.mask);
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
  AndInto(r.groove, r.inspected);
  AndInto(r.ink, r.inspected);
  if (r.segmentation == "onnx") {
    r.groove_fraction = MaskFraction(r.groove);
    r.ink_fraction = MaskFraction(r.ink);
    r.covered_fraction = r.groove_fraction;
    for (std::size_t i = 0; i < r.covered_fraction.data.size(); ++i) {
      r.covered_fraction.data[i] = std::min(r.covered_fraction.data[i], r.ink_fraction.data[i]);
    }
  }
  r.metrics = ComputeMetrics(r.groove_fraction, r.ink_fraction, &r.covered_fraction, r.inspected,
                             polar, o.thresholds);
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
