// A tiny RGB raster for diagnostic pictures (plan previews, inspection overlays) and a PNG codec.
//
// Drawing is deliberately simple: anti-aliased lines, discs, triangles and arrowheads by distance
// coverage, a built-in 5×7 bitmap font (printable ASCII plus the UTF-8 characters °, θ and φ)
// scalable by an integer factor, and two colour maps. Everything is clipped to the image, so
// callers may draw partly (or wholly) outside it.
//
// Coordinates are pixels: x to the right, y down, the centre of pixel (x, y) at the integer
// coordinates (x, y); (0, 0) is the top-left pixel.
//
//   inkcell::Image image = inkcell::MakeImage(320, 200, inkcell::Rgb{255, 255, 255});
//   inkcell::DrawLine(image, 10, 10, 300, 180, inkcell::Rgb{255, 0, 0}, /*thickness=*/3);
//   inkcell::DrawText(image, 12, 12, "ring-1: 1234.5 mm", inkcell::Rgb{0, 0, 0}, /*scale=*/2);
//   INKCELL_RETURN_IF_ERROR(inkcell::WritePng("/tmp/out.png", image));
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/color.h"

namespace inkcell {

// Colours are inkcell::Rgb (common/color.h), 8-bit sRGB {r, g, b}.

/// A row-major 8-bit RGB image: pixel (x, y) is rgb[3 * (y * width + x) + {0, 1, 2}].
/// Valid when width > 0, height > 0 and rgb.size() == 3 * width * height.
struct Image {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> rgb;
};

/// A width × height image filled with `fill`; an empty image (0 × 0) if either side is ≤ 0.
Image MakeImage(int width, int height, Rgb fill = Rgb{0, 0, 0});

/// True when the image is valid (see Image) and (x, y) is one of its pixels.
bool InBounds(const Image& image, int x, int y);

/// The colour of pixel (x, y); black outside the image.
Rgb GetPixel(const Image& image, int x, int y);

/// Sets pixel (x, y); does nothing outside the image.
void SetPixel(Image& image, int x, int y, Rgb color);

/// Mixes `color` into pixel (x, y) with opacity `alpha` (clamped to [0, 1]: 0 leaves the pixel,
/// 1 replaces it); does nothing outside the image.
void BlendPixel(Image& image, int x, int y, Rgb color, double alpha);

/// Linear mix of two colours: t = 0 gives a, t = 1 gives b (t clamped to [0, 1]).
Rgb MixColor(Rgb a, Rgb b, double t);

/// Fills the pixel rectangle [x, x + w) × [y, y + h) with `color` at opacity `alpha`.
void FillRect(Image& image, int x, int y, int w, int h, Rgb color, double alpha = 1.0);

/// Copies `src` into `dst` with its top-left pixel at (x, y), clipped to `dst`.
void DrawImage(Image& dst, const Image& src, int x, int y);

/// A straight segment from (x0, y0) to (x1, y1) with round caps, `thickness` pixels wide (≥ 1
/// is sensible). With `antialias` the edge pixels are blended by coverage; without it a pixel is
/// set when its centre is within thickness / 2 of the segment. `alpha` scales the opacity.
void DrawLine(Image& image, double x0, double y0, double x1, double y1, Rgb color,
              double thickness = 1.0, bool antialias = true, double alpha = 1.0);

/// A dashed segment: `dash` pixels drawn, `gap` pixels skipped, starting `phase` pixels into the
/// pattern. Returns the phase at the end point, so a polyline can continue its pattern:
///   double phase = 0;
///   for (...) phase = DrawDashedLine(image, a.x, a.y, b.x, b.y, white, 2, 8, 6, phase);
double DrawDashedLine(Image& image, double x0, double y0, double x1, double y1, Rgb color,
                      double thickness, double dash, double gap, double phase = 0.0);

/// An anti-aliased filled disc of radius `radius` pixels centred at (cx, cy).
void FillCircle(Image& image, double cx, double cy, double radius, Rgb color, double alpha = 1.0);

/// An anti-aliased circle outline of radius `radius` (centre of the stroke), `thickness` wide.
void DrawCircle(Image& image, double cx, double cy, double radius, Rgb color,
                double thickness = 1.0, double alpha = 1.0);

/// An anti-aliased filled triangle with corners (ax, ay), (bx, by), (cx, cy), either winding.
void FillTriangle(Image& image, double ax, double ay, double bx, double by, double cx, double cy,
                  Rgb color, double alpha = 1.0);

/// A filled arrowhead whose tip is at (tip_x, tip_y), pointing along (dir_x, dir_y) (any
/// non-zero length; nothing is drawn for a zero direction), `length` pixels long from base to
/// tip and `width` pixels wide at its base.
void DrawArrowHead(Image& image, double tip_x, double tip_y, double dir_x, double dir_y,
                   double length, double width, Rgb color, double alpha = 1.0);

/// Font metrics of DrawText at an integer `scale` (< 1 is treated as 1): each character advances
/// 6·scale pixels, capitals are 7·scale tall, descenders add 2·scale, lines are 10·scale apart.
int TextAdvance(int scale);
/// Height of capitals and digits: 7·scale.
int TextHeight(int scale);
/// Width in pixels of the widest line of `text` (no trailing spacing column).
int TextWidth(absl::string_view text, int scale);

/// Draws `text` with its top-left corner at (x, y) in the built-in 5×7 font, each font pixel a
/// scale × scale block. Printable ASCII is supported, as are the UTF-8 sequences for °, θ and φ;
/// '\n' starts a new line; any other character is drawn as a box. Returns the x after the last
/// character of the last line.
int DrawText(Image& image, int x, int y, absl::string_view text, Rgb color, int scale = 1);

/// DrawText with an `outline` max(1, scale / 2) pixels wide around the glyphs, legible on any
/// background.
int DrawTextOutlined(Image& image, int x, int y, absl::string_view text, Rgb color, Rgb outline,
                     int scale = 1);

/// Colour maps for MapColor.
enum class Colormap {
  kParula,   ///< dark blue → blue → teal → yellow (MATLAB-like; the seed paper's depth maps)
  kViridis,  ///< dark purple → blue → green → yellow (perceptually uniform)
};

/// Maps t ∈ [0, 1] (clamped; NaN is treated as 0) to a colour of `map`: 0 is the blue/purple
/// end, 1 the yellow end.
Rgb MapColor(double t, Colormap map = Colormap::kParula);

/// Encodes a valid image as an 8-bit RGB PNG. INVALID_ARGUMENT for an empty or inconsistent
/// image; INTERNAL if libpng fails.
absl::StatusOr<std::string> EncodePng(const Image& image);

/// Decodes a PNG held in memory (any format libpng reads; 16-bit is reduced to 8 bits, grey is
/// replicated, alpha is composited over black) into an RGB image. INVALID_ARGUMENT for data that
/// is not a readable PNG or whose size exceeds 2^26 pixels.
absl::StatusOr<Image> DecodePng(absl::string_view data);

/// Writes `image` as a PNG at `path` through a temporary file in the same directory and a rename,
/// so a failure leaves no partial file. INVALID_ARGUMENT for an empty path or an invalid image;
/// the file helpers' errors (e.g. PERMISSION_DENIED when the directory does not exist) otherwise.
absl::Status WritePng(const std::string& path, const Image& image);

/// Reads a PNG file into an RGB image (see DecodePng). NOT_FOUND when it cannot be opened.
absl::StatusOr<Image> ReadPng(const std::string& path);

}  // namespace inkcell
