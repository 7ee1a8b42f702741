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
#include "tools/inkcell/commands.h"

ABSL_FLAG(std::string, before, "", "image before inking");
ABSL_FLAG(std::string, after, "", "image after inking");
ABSL_FLAG(std::string, overlay, "",
          "also write a PNG: covered green, missed red, overflow magenta, groove outline cyan");
ABSL_FLAG(std::string, model, INKCELL_SHIPPED_SEGMENTER,
          "ONNX segmentation model (see onnx_segmenter.h for the contract); default: the one "
          "shipped with the cell");
ABSL_FLAG(std::string, segmenter, "auto",
          "auto (the network when --model exists and its card shows it within 1 pp on 95 % of "
          "held-out windows, else classical), network or classical");
ABSL_FLAG(double, ball_radius_px, 0,
          "the ball's expected radius in the image from the camera model, px (0: unknown)");
ABSL_FLAG(double, focal_px, 0,
          "the camera's focal length from its calibration, px (0: unknown): grooves with soft "
          "shoulders are then widened to the recipe's width on the ball and judged, not refused");
ABSL_FLAG(std::string, polar_mask, "",
          "mask image (non-zero = near a pole) for the per-region breakdown, e.g. the "
          "PREFIX.polar.png of `inkcell render`");
ABSL_FLAG(std::string, masks, "", "also write PREFIX.groove.png and PREFIX.ink.png");
ABSL_FLAG(bool, no_register, false, "trust the camera: no registration");

namespace inkcell::cli {
namespace {
constexpr double kNetworkGate = 0.95;
}  // namespace

int RunInspect(int argc, char** argv) {
  CommandLine command_line(
      "inkcell inspect",
      "usage: inkcell inspect --before b.png --after a.png --out report.json [--overlay o.png] "
      "[--recipe size5|FILE] [--model m.onnx] [--polar-mask p.png] [--masks PREFIX]\n\n"
      "Judges one inked ball from a before/after image pair (PNG, JPEG or TIFF; 8/16-bit; grey\n"
      "or colour): registers the after image onto the before image (ECC homography, feature\n"
      "fallback), segments the grooves (before) and the ink (the change from before to after),\n"
      "and reports coverage = |ink & groove| / |groove|, overflow as |ink \\ groove| / |ink| and\n"
      "/ |groove|, and pass/fail against the recipe. Exit 1 with one line on stderr when an\n"
      "image is unreadable, the sizes differ or registration fails; exit 3 with\n"
      "\"refused (<code>): ...\" when the pair cannot be judged (ball_not_found,\n"
      "ball_out_of_view, too_little_overlap, exposure, too_blurred,\n"
      "not_registered, different_ball: the after image's ball is another size,\n"
      "low_contrast: the ink changes the grooves' colour but darkens them in no channel,\n"
      "groove_width: the grooves found are not the recipe's width, e.g. soft groove edges\n"
      "(with --focal-px those are widened to the recipe's width on the ball and judged,\n"
      "within 3 pp on the renderer's soft looks),\n"
      "ink_edge_unresolved: the ink leaves the groove edges less dark than the centres, a\n"
      "bare strip under a pixel wide along them).\n"
      "The grooves and the ink come from the shipped network (--segmenter auto) or the\n"
      "classical segmentation; the groove is the physical channel up to its edge.\n\n"
      "example:\n  inkcell inspect --before b.png --after a.png --out report.json --overlay "
      "o.png\n");
  command_line.TakeFlagsDefinedIn(__FILE__).Require(FLAGS_before).Require(FLAGS_after);
  command_line.Take(FLAGS_out, "report JSON to write").Require(FLAGS_out);
  command_line.Take(FLAGS_recipe, "recipe (thresholds, groove width): size5/6/7 or a file");
  command_line.Take(FLAGS_quiet);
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
  }
  return 0;
}

}  // namespace inkcell::cli
