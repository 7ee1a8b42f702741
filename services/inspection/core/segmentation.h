// Classical segmentation of the inspection images (OpenCV, no learning):
//
// - BallRegion: the ball found by its outline (a circle fit to the strongest edges, any backdrop;
//   segmentation_ball.cc) and the inspected disc inside it: the rim, where the surface turns away
//   from the camera and grooves are foreshortened to a few pixels, is left out.
// - SegmentGrooves (before image): grooves are dark, narrow, curved bands. A first mask comes
//   from the ratio to a smooth panel envelope (a grey closing at reduced resolution); then the
//   two levels are estimated locally from that mask: the panel level P (mean of panel pixels
//   around, box filters) and the groove level G (mean of the groove's interior pixels close by,
//   so a shaded wall is judged against itself). A pixel is groove where it is darker than
//   (P + G) / 2, i.e. more than half of it lies in the groove; its groove fraction
//   g = (P − before) / (P − G) in [0, 1] is kept for the pixels along the mask's boundary.
// - SegmentInk (before + registered after image): the ink is a change from before to after.
//   The after image's brightness is matched to the before image by a robust gain/offset fit on
//   unchanged panel pixels, refined by a smooth local gain; the ink level I is estimated locally
//   from surely inked pixels. Ink covers what was there: a pixel a fraction b inked (the groove
//   part first) darkens by Δ = min(b, g)·(G − I) + max(b − g, 0)·(P − I), which gives b; a pixel
//   is ink where b > 1/2, and b is kept along the ink mask's boundary.
//
// The fractions let the metrics count area rather than whole pixels: a groove-edge pixel half in
// the groove adds 0.5 to |groove|, which is what a pixel-centre truth gives on average, and an
// interpolating warp (which spreads an edge over two pixels) keeps the sum.
//
//   absl::StatusOr<BallRegion> ball = FindBall(before, {});
//   absl::StatusOr<GrooveSegmentation> grooves = SegmentGrooves(before, *ball, {});
//   absl::StatusOr<InkSegmentation> ink =
//       SegmentInk(before, after_in_before, valid, *ball, *grooves, {});
#pragma once

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "services/inspection/core/image.h"

