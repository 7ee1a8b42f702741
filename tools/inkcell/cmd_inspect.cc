// inkcell inspect --before b.png --after a.png --out report.json: the inspection stage on one
// image pair (services/inspection/core).
#include <algorithm>
#include <cstdio>
#include <iostream>
#include <optional>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/command_line.h"
#include "common/file_util.h"
#include "common/raster.h"
#include "common/recipe.h"
#include "nlohmann/json.hpp"
#include "services/inspection/core/image_io.h"
#include "services/inspection/core/inspection.h"
#include "services/inspection/core/refusal.h"
#include "tools/inkcell/cli_flags.h"
#include "tools/inkcell/command_lines.h"
#include "tools/inkcell/commands.h"

namespace inkcell::cli {
namespace {
constexpr double kNetworkGate = 0.95;
}  // namespace

int RunInspect(int argc, char** argv) {
  CommandLine command_line = InspectCommandLine();
  if (std::optional<int> exit = command_line.ParseForMain(argc, argv)) return *exit;
  const std::string before_path = absl::GetFlag(FLAGS_before),
                    after_path = absl::GetFlag(FLAGS_after), out = absl::GetFlag(FLAGS_out),
                    overlay = absl::GetFlag(FLAGS_overlay),
                    recipe_name = absl::GetFlag(FLAGS_recipe), model = absl::GetFlag(FLAGS_model),
                    polar_path = absl::GetFlag(FLAGS_polar_mask),
                    masks = absl::GetFlag(FLAGS_masks);
  const bool no_register = absl::GetFlag(FLAGS_no_register), quiet = absl::GetFlag(FLAGS_quiet);

  absl::StatusOr<Recipe> recipe = LoadRecipe(recipe_name);
  if (!recipe.ok()) return cli::Fail("inspect", recipe.status());
  absl::StatusOr<inspection::Photo> before = inspection::ReadPhoto(before_path);
  if (!before.ok()) return cli::Fail("inspect", before.status());
  absl::StatusOr<inspection::Photo> after = inspection::ReadPhoto(after_path);
  if (!after.ok()) return cli::Fail("inspect", after.status());
  std::optional<inspection::Mask> polar;
  if (!polar_path.empty()) {
    absl::StatusOr<inspection::Photo> p = inspection::ReadPhoto(polar_path);
    if (!p.ok()) return cli::Fail("inspect", p.status());
    polar = inspection::MaskFromPhoto(*p);
  }
  inspection::InspectionOptions o = inspection::InspectionOptions::ForRecipe(*recipe);
  const std::string segmenter = absl::GetFlag(FLAGS_segmenter);
  std::string segmenter_note;
  if (segmenter == "network") {
    o.model_path = model;
  } else if (segmenter == "auto") {
    // The network judges by default only when its card (MODEL.json beside it) shows it within
    // 1 pp of the truth on at least 95 % of the held-out windows.
    const std::string card_path = model.substr(0, model.rfind('.')) + ".json";
    absl::StatusOr<std::string> card = ReadFileToString(card_path);
    const nlohmann::json j =
        card.ok() ? nlohmann::json::parse(*card, nullptr, false) : nlohmann::json();
    const double within = j.is_object() && j.contains("heldout_metrics")
                              ? j["heldout_metrics"].value("window_coverage_within_1pp", 0.0)
                              : -1.0;
    if (!ReadFileToString(model).ok()) {
      segmenter_note = " (auto: no model at " + model + ")";
    } else if (within < kNetworkGate) {
      segmenter_note = absl::StrFormat(
          " (auto: the model's card shows %.0f %% of held-out windows within 1 pp, below %.0f %%)",
          100 * std::max(within, 0.0), 100 * kNetworkGate);
    } else {
      o.model_path = model;
    }
  } else if (segmenter != "classical") {
    return cli::Fail("inspect", absl::InvalidArgumentError(absl::StrCat(
                                    "--segmenter '", segmenter, "': auto, network or classical")));
  }
  o.registration.enabled = !no_register;
  o.ball.expected_radius_px = absl::GetFlag(FLAGS_ball_radius_px);
  o.camera_focal_px = absl::GetFlag(FLAGS_focal_px);
  const std::string grooves_path = absl::GetFlag(FLAGS_grooves),
                    camera_path = absl::GetFlag(FLAGS_camera);
  if (grooves_path.empty() != camera_path.empty()) {
    return cli::Fail("inspect", absl::InvalidArgumentError(
                                    "--grooves and --camera go together (the scan's grooves are "
                                    "seen through the camera)"));
  }
  if (!grooves_path.empty()) {
    absl::StatusOr<inspection::GrooveModel> g = inspection::ReadGrooveModel(grooves_path);
    if (!g.ok()) return cli::Fail("inspect", g.status());
    absl::StatusOr<inspection::CameraModel> c = inspection::ReadCameraModel(camera_path);
    if (!c.ok()) return cli::Fail("inspect", c.status());
    if (segmenter == "network") {
      return cli::Fail("inspect", absl::InvalidArgumentError(
                                      "--grooves needs the classical segmentation (--segmenter "
                                      "auto or classical): the network gives its own grooves"));
    }
    o.groove_model = *std::move(g);
    o.camera = *std::move(c);
    if (!o.model_path.empty()) segmenter_note = " (auto: the scan's grooves go with it)";
    o.model_path.clear();
  }
  absl::StatusOr<inspection::InspectionResult> r =
      inspection::Inspect(*before, *after, o, polar ? &*polar : nullptr);
  if (!r.ok()) {
    cli::Fail("inspect", r.status());
    // A pair the stage cannot judge is no error of the tool: its own exit code.
    return inspection::RefusalOf(r.status()).has_value() ? 3 : 1;
  }
  if (!overlay.empty()) {
    const Image img = inspection::RenderOverlay(inspection::ToGrey(*before), r->groove, r->ink,
                                                r->inspected, r->metrics);
    if (absl::Status s = WritePng(overlay, img); !s.ok()) return cli::Fail("inspect", s);
  }
  if (!masks.empty()) {
    for (const auto& [suffix, m] :
         {std::pair<const char*, const inspection::Mask*>{".groove.png", &r->groove},
          {".ink.png", &r->ink}}) {
      if (absl::Status s = inspection::WritePhoto(masks + suffix, inspection::MaskToPhoto(*m));
          !s.ok()) {
        return cli::Fail("inspect", s);
      }
    }
  }
  if (absl::Status s = WriteFileAtomic(out, inspection::InspectionReportJson(*r)); !s.ok()) {
    return cli::Fail("inspect", s);
  }
  if (!quiet) {
    const auto& m = r->metrics.all;
    std::printf(
        "inspect: coverage %.2f %%, overflow %.2f %% of the ink (%.2f %% of the groove) -> %s\n"
        "registration: %s, correlation %.4f, shift (%.1f, %.1f) px, rotation %.2f deg\n"
        "segmenter: %s\n-> %s\n",
        100 * m.coverage, 100 * m.overflow_of_ink, 100 * m.overflow_of_groove,
        r->metrics.pass ? "PASS" : "FAIL", r->registration.method.c_str(),
        r->registration.correlation, r->registration.shift_x_px, r->registration.shift_y_px,
        r->registration.rotation_deg,
        o.model_path.empty() ? ("classical" + segmenter_note).c_str()
                             : ("network " + o.model_path).c_str(),
        out.c_str());
    if (r->groove_pose) {
      std::printf(
          "grooves: the scan's, the ball's pose corrected by %.2f deg and %.2f mm (%d places, "
          "%.2f px rms)\n",
          r->groove_pose->rotation_deg, r->groove_pose->shift_mm, r->groove_pose->samples,
          r->groove_pose->rms_px);
    }
  }
  return 0;
}

}  // namespace inkcell::cli
