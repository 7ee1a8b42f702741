// inkcell render --out PREFIX: synthetic before/after images of the simulator's ball with the
// true groove and ink masks (sim/render), from a perfect path, a plan or an execution's
// recorded feedback.
#include <algorithm>
#include <cstdio>
#include <iostream>
#include <optional>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "common/command_line.h"
#include "common/file_util.h"
#include "nlohmann/json.hpp"
#include "services/inspection/core/image_io.h"
#include "services/motion/core/cell.h"
#include "services/planning/core/plan_artifact.h"
#include "sim/render/execution_path.h"
#include "sim/render/looks.h"
#include "sim/render/renderer.h"
#include "sim/render/segmenter_data.h"
#include "sim/scan/scan_simulator.h"
#include "tools/inkcell/cli_flags.h"
#include "tools/inkcell/commands.h"

ABSL_FLAG(std::string, truth, "", "simulator truth JSON (ball radius, pattern, pose T_S_B)");
ABSL_FLAG(std::string, feedback, "", "ink where this execution put the pen (needs --truth)");
ABSL_FLAG(std::int64_t, width, 640, "image width, px");
ABSL_FLAG(std::int64_t, height, 480, "image height, px");
ABSL_FLAG(std::int64_t, bits, 8, "bits per sample: 8 or 16");
ABSL_FLAG(double, offset_mm, 0, "move the path sideways by this much (mm)");
ABSL_FLAG(double, miss_start_mm, 0, "a missed stretch starts this far along the path");
ABSL_FLAG(double, miss_length_mm, 0, "length of the missed stretch (mm)");
ABSL_FLAG(double, pen_mm, 3.0, "pen (ink line) width, mm");
ABSL_FLAG(double, blob_mm, 6.0, "diameter of the blob where the pen stops, mm");
ABSL_FLAG(double, shift_x, 0, "after image: camera shift, px");
ABSL_FLAG(double, shift_y, 0, "after image: camera shift, px");
ABSL_FLAG(double, rotate_deg, 0, "after image: camera roll about the optical axis, deg");
ABSL_FLAG(double, brightness, 1, "after image: light factor (1.2 = 20 % brighter)");
ABSL_FLAG(double, exposure, 1, "after image: sensor gain factor (0.9 = 10 % darker)");
ABSL_FLAG(double, reseat_deg, 0, "after image: the ball re-seated, rotated by this much (deg)");
ABSL_FLAG(bool, no_wick, false, "the ink stays the pen's width inside a groove (no wicking)");
ABSL_FLAG(std::string, look, "studio",
          "station look: studio, light, grey-textured, gradient, holder, brown, two-colour, "
          "white-ink, blue-ink, ring-light, three-lights, jpeg-blur, soft-edge, reseat, or "
          "random (drawn from --look-seed)");
ABSL_FLAG(std::int64_t, look_seed, 1, "seed of --look random");
ABSL_FLAG(bool, dataset, false,
          "instead of a pair: write segmenter training data PREFIX.x.npy, PREFIX.y.npy (--out)");
ABSL_FLAG(std::int64_t, dataset_count, 100, "--dataset: number of samples");
ABSL_FLAG(std::int64_t, dataset_first_seed, 1, "--dataset: seed of the first sample");
ABSL_FLAG(std::int64_t, net_pixels, 256, "--dataset: the network window's side, px");

