// inkcell inspect --before b.png --after a.png --out report.json: the inspection stage on one
// image pair (services/inspection/core).
#include <cstdio>
#include <iostream>
#include <optional>

#include "absl/strings/str_cat.h"
#include "common/file_util.h"
#include "common/raster.h"
#include "common/recipe.h"
#include "services/inspection/core/image_io.h"
#include "services/inspection/core/inspection.h"
#include "tools/inkcell/args.h"
#include "tools/inkcell/commands.h"

namespace inkcell::cli {
namespace {
int Fail(const absl::Status& s) { return cli::Fail("inspect", s); }
}  // namespace

int RunInspect(int argc, char** argv) {
  std::string before_path, after_path, out, overlay, recipe_name = "size5", model, polar_path,
                                                     masks;
  bool no_register = false, quiet = false;
  Args args(
      "inkcell inspect --before b.png --after a.png --out report.json [--overlay o.png] "
      "[--recipe size5|FILE] [--model m.onnx] [--polar-mask p.png] [--masks PREFIX]",
      "Judges one inked ball from a before/after image pair (PNG, JPEG or TIFF; 8/16-bit; grey\n"
      "or colour): registers the after image onto the before image (ECC homography, feature\n"
      "fallback), segments the grooves (before) and the ink (the change from before to after),\n"
      "and reports coverage = |ink & groove| / |groove|, overflow as |ink \\ groove| / |ink| and\n"
      "/ |groove|, and pass/fail against the recipe. Exit 1 with one line on stderr when an\n"
      "image is unreadable, the sizes differ or registration fails.");
  args.AddString("before", &before_path, "image before inking", /*required=*/true);
  args.AddString("after", &after_path, "image after inking", /*required=*/true);
  args.AddString("out", &out, "report JSON to write", /*required=*/true);
  args.AddString("overlay", &overlay,
                 "also write a PNG: covered green, missed red, overflow magenta, groove outline "
                 "cyan");
  args.AddString("recipe", &recipe_name, "recipe (thresholds, groove width): size5/6/7 or a file");
  args.AddString("model", &model,
                 "ONNX segmentation model (see onnx_segmenter.h for the contract)");
  args.AddString("polar-mask", &polar_path,
                 "mask image (non-zero = near a pole) for the per-region breakdown, e.g. the "
                 "PREFIX.polar.png of `inkcell render`");
  args.AddString("masks", &masks, "also write PREFIX.groove.png and PREFIX.ink.png");
  args.AddBool("no-register", &no_register, "trust the camera: no registration");
  args.AddBool("quiet", &quiet, "print nothing on success");
  if (int rc = args.Parse(argc, argv); rc >= 0) return rc;

  absl::StatusOr<Recipe> recipe = LoadRecipe(recipe_name);
  if (!recipe.ok()) return Fail(recipe.status());
  absl::StatusOr<inspection::Photo> before = inspection::ReadPhoto(before_path);
  if (!before.ok()) return Fail(before.status());
  absl::StatusOr<inspection::Photo> after = inspection::ReadPhoto(after_path);
  if (!after.ok()) return Fail(after.status());
  std::optional<inspection::Mask> polar;
  if (!polar_path.empty()) {
    absl::StatusOr<inspection::Photo> p = inspection::ReadPhoto(polar_path);
    if (!p.ok()) return Fail(p.status());
    polar = inspection::MaskFromPhoto(*p);
  }
  inspection::InspectionOptions o = inspection::InspectionOptions::ForRecipe(*recipe);
  o.model_path = model;
  o.registration.enabled = !no_register;
  absl::StatusOr<inspection::InspectionResult> r =
      inspection::Inspect(*before, *after, o, polar ? &*polar : nullptr);
  if (!r.ok()) return Fail(r.status());
  if (!overlay.empty()) {
    const Image img = inspection::RenderOverlay(inspection::ToGrey(*before), r->groove, r->ink,
                                                r->inspected, r->metrics);
    if (absl::Status s = WritePng(overlay, img); !s.ok()) return Fail(s);
  }
  if (!masks.empty()) {
    for (const auto& [suffix, m] :
         {std::pair<const char*, const inspection::Mask*>{".groove.png", &r->groove},
          {".ink.png", &r->ink}}) {
      if (absl::Status s = inspection::WritePhoto(masks + suffix, inspection::MaskToPhoto(*m));
          !s.ok()) {
        return Fail(s);
      }
    }
  }
  if (absl::Status s = WriteFileAtomic(out, inspection::InspectionReportJson(*r)); !s.ok()) {
    return Fail(s);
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
