// inkcell inspect's flags and command line (command_lines.h); the work is cmd_inspect.cc.
#include "absl/flags/flag.h"
#include "tools/inkcell/cli_flags.h"
#include "tools/inkcell/command_lines.h"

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
ABSL_FLAG(std::string, grooves, "",
          "the scan's grooves (groove model JSON, e.g. PREFIX.grooves.json of `inkcell render`); "
          "with --camera the groove is the physical band projected through the camera after the "
          "ball's pose is fitted to the grooves in the image, and the ink is judged against it: "
          "soft groove shoulders are judged (renderer's soft looks: within 0.5 pp at 1296 px and "
          "more, overflow 1-1.7 % for none), but the ink-edge check refuses more pairs than on "
          "the grooves seen (JPEG + blur, two-colour balls, a sharp ball at 2592 px)");
ABSL_FLAG(std::string, camera, "",
          "the calibrated camera and the ball's pose in it (camera model JSON, e.g. "
          "PREFIX.camera.json of `inkcell render`); needs --grooves");
ABSL_FLAG(std::string, polar_mask, "",
          "mask image (non-zero = near a pole) for the per-region breakdown, e.g. the "
          "PREFIX.polar.png of `inkcell render`");
ABSL_FLAG(std::string, masks, "", "also write PREFIX.groove.png and PREFIX.ink.png");
ABSL_FLAG(bool, no_register, false, "trust the camera: no registration");

namespace inkcell::cli {

CommandLine InspectCommandLine() {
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
      "bare strip under a pixel wide along them,\n"
      "groove_model: with --grooves/--camera, the scan's grooves do not match the image's).\n"
      "The grooves and the ink come from the shipped network (--segmenter auto) or the\n"
      "classical segmentation; the groove is the physical channel up to its edge.\n\n"
      "example:\n  inkcell inspect --before b.png --after a.png --out report.json --overlay "
      "o.png\n");
  command_line.TakeFlagsDefinedIn(__FILE__).Require(FLAGS_before).Require(FLAGS_after);
  command_line.Take(FLAGS_out, "report JSON to write").Require(FLAGS_out);
  command_line.Take(FLAGS_recipe, "recipe (thresholds, groove width): size5/6/7 or a file");
  command_line.Take(FLAGS_quiet);
  return command_line;
}

}  // namespace inkcell::cli