namespace inkcell::cli {
namespace {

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
  absl::SetFlag(&FLAGS_pattern, "paper");
  absl::SetFlag(&FLAGS_seed, 1);
  CommandLine command_line(
      "inkcell render",
      "usage: inkcell render --out PREFIX [--pattern paper|8panel|12panel | --truth T.json] "
      "[--plan plan.json | --feedback f.csv] [--look NAME|random] [flags]\n"
      "       inkcell render --dataset --out PREFIX [--dataset-count N --dataset-first-seed S]\n\n"
      "Renders a before/after image pair of a grooved ball with the true masks: writes\n"
      "PREFIX.before.png, PREFIX.after.png, PREFIX.groove.png, PREFIX.ink.png (true masks in\n"
      "the before image), PREFIX.polar.png (within 30 deg of the poles), PREFIX.truth.json\n"
      "(the true coverage and overflow), PREFIX.grooves.json and PREFIX.camera.json (the ball's\n"
      "grooves and the before camera, for inkcell inspect --grooves --camera). The ink follows the "
      "grooves perfectly unless --plan\n"
      "(curves as planned, mapped into the ball by the simulator's truth) or --feedback (a\n"
      "recorded execution or a traj.csv: columns t,q1..q7,valve by name; the pen tip by forward\n"
      "kinematics of the cell, into the ball through the turntable angle q7; needs --truth).\n\n"
      "example:\n  inkcell render --out pair --truth ball.truth.json --plan plan.json\n");
  command_line.Take(FLAGS_out, "output prefix").Require(FLAGS_out);
  command_line.Take(FLAGS_pattern, "groove pattern of the ball (without --truth)");
  command_line.Take(FLAGS_plan, "ink along this plan's curves (needs --truth)");
  command_line.Take(FLAGS_cell, "cell JSON for --feedback (default: the built-in cell)");
  command_line.Take(FLAGS_seed, "texture and noise seed").TakeFlagsDefinedIn(__FILE__);
  if (std::optional<int> exit = command_line.ParseForMain(argc, argv)) return *exit;
  if (absl::GetFlag(FLAGS_dataset)) {
    const std::string dataset = absl::GetFlag(FLAGS_out);
    render::DatasetOptions d;
    d.count =
        static_cast<int>(std::clamp<std::int64_t>(absl::GetFlag(FLAGS_dataset_count), -1, 1 << 30));
    d.first_seed = static_cast<std::uint64_t>(absl::GetFlag(FLAGS_dataset_first_seed));
    d.pixels =
        static_cast<int>(std::clamp<std::int64_t>(absl::GetFlag(FLAGS_net_pixels), -1, 1 << 20));
    if (absl::Status s = render::WriteSegmenterDataset(dataset, d); !s.ok()) {
      return cli::Fail("render", s);
    }
    std::printf("render: %d segmenter samples (data version %d, seeds %llu..) -> %s.{x,y}.npy\n",
                d.count, render::kSegmenterDataVersion,
                static_cast<unsigned long long>(d.first_seed), dataset.c_str());
    return 0;
  }
  std::string pattern = absl::GetFlag(FLAGS_pattern);
  const std::string out = absl::GetFlag(FLAGS_out), truth_path = absl::GetFlag(FLAGS_truth),
                    plan_path = absl::GetFlag(FLAGS_plan),
                    feedback_path = absl::GetFlag(FLAGS_feedback),
                    cell_path = absl::GetFlag(FLAGS_cell);
  const std::int64_t width = absl::GetFlag(FLAGS_width), height = absl::GetFlag(FLAGS_height),
                     bits = absl::GetFlag(FLAGS_bits);
  const std::uint64_t seed = absl::GetFlag(FLAGS_seed);
  const double offset = absl::GetFlag(FLAGS_offset_mm),
               miss_start = absl::GetFlag(FLAGS_miss_start_mm),
               miss_length = absl::GetFlag(FLAGS_miss_length_mm),
               shift_x = absl::GetFlag(FLAGS_shift_x), shift_y = absl::GetFlag(FLAGS_shift_y),
               roll = absl::GetFlag(FLAGS_rotate_deg), brightness = absl::GetFlag(FLAGS_brightness),
               pen = absl::GetFlag(FLAGS_pen_mm), blob = absl::GetFlag(FLAGS_blob_mm);

