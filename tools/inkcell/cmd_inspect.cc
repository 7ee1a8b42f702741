// inkcell inspect --before b.png --after a.png --out report.json: the inspection stage on one
// image pair (services/inspection/core).
#include <cstdio>
#include <iostream>
#include <optional>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "common/command_line.h"
#include "common/file_util.h"
#include "common/raster.h"
#include "common/recipe.h"
#include "services/inspection/core/image_io.h"
#include "services/inspection/core/inspection.h"
#include "tools/inkcell/cli_flags.h"
#include "tools/inkcell/commands.h"

ABSL_FLAG(std::string, before, "", "image before inking");
ABSL_FLAG(std::string, after, "", "image after inking");
ABSL_FLAG(std::string, overlay, "",
          "also write a PNG: covered green, missed red, overflow magenta, groove outline cyan");
ABSL_FLAG(std::string, model, "",
          "ONNX segmentation model (see onnx_segmenter.h for the contract)");
ABSL_FLAG(std::string, polar_mask, "",
          "mask image (non-zero = near a pole) for the per-region breakdown, e.g. the "
          "PREFIX.polar.png of `inkcell render`");
ABSL_FLAG(std::string, masks, "", "also write PREFIX.groove.png and PREFIX.ink.png");
ABSL_FLAG(bool, no_register, false, "trust the camera: no registration");

namespace inkcell::cli {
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
      "image is unreadable, the sizes differ or registration fails.\n\n"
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
  o.model_path = model;
  o.registration.enabled = !no_register;
  absl::StatusOr<inspection::InspectionResult> r =
      inspection::Inspect(*before, *after, o, polar ? &*polar : nullptr);
  if (!r.ok()) return cli::Fail("inspect", r.status());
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
        "registration: %s, correlation %.4f, shift (%.1f, %.1f) px, rotation %.2f deg\n-> %s\n",
        100 * m.coverage, 100 * m.overflow_of_ink, 100 * m.overflow_of_groove,
        r->metrics.pass ? "PASS" : "FAIL", r->registration.method.c_str(),
        r->registration.correlation, r->registration.shift_x_px, r->registration.shift_y_px,
        r->registration.rotation_deg, out.c_str());
  }
  return 0;
}

}  // namespace inkcell::cli
