// inkcell plan INPUT --out plan.json: scan + plan on one file.
#include <cstdio>
#include <iostream>
#include <optional>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "common/cloud_io.h"
#include "common/command_line.h"
#include "common/file_util.h"
#include "common/resource_usage.h"
#include "services/planning/core/hand_eye.h"
#include "services/planning/core/plan_artifact.h"
#include "services/planning/core/planner.h"
#include "services/planning/core/preview.h"
#include "services/scan/core/scan_artifact.h"
#include "tools/inkcell/cli_flags.h"
#include "tools/inkcell/commands.h"
#include "tools/inkcell/scan_input.h"

ABSL_FLAG(std::string, calibration, "",
          "hand-eye point pairs CSV (x_s,y_s,z_s,x_w,y_w,z_w; >= 3 rows): adds T_W_S and "
          "robot-frame tool poses");
ABSL_FLAG(std::string, slicer, "conical", "conical (the paper's) or planar (for comparison)");
ABSL_FLAG(double, slice_step, 3.6, "conical slicing step in degrees (must divide 180)");
ABSL_FLAG(std::string, preview, "",
          "write a PNG: unwrapped depth map with the curves and order, uncovered stretches in "
          "red, junctions as white circles (written for an incomplete plan too)");
ABSL_FLAG(std::string, ply, "", "write a PLY: groove points coloured per layer + the path");
ABSL_FLAG(bool, allow_incomplete, false,
          "write an incomplete plan anyway, marked \"complete\": false (for diagnosis: "
          "trajectory and the motion service refuse it)");

