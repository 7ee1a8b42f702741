// inkcell render --out PREFIX: synthetic before/after images of the simulator's ball with the
// true groove and ink masks (sim/render), from a perfect path, a plan or an execution's
// recorded feedback.
#include <cstdio>
#include <iostream>
#include <optional>

#include "absl/strings/str_cat.h"
#include "common/file_util.h"
#include "nlohmann/json.hpp"
#include "services/inspection/core/image_io.h"
#include "services/motion/core/cell.h"
#include "services/planning/core/plan_artifact.h"
#include "sim/render/execution_path.h"
#include "sim/render/renderer.h"
#include "sim/scan/scan_simulator.h"
#include "tools/inkcell/args.h"
#include "tools/inkcell/commands.h"

namespace inkcell::cli {
namespace {

int Fail(const absl::Status& s) { return cli::Fail("render", s); }

nlohmann::json RegionJson(const inspection::RegionMetrics& r) {
  return {{"coverage", r.coverage},
          {"overflow_of_ink", r.overflow_of_ink},
          {"overflow_of_groove", r.overflow_of_groove},
          {"groove_px", r.groove_px},
          {"ink_px", r.ink_px},
          {"covered_px", r.covered_px},
          {"overflow_px", r.overflow_px}};
}

}  // namespace

int RunRender(int argc, char** argv) {
  std::string out, pattern = "paper", truth_path, plan_path, feedback_path, cell_path;
  std::int64_t width = 640, height = 480, seed = 1, bits = 8;
  double offset = 0, miss_start = 0, miss_length = 0, shift_x = 0, shift_y = 0, roll = 0,
         brightness = 1, pen = 3.0, blob = 6.0;
  Args args(
      "inkcell render --out PREFIX [--pattern paper|8panel|12panel | --truth T.json] "
      "[--plan plan.json | --feedback f.csv] [options]",
      "Renders a before/after image pair of a grooved ball with the true masks: writes\n"
      "PREFIX.before.png, PREFIX.after.png, PREFIX.groove.png, PREFIX.ink.png (true masks in\n"
      "the before image), PREFIX.polar.png (within 30 deg of the poles) and PREFIX.truth.json\n"
      "(the true coverage and overflow). The ink follows the grooves perfectly unless --plan\n"
      "(curves as planned, mapped into the ball by the simulator's truth) or --feedback (a\n"
      "recorded execution or a traj.csv: columns t,q1..q7,valve by name; the pen tip by forward\n"
      "kinematics of the cell, into the ball through the turntable angle q7; needs --truth).");
  args.AddString("out", &out, "output prefix", /*required=*/true);
  args.AddString("pattern", &pattern, "groove pattern of the ball (without --truth)");
  args.AddString("truth", &truth_path, "simulator truth JSON (ball radius, pattern, pose T_S_B)");
  args.AddString("plan", &plan_path, "ink along this plan's curves (needs --truth)");
  args.AddString("feedback", &feedback_path,
                 "ink where this execution put the pen (needs --truth)");
  args.AddString("cell", &cell_path, "cell JSON for --feedback (default: the built-in cell)");
  args.AddInt("width", &width, "image width, px");
  args.AddInt("height", &height, "image height, px");
  args.AddInt("bits", &bits, "bits per sample: 8 or 16");
  args.AddInt("seed", &seed, "texture and noise seed");
  args.AddDouble("offset-mm", &offset, "move the path sideways by this much (mm)");
  args.AddDouble("miss-start-mm", &miss_start, "a missed stretch starts this far along the path");
  args.AddDouble("miss-length-mm", &miss_length, "length of the missed stretch (mm)");
  args.AddDouble("pen-mm", &pen, "pen (ink line) width, mm");
  args.AddDouble("blob-mm", &blob, "diameter of the blob where the pen stops, mm");
  args.AddDouble("shift-x", &shift_x, "after image: camera shift, px");
  args.AddDouble("shift-y", &shift_y, "after image: camera shift, px");
  args.AddDouble("rotate-deg", &roll, "after image: camera roll about the optical axis, deg");
  args.AddDouble("brightness", &brightness, "after image: light factor (1.2 = 20 % brighter)");
  if (int rc = args.Parse(argc, argv); rc >= 0) return rc;

  render::BallModel ball;
  Eigen::Isometry3d T_S_B = Eigen::Isometry3d::Identity();
  std::optional<sim::ScanTruth> truth;
  if (!truth_path.empty()) {
    absl::StatusOr<std::string> text = ReadFileToString(truth_path);
    if (!text.ok()) return Fail(text.status());
    absl::StatusOr<sim::ScanTruth> t = sim::TruthFromJson(*text);
    if (!t.ok())
      return Fail(absl::InvalidArgumentError(absl::StrCat(truth_path, ": ", t.status().message())));
    truth = *t;
    pattern = t->pattern;
    T_S_B = t->T_S_B;
  }
  absl::StatusOr<sim::GroovePattern> pat = sim::ParseGroovePattern(pattern);
  if (!pat.ok()) return Fail(pat.status());
  ball = truth ? render::BallFromPattern(*pat, truth->radius_mm, truth->groove_width_mm)
               : render::BallFromPattern(*pat);
  if ((!plan_path.empty() || !feedback_path.empty()) && !truth) {
    return Fail(absl::InvalidArgumentError("--plan and --feedback need --truth (the ball's pose)"));
  }
  if (!plan_path.empty() && !feedback_path.empty()) {
    return Fail(absl::InvalidArgumentError("give --plan or --feedback, not both"));
  }
  render::InkPath path;
  std::string source = "perfect";
  if (!plan_path.empty()) {
    // Rendering moves no robot: an incomplete plan is drawn too, to show what it would miss.
    absl::StatusOr<planning::PlanArtifact> plan =
        planning::ReadPlanArtifact(plan_path, {.allow_incomplete = true});
    if (!plan.ok()) return Fail(plan.status());
    std::vector<planning::InkCurve> curves = plan->curves;
    std::vector<planning::Transition> none;
    planning::TransformPlan(T_S_B.inverse(), &curves, &none);  // S → the true ball frame
    path = render::PathFromCurves(curves);
    source = "plan";
  } else if (!feedback_path.empty()) {
    absl::StatusOr<motion::Cell> cell = cell_path.empty()
                                            ? absl::StatusOr<motion::Cell>(motion::DefaultCell())
                                            : motion::LoadCell(cell_path);
    if (!cell.ok()) return Fail(cell.status());
    absl::StatusOr<render::InkPath> p =
        render::PathFromFeedbackCsv(feedback_path, *cell, T_S_B, ball.radius_mm, {});
    if (!p.ok()) return Fail(p.status());
    path = *p;
    source = "feedback";
  } else {
    path = render::PathFromCircles(ball);
  }
  if (offset != 0) render::OffsetPath(&path, ball.radius_mm, offset);
  if (miss_length > 0) render::MissStretch(&path, miss_start, miss_length);

  render::PairOptions o;
  o.camera.width = static_cast<int>(width);
  o.camera.height = static_cast<int>(height);
  o.look.bit_depth = static_cast<int>(bits);
  o.ink.pen_width_mm = pen;
  o.ink.blob_diameter_mm = blob;
  o.after_shift_x_px = shift_x;
  o.after_shift_y_px = shift_y;
  o.after_roll_deg = roll;
  o.after_brightness = brightness;
  o.seed = static_cast<std::uint64_t>(seed);
  absl::StatusOr<render::RenderedPair> pair = render::RenderPair(ball, path, o);
  if (!pair.ok()) return Fail(pair.status());
  const std::pair<std::string, const inspection::Photo*> photos[] = {{".before.png", &pair->before},
                                                                     {".after.png", &pair->after}};
  for (const auto& [suffix, p] : photos) {
    if (absl::Status s = inspection::WritePhoto(out + suffix, *p); !s.ok()) return Fail(s);
  }
  const std::pair<std::string, const inspection::Mask*> masks[] = {
      {".groove.png", &pair->groove}, {".ink.png", &pair->ink}, {".polar.png", &pair->polar}};
  for (const auto& [suffix, m] : masks) {
    if (absl::Status s = inspection::WritePhoto(out + suffix, inspection::MaskToPhoto(*m));
        !s.ok()) {
      return Fail(s);
    }
  }
  const render::PairTruth& t = pair->truth;
  std::size_t points = 0;
  for (const auto& s : path.strokes) points += s.size();
  nlohmann::json j = {
      {"source", source},
      {"pattern", pattern},
      {"strokes", path.strokes.size()},
      {"stroke_points", points},
      {"blobs", path.blobs.size()},
      {"image", {{"width", width}, {"height", height}, {"bits", bits}}},
      {"after_motion",
       {{"shift_px", {shift_x, shift_y}}, {"rotation_deg", roll}, {"brightness", brightness}}},
      {"ball_px", {{"centre", {t.centre_x_px, t.centre_y_px}}, {"radius", t.radius_px}}},
      {"truth",
       {{"visible", RegionJson(t.visible)},
        {"inspected", RegionJson(t.roi)},
        {"inspected_polar", RegionJson(t.roi_polar)},
        {"inspected_elsewhere", RegionJson(t.roi_elsewhere)}}},
      // The headline numbers, over the inspected disc (as `inkcell inspect` measures them).
      {"coverage", t.roi.coverage},
      {"overflow_of_ink", t.roi.overflow_of_ink},
      {"overflow_of_groove", t.roi.overflow_of_groove}};
  if (absl::Status s = WriteFileAtomic(out + ".truth.json", j.dump(2) + "\n"); !s.ok())
    return Fail(s);
  std::printf("render: %s path, true coverage %.2f %%, overflow %.2f %% of the ink -> %s.*\n",
              source.c_str(), 100 * t.roi.coverage, 100 * t.roi.overflow_of_ink, out.c_str());
  return 0;
}

}  // namespace inkcell::cli