namespace inkcell::inspection {

struct BallOptions {
  /// The inspected disc: this fraction of the ball's radius in the image (0.92 ≈ surface normals
  /// within 67° of the view direction).
  double roi_fraction = 0.92;
  /// The ball must cover at least this fraction of the image (the smallest radius searched
  /// without an expected one).
  double min_area_fraction = 0.02;
  /// The ball's expected radius in the image (px), from the cell's camera model (focal length,
  /// distance to the seat, ball size); 0: unknown (search from min_area_fraction to half the
  /// image). The outline is looked for within ± radius_tolerance of it.
  double expected_radius_px = 0;
  double radius_tolerance = 0.25;
  /// The fitted circle must be the strongest edge on at least this fraction of its rays.
  double min_outline_support = 0.3;
  absl::Status Validate() const;
};

/// Where the ball is in an image.
struct BallRegion {
  Mask ball;                                ///< the ball's silhouette
  Mask roi;                                 ///< ball ∩ the inspected disc
  double centre_x_px = 0, centre_y_px = 0;  ///< the outline's centre
  double radius_px = 0;                     ///< the outline's radius
  double roi_radius_px = 0;                 ///< radius of the inspected disc
  double outline_support = 0;   ///< share of the outline's rays whose strongest edge is on it
  double outline_contrast = 0;  ///< median colour step across the outline ([0, 1] per channel)
  double edge_sigma_px = 0;     ///< the outline's blur (σ of a Gaussian edge), px
  /// Bounding box of `ball` (pixels; x0, y0 inclusive, width × height); the segmentation works
  /// inside it.
  int box_x0 = 0, box_y0 = 0, box_width = 0, box_height = 0;
};

/// The ball in a photo (colour or grey). Refusals (refusal.h): kBallNotFound when no circle of
/// the allowed size is the strongest edge on enough of its rays, kBallOutOfView when the
/// inspected disc leaves the image.
absl::StatusOr<BallRegion> FindBall(const Photo& photo, const BallOptions& options);

struct GrooveOptions {
  /// Expected groove width in pixels; 0 = from the ball's image radius and the two lengths below
  /// (groove_width_mm / ball_radius_mm · radius_px).
  double groove_width_px = 0;
  double groove_width_mm = 6.0;           ///< recipe
  double ball_radius_mm = 110.25;         ///< recipe (nominal)
  double background_kernel_factor = 2.5;  ///< first pass: closing width = this × groove width
  /// Panel level: mean of the panel pixels in a box this × groove width wide.
  double panel_window_factor = 1.5;
  /// Groove level: mean of the groove's interior pixels in a box this × groove width wide
  /// (at least 5 px): small, so each wall's shading is its own.
  double groove_window_factor = 0.2;
  /// Components smaller than this × groove_width_px² are dropped (texture, noise).
  double min_component_factor = 1.5;
  absl::Status Validate() const;
};

/// The grooves of the before image. `mask` is in its pixel grid; the images cover only `box`
/// (the ball's bounding box grown by 2 pixels): their pixel (x, y) is pixel (box.x0 + x,
/// box.y0 + y) of the before image (outside the box all would be 0).
struct GrooveSegmentation {
  Mask mask;                ///< groove pixels (more than half in a groove), inside ball.roi
  PixelBox box;             ///< what the images below cover
  GreyImage fraction;       ///< groove fraction in [0, 1]: 1 inside, 0 outside, sub-pixel at edges
  GreyImage panel;          ///< local panel level P (grey, [0, 1]) around every pixel of the ball
  GreyImage floor;          ///< local groove level G around every pixel of the ball
  double width_px = 0;      ///< the groove width used
  double groove_ratio = 0;  ///< median G / P over the grooves
  /// Where SegmentInk's ink-edge check looks (the image's size; empty: everywhere on the ball):
  /// with the scan's grooves, the surface seen within GroovePoseOptions::edge_check_view_deg.
  Mask edge_judged;
};

/// The groove segmentation of the before image inside ball.roi. INVALID_ARGUMENT for bad
/// options or a ball region of another size; FAILED_PRECONDITION when grooves would be narrower
/// than 1.5 px or the inspected region is tiny.
absl::StatusOr<GrooveSegmentation> SegmentGrooves(const GreyImage& before, const BallRegion& ball,
                                                  const GrooveOptions& options);

struct InkOptions {
  /// A pixel whose after/before ratio is below this (after the brightness match) is surely ink
  /// (used to estimate the ink's level).
  double sure_ink_ratio = 0.45;
  /// Fewer sure-ink pixels than this fraction of the ROI: no ink at all.
  double min_ink_fraction = 1e-4;
  /// Ink blobs smaller than this × groove width² are noise.
  double min_component_factor = 0.1;
  /// Ink level: mean of the surely inked pixels in a box this × groove width wide (the ink's
  /// highlight varies over the ball).
  double ink_window_factor = 2.0;
  /// Pixels within this many pixels of the ink mask's boundary keep their sub-pixel fraction
  /// (the warp spreads an edge over about two pixels).
  int edge_band_px = 2;
  /// A groove-edge pixel's groove part counts as covered when the ink darkened it by at least
  /// (1 − this) of what full ink would (c = min(1, Δ / ((1 − tol) · g · (G − I)))): the groove
  /// fraction g of an edge pixel carries the panel texture's error (the panel level under the
  /// pixel is only known on average), and a covered part judged by the same g must not lose
  /// that error twice.
  double covered_tolerance = 0.25;
  /// Refuse (ink_edge_unresolved) when the ink darkens the groove-edge pixels (and the panel
  /// pixels next to them) less than this share of what it does at the inked groove centres:
  /// ink narrower than the groove leaves bare strips under a pixel wide, which the covered
  /// part above does not see (5.6 mm ink in a 6 mm groove at 7.3 px: 0.90; ink filling the
  /// groove: 0.97-1.01, 0.93 after JPEG + blur). 0: no check.
  double min_edge_darkening = 0.915;
  /// Inspect: judge the images without their white highlights (SpecularFreeGrey) when both are
  /// colour photos; else (or false) their luma.
  bool specular_free = true;
  /// ... unless the grooves are this neutral: the median of their specular-free luma's share of
  /// their luma below it (a neutral ink would then hardly change them): then the luma.
  double min_groove_colour = 0.25;
  absl::Status Validate() const;
};

/// Statistics of the brightness match and the ink level SegmentInk used.
struct InkStats {
  double gain = 1, offset = 0;  ///< after ≈ gain · before + offset on unchanged pixels (global)
  double ink_level = 0;         ///< median ink level in the before image's brightness
  double local_gain_min = 1, local_gain_max = 1;  ///< range of the smooth local gain refinement
  /// The groove edges' darkening as a share of the inked centres' (InkOptions::
  /// min_edge_darkening); 0 when there was too little inked edge to judge.
  double edge_darkening = 0;
  /// Inspect judged the specular-free images (SpecularFreeGrey), not the luma.
  bool specular_free = false;
  /// Inspect: the grey form judged ("luma", "luma-min" = SpecularFreeGrey, "red-min", ...;
  /// ink_channel.h).
  std::string channel;
};

/// The ink of the after image, in the before image's grid; the images cover only `box` (the
/// grooves' box, see GrooveSegmentation).
struct InkSegmentation {
  Mask mask;           ///< inked pixels (more than half inked), inside ball.roi ∩ valid
  PixelBox box;        ///< what the images below cover
  GreyImage fraction;  ///< inked fraction in [0, 1]: 1 inside, 0 outside, sub-pixel at edges
  GreyImage covered;   ///< part of each pixel that is groove and inked, in [0, groove fraction]
  InkStats stats;
};

/// The ink: `after` registered onto `before` (WarpToBefore), `valid` its valid pixels, `grooves`
/// from SegmentGrooves on `before`. INVALID_ARGUMENT for mismatched sizes; FAILED_PRECONDITION
/// when too few pixels can be compared. Speed: its work images (about 120 MB for the ball of a
/// 2592 × 1944 image) live for the call; in a process that keeps freed memory
/// (KeepFreedMemoryInProcess, common/allocator_tuning.h: the daemon and the CLI do) a second
/// call of the same size reuses that memory instead of faulting in fresh pages.
absl::StatusOr<InkSegmentation> SegmentInk(const GreyImage& before, const GreyImage& after,
                                           const Mask& valid, const BallRegion& ball,
                                           const GrooveSegmentation& grooves,
                                           const InkOptions& options);

/// The specular-free grey form of a photo: its luma minus min(R, G, B) (the luma of the photo
/// with its smallest channel taken off every channel). Under a white light a glossy surface's
/// highlight adds the same amount to R, G and B (the dichromatic model): this image does not see
/// it, while a coloured surface keeps its shading and texture (the rendered ball's orange panels
/// and brown grooves keep ≈ 2/3 of their luma) and a neutral (black) ink goes to ≈ 0. The ink is
/// judged in it (Inspect): a dark glossy ink inside the highlight can be as bright as the bare
/// groove was before, but it stays neutral. Only the pixels in `box` (clipped to the photo) are
/// computed when it is given, the rest are 0. A grey (1-channel) photo has no colour to tell a
/// highlight by: ToGrey(photo).
GreyImage SpecularFreeGrey(const Photo& photo, const PixelBox* box = nullptr);

/// A grey form of a colour photo: red · R + green · G + blue · B of its channels (scaled to
/// [0, 1]), each less min(R, G, B) first when `less_min` (specular-free, see SpecularFreeGrey).
/// {0.299, 0.587, 0.114, true} is SpecularFreeGrey; {1, 0, 0, true} (R − min) keeps an orange
/// ball's shading while a black, white or blue ink all go to ≈ 0.
struct ChannelWeights {
  float red = 0.299f, green = 0.587f, blue = 0.114f;
  bool less_min = true;
};

/// SpecularFreeGrey's weights: the luma less the pixel's smallest channel.
inline constexpr ChannelWeights kSpecularFreeWeights{0.299f, 0.587f, 0.114f, true};

/// The photo's `w` grey form over `box` (clipped to the photo; all of it when null; the rest is
/// 0). A grey (1-channel) photo: ToGrey(photo).
GreyImage WeightedGrey(const Photo& photo, const PixelBox* box, const ChannelWeights& w);

/// The `w` grey value of one pixel's samples (r, g, b as stored), with the weights already scaled
/// by 1 / max_value: the arithmetic WeightedGrey and WeightedGreyAt share, so both give the same
/// float.
inline float WeightedSample(int r, int g, int b, float wr, float wg, float wb, bool less_min) {
  const int m = less_min ? std::min(std::min(r, g), b) : 0;
  return wr * (r - m) + wg * (g - m) + wb * (b - m);
}

/// One pixel of WeightedGrey's result, for a caller that reads a few pixels of a large box; a
/// colour photo only, (x, y) in range.
inline float WeightedGreyAt(const Photo& p, int x, int y, const ChannelWeights& w) {
  const float scale = 1.0f / static_cast<float>(p.max_value());
  const std::uint8_t* row = p.data.data() + static_cast<std::size_t>(y) * p.row_bytes();
  if (p.bit_depth == 16) {
    std::uint16_t v[3];
    std::memcpy(v, row + 6 * static_cast<std::size_t>(x), sizeof v);
    return WeightedSample(v[0], v[1], v[2], w.red * scale, w.green * scale, w.blue * scale,
                          w.less_min);
  }
  const std::uint8_t* q = row + 3 * static_cast<std::size_t>(x);
  return WeightedSample(q[0], q[1], q[2], w.red * scale, w.green * scale, w.blue * scale,
                        w.less_min);
}

/// The pixels of `mask` with an unset 4-neighbour (or on the image edge): its outline.
Mask Outline(const Mask& mask);

}  // namespace inkcell::inspection