namespace inkcell::cli {
namespace {

// Colour for a layer or a curve index: a fixed, well-spread palette.
Rgb Palette(int i) {
  static constexpr Rgb kColors[] = {{230, 25, 75},   {60, 180, 75},  {255, 225, 25},
                                    {0, 130, 200},   {245, 130, 48}, {145, 30, 180},
                                    {70, 240, 240},  {240, 50, 230}, {210, 245, 60},
                                    {250, 190, 212}, {0, 128, 128},  {170, 110, 40}};
  return kColors[static_cast<std::size_t>(i) % std::size(kColors)];
}

}  // namespace

int RunPlan(int argc, char** argv) {
  absl::SetFlag(&FLAGS_units, "auto");
  CommandLine command_line(
      "inkcell plan",
      "usage: inkcell plan INPUT --out plan.json [flags]\n\n"
      "Runs the scan stage and the planning stage: equiangular conical slicing of the groove\n"
      "points, path points on the groove centreline, groove topology, cubic B-splines, ink\n"
      "order (ring-1 from the pole, ring-2, loops) and transitions. plan.json holds the\n"
      "curves in the scan frame (mm) at the pen contact point, in ink order.\n"
      "The plan checks itself: it measures how much of the detected groove network the curves\n"
      "cover and where grooves meet. A plan below the recipe's min_plan_coverage, or with a\n"
      "groove that ends without meeting another, is incomplete: nothing is written (exit 1)\n"
      "except --preview, which shows the uncovered stretches in red.\n\n"
      "example:\n  inkcell plan ball.ply --out plan.json --preview plan.png\n");
  command_line.TakePositional("INPUT", "scan file: .ply, .pcd or .xyz", 1, 1);
  command_line.Take(FLAGS_out, "output plan JSON path").Require(FLAGS_out);
  command_line.Take(FLAGS_recipe).Take(FLAGS_units, "input units: auto, mm or m").Take(FLAGS_nan);
  command_line.TakeFlagsDefinedIn(__FILE__).Take(FLAGS_quiet);
  if (std::optional<int> exit = command_line.ParseForMain(argc, argv)) return *exit;
  const std::vector<std::string>& inputs = command_line.positional();
  const std::string out = absl::GetFlag(FLAGS_out), recipe = absl::GetFlag(FLAGS_recipe),
                    units = absl::GetFlag(FLAGS_units), nan_policy = absl::GetFlag(FLAGS_nan),
                    calibration = absl::GetFlag(FLAGS_calibration),
                    slicer = absl::GetFlag(FLAGS_slicer), preview = absl::GetFlag(FLAGS_preview),
                    ply = absl::GetFlag(FLAGS_ply);
  const double step_deg = absl::GetFlag(FLAGS_slice_step);
  const bool quiet = absl::GetFlag(FLAGS_quiet),
             allow_incomplete = absl::GetFlag(FLAGS_allow_incomplete);

  std::optional<planning::HandEyeResult> calib;
  if (!calibration.empty()) {
    absl::StatusOr<std::vector<planning::PointPair>> pairs =
        planning::ReadPointPairsCsv(calibration);
    if (!pairs.ok()) return cli::Fail("plan", pairs.status());
    absl::StatusOr<planning::HandEyeResult> he = planning::CalibrateHandEye(*pairs, {});
    if (!he.ok()) return cli::Fail("plan", he.status());
    calib = *std::move(he);
  }
  absl::StatusOr<ScanInput> in = ReadAndScan(inputs[0], recipe, units, nan_policy);
  if (!in.ok()) return cli::Fail("plan", in.status());
  const scan::ScanResult& sr = in->result;
  planning::PlannerOptions po = planning::PlannerOptions::ForRecipe(in->recipe);
  po.slicer = slicer;
  po.slice_step_deg = step_deg;
  absl::StatusOr<planning::PlanResult> plan =
      planning::PlanInkPath(sr.groove_B, sr.sphere.radius_mm, po);
  if (!plan.ok()) return cli::Fail("plan", plan.status());

  // The preview first: for an incomplete plan it is the diagnosis, written although the plan
  // is not.
  if (!preview.empty()) {
    planning::PreviewInput pin;
    pin.cloud_B = sr.cleaned_B;
    pin.radius_mm = sr.sphere.radius_mm;
    pin.curves = plan->curves;
    pin.transitions = plan->transitions;
    pin.nodes = plan->nodes;
    pin.uncovered = plan->coverage.uncovered;
    pin.junctions = plan->junctions;
    pin.title = plan->complete ? inputs[0] : absl::StrCat(inputs[0], " (INCOMPLETE)");
    planning::PreviewOptions popt;
    popt.layer_step_deg = step_deg;
    if (absl::Status s = planning::WritePlanPreview(preview, pin, popt); !s.ok())
      return cli::Fail("plan", s);
  }
  std::string incomplete;
  if (!plan->complete) {
    incomplete = planning::IncompletePlanReason(*plan, po.min_plan_coverage, sr.T_S_B);
    if (!allow_incomplete) {
      return cli::Fail("plan",
                       absl::FailedPreconditionError(absl::StrCat("incomplete: ", incomplete)));
    }
  }

  const planning::PlanScan plan_scan{.center_S = sr.sphere.center,
                                     .radius_mm = sr.sphere.radius_mm,
                                     .T_S_B = sr.T_S_B,
                                     .scan_total_ms = sr.timings.total_ms};
  nlohmann::json report = planning::PlanArtifactJson(plan_scan, *plan, calib, po.min_plan_coverage);
  report["input"] = inputs[0];
  report["recipe"] = in->recipe.name;
  report["scan"] = scan::ScanArtifactJson(sr, in->recipe.name, nlohmann::json::object());
  if (!ply.empty()) {
    PointCloud cloud;
    const Eigen::Isometry3f T = sr.T_S_B.cast<float>();
    for (std::size_t i = 0; i < sr.groove_B.size(); ++i) {
      cloud.points.push_back(T * sr.groove_B[i]);
      cloud.colors.push_back(Palette(plan->groove_layer[i]));
      cloud.labels.push_back(plan->groove_layer[i]);
    }
    for (std::size_t k = 0; k < plan->curves.size(); ++k) {
      for (const auto& p : plan->curves[k].points) {
        cloud.points.push_back(T * p.cast<float>());
        cloud.colors.push_back({255, 255, 255});
        cloud.labels.push_back(1000 + static_cast<int>(k));
      }
    }
    if (absl::Status s = WritePly(ply, cloud, {}); !s.ok()) return cli::Fail("plan", s);
  }
  report["timings_ms"]["read"] = in->read_ms;
  report["peak_rss_mb"] = PeakRssMb();
  if (absl::Status s = planning::WritePlanArtifact(out, report); !s.ok())
    return cli::Fail("plan", s);
  if (!plan->complete) {  // --allow-incomplete: said even with --quiet
    std::cerr << "inkcell plan: warning: incomplete plan written to " << out
              << " (\"complete\": false; it must not be inked): " << incomplete << "\n";
  }
  if (!quiet) {
    std::printf("scan: %zu points, sphere r = %.3f mm, frame %s; %zu groove points\n",
                sr.counts.input, sr.sphere.radius_mm, scan::FrameMethodName(sr.frame.chosen.method),
                sr.groove_B.size());
    std::printf("plan (%s): %zu path points (%zu at crossings), %zu curves, %.1f mm inked\n",
                plan->slicer.c_str(), plan->stats.path_points, plan->stats.crossing_points,
                plan->curves.size(), plan->stats.inked_length_mm);
    std::printf("coverage %.1f %% of the detected groove network, %zu junctions%s\n",
                100 * plan->coverage.fraction, plan->junctions.size(),
                plan->complete ? "" : " (INCOMPLETE)");
    if (!plan->coverage.detached.empty()) {
      // Valleys apart from the seam network (e.g. a sunk sliver of panel): not inked, said so.
      double mm = 0;
      for (const auto& d : plan->coverage.detached) mm += d.length_mm;
      std::printf(
          "  %zu valley(s) apart from the groove network not inked (%.1f mm; plan.json "
          "coverage.detached)\n",
          plan->coverage.detached.size(), mm);
    }
    for (std::size_t k = 0; k < plan->curves.size(); ++k) {
      const auto& c = plan->curves[k];
      std::printf("  %zu. %-8s %s %7.1f mm, %zu points\n", k + 1, c.name.c_str(),
                  c.closed ? "closed" : "open  ", c.length_mm, c.points.size());
    }
    if (calib)
      std::printf("calibration: rms %.3f mm, %zu pair(s) rejected\n", calib->rms_mm,
                  calib->rejected.size());
    std::printf("time: scan %.1f ms + plan %.1f ms -> %s\n", sr.timings.total_ms,
                plan->timings.total_ms, out.c_str());
  }
  return 0;
}

}  // namespace inkcell::cli