  render::BallModel ball;
  Eigen::Isometry3d T_S_B = Eigen::Isometry3d::Identity();
  std::optional<sim::ScanTruth> truth;
  if (!truth_path.empty()) {
    absl::StatusOr<std::string> text = ReadFileToString(truth_path);
    if (!text.ok()) return cli::Fail("render", text.status());
    absl::StatusOr<sim::ScanTruth> t = sim::TruthFromJson(*text);
    if (!t.ok())
      return cli::Fail("render", absl::InvalidArgumentError(
                                     absl::StrCat(truth_path, ": ", t.status().message())));
    truth = *t;
    pattern = t->pattern;
    T_S_B = t->T_S_B;
  }
  absl::StatusOr<sim::GroovePattern> pat = sim::ParseGroovePattern(pattern);
  if (!pat.ok()) return cli::Fail("render", pat.status());
  ball = truth ? render::BallFromPattern(*pat, truth->radius_mm, truth->groove_width_mm)
               : render::BallFromPattern(*pat);
  if ((!plan_path.empty() || !feedback_path.empty()) && !truth) {
    return cli::Fail("render", absl::InvalidArgumentError(
                                   "--plan and --feedback need --truth (the ball's pose)"));
  }
  if (!plan_path.empty() && !feedback_path.empty()) {
    return cli::Fail("render", absl::InvalidArgumentError("give --plan or --feedback, not both"));
  }
  render::InkPath path;
  std::string source = "perfect";
  if (!plan_path.empty()) {
    // Rendering moves no robot: an incomplete plan is drawn too, to show what it would miss.
    absl::StatusOr<planning::PlanArtifact> plan =
        planning::ReadPlanArtifact(plan_path, {.allow_incomplete = true});
    if (!plan.ok()) return cli::Fail("render", plan.status());
    std::vector<planning::InkCurve> curves = plan->curves;
    std::vector<planning::Transition> none;
    planning::TransformPlan(T_S_B.inverse(), &curves, &none);  // S → the true ball frame
    path = render::PathFromCurves(curves);
    source = "plan";
  } else if (!feedback_path.empty()) {
    absl::StatusOr<motion::Cell> cell = cell_path.empty()
                                            ? absl::StatusOr<motion::Cell>(motion::DefaultCell())
                                            : motion::LoadCell(cell_path);
    if (!cell.ok()) return cli::Fail("render", cell.status());
    absl::StatusOr<render::InkPath> p =
        render::PathFromFeedbackCsv(feedback_path, *cell, T_S_B, ball.radius_mm, {});
    if (!p.ok()) return cli::Fail("render", p.status());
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
  o.after_exposure = absl::GetFlag(FLAGS_exposure);
  o.after_reseat_deg = absl::GetFlag(FLAGS_reseat_deg);
  o.ink.wick_into_groove = !absl::GetFlag(FLAGS_no_wick);
  o.seed = static_cast<std::uint64_t>(seed);
  const std::string look = absl::GetFlag(FLAGS_look);
  if (look == "random") {
    o = render::WithRandomLook(static_cast<std::uint64_t>(absl::GetFlag(FLAGS_look_seed)), o,
                               ball.radius_mm);
  } else {
    absl::StatusOr<render::PairOptions> with = render::WithLook(look, o, ball.radius_mm);
    if (!with.ok()) return cli::Fail("render", with.status());
    o = *with;
  }
  absl::StatusOr<render::RenderedPair> pair = render::RenderPair(ball, path, o);
  if (!pair.ok()) return cli::Fail("render", pair.status());
  const std::pair<std::string, const inspection::Photo*> photos[] = {{".before.png", &pair->before},
                                                                     {".after.png", &pair->after}};
  for (const auto& [suffix, p] : photos) {
    if (absl::Status s = inspection::WritePhoto(out + suffix, *p); !s.ok())
      return cli::Fail("render", s);
  }
  const std::pair<std::string, const inspection::Mask*> masks[] = {
      {".groove.png", &pair->groove}, {".ink.png", &pair->ink}, {".polar.png", &pair->polar}};
  for (const auto& [suffix, m] : masks) {
    if (absl::Status s = inspection::WritePhoto(out + suffix, inspection::MaskToPhoto(*m));
        !s.ok()) {
      return cli::Fail("render", s);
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
      {"look", look},
      {"after_motion",
       {{"shift_px", {shift_x, shift_y}},
        {"rotation_deg", roll},
        {"brightness", o.after_brightness},
        {"exposure", o.after_exposure},
        {"reseat_deg", o.after_reseat_deg}}},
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
    return cli::Fail("render", s);
  // The ball's grooves and the before camera as the inspection's models (groove_model.h): what a
  // cell gives `inkcell inspect --grooves --camera` from its scan and its calibration (exact
  // here; a test perturbs the pose).
  if (absl::Status s = WriteFileAtomic(out + ".grooves.json",
                                       inspection::GrooveModelJson(render::GrooveModelOf(ball)));
      !s.ok()) {
    return cli::Fail("render", s);
  }
  if (absl::Status s =
          WriteFileAtomic(out + ".camera.json",
                          inspection::CameraModelJson(render::CameraModelOf(pair->before_camera)));
      !s.ok()) {
    return cli::Fail("render", s);
  }
  std::printf("render: %s path, true coverage %.2f %%, overflow %.2f %% of the ink -> %s.*\n",
              source.c_str(), 100 * t.roi.coverage, 100 * t.roi.overflow_of_ink, out.c_str());
  return 0;
}

}  // namespace inkcell::cli
