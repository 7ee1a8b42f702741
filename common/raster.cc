#include "common/raster.h"

#include <png.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <utility>

#include "absl/strings/str_cat.h"
#include "common/file_util.h"

namespace inkcell {
namespace {

// Largest image DecodePng accepts (pixels), so a hostile header cannot demand gigabytes.
constexpr std::int64_t kMaxDecodePixels = std::int64_t{1} << 26;
// Largest PNG file ReadPng reads.
constexpr std::size_t kMaxPngFileBytes = std::size_t{1} << 30;

bool Valid(const Image& image) {
  return image.width > 0 && image.height > 0 &&
         image.rgb.size() ==
             static_cast<std::size_t>(image.width) * static_cast<std::size_t>(image.height) * 3;
}

std::uint8_t ToByte(double v) {
  return static_cast<std::uint8_t>(std::clamp(std::lround(v), 0L, 255L));
}

double Clamp01(double v) { return std::isnan(v) ? 0.0 : std::clamp(v, 0.0, 1.0); }

// Integer pixel range [lo, hi] covering [a - pad, b + pad], clipped to [0, n - 1]; empty when
// lo > hi (also for non-finite input).
std::pair<int, int> PixelRange(double a, double b, double pad, int n) {
  const double lo = std::floor(std::min(a, b) - pad), hi = std::ceil(std::max(a, b) + pad);
  if (!(lo <= hi) || hi < 0 || lo > n - 1) return {1, 0};
  return {static_cast<int>(std::max(lo, 0.0)), static_cast<int>(std::min(hi, n - 1.0))};
}

// Distance from (px, py) to the segment (x0, y0)–(x1, y1).
double SegmentDistance(double px, double py, double x0, double y0, double x1, double y1) {
  const double dx = x1 - x0, dy = y1 - y0;
  const double len2 = dx * dx + dy * dy;
  double t = len2 > 0 ? ((px - x0) * dx + (py - y0) * dy) / len2 : 0.0;
  t = std::clamp(t, 0.0, 1.0);
  const double ex = px - (x0 + t * dx), ey = py - (y0 + t * dy);
  return std::sqrt(ex * ex + ey * ey);
}

// The 5×9 glyph cells (7 rows above the baseline, 2 of descender) of the built-in font: one byte
// per row, bit 4 is the leftmost column. Printable ASCII 32…126 in order, then °, θ, φ and the
// box drawn for anything else.
constexpr int kGlyphRows = 9;
constexpr int kGlyphCols = 5;
constexpr std::array<std::array<std::uint8_t, kGlyphRows>, 99> kFont = {{
    {0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00},  // space
    {0x04, 0x04, 0x04, 0x04, 0x04, 0x00, 0x04, 0x00, 0x00},  // !
    {0x0A, 0x0A, 0x0A, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00},  // "
    {0x0A, 0x0A, 0x1F, 0x0A, 0x1F, 0x0A, 0x0A, 0x00, 0x00},  // #
    {0x04, 0x0F, 0x14, 0x0E, 0x05, 0x1E, 0x04, 0x00, 0x00},  // $
    {0x18, 0x19, 0x02, 0x04, 0x08, 0x13, 0x03, 0x00, 0x00},  // %
    {0x0C, 0x12, 0x14, 0x08, 0x15, 0x12, 0x0D, 0x00, 0x00},  // &
    {0x04, 0x04, 0x08, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00},  // '
    {0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02, 0x00, 0x00},  // (
    {0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08, 0x00, 0x00},  // )
    {0x00, 0x04, 0x15, 0x0E, 0x15, 0x04, 0x00, 0x00, 0x00},  // *
    {0x00, 0x04, 0x04, 0x1F, 0x04, 0x04, 0x00, 0x00, 0x00},  // +
    {0x00, 0x00, 0x00, 0x00, 0x00, 0x0C, 0x0C, 0x04, 0x08},  // ,
    {0x00, 0x00, 0x00, 0x1F, 0x00, 0x00, 0x00, 0x00, 0x00},  // -
    {0x00, 0x00, 0x00, 0x00, 0x00, 0x0C, 0x0C, 0x00, 0x00},  // .
    {0x00, 0x01, 0x02, 0x04, 0x08, 0x10, 0x00, 0x00, 0x00},  // /
    {0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E, 0x00, 0x00},  // 0
    {0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E, 0x00, 0x00},  // 1
    {0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F, 0x00, 0x00},  // 2
    {0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E, 0x00, 0x00},  // 3
    {0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02, 0x00, 0x00},  // 4
    {0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E, 0x00, 0x00},  // 5
    {0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E, 0x00, 0x00},  // 6
    {0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08, 0x00, 0x00},  // 7
    {0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E, 0x00, 0x00},  // 8
    {0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C, 0x00, 0x00},  // 9
    {0x00, 0x0C, 0x0C, 0x00, 0x0C, 0x0C, 0x00, 0x00, 0x00},  // :
    {0x00, 0x00, 0x0C, 0x0C, 0x00, 0x0C, 0x0C, 0x04, 0x08},  // ;
    {0x02, 0x04, 0x08, 0x10, 0x08, 0x04, 0x02, 0x00, 0x00},  // <
    {0x00, 0x00, 0x1F, 0x00, 0x1F, 0x00, 0x00, 0x00, 0x00},  // =
    {0x08, 0x04, 0x02, 0x01, 0x02, 0x04, 0x08, 0x00, 0x00},  // >
    {0x0E, 0x11, 0x01, 0x02, 0x04, 0x00, 0x04, 0x00, 0x00},  // ?
    {0x0E, 0x11, 0x01, 0x0D, 0x15, 0x15, 0x0E, 0x00, 0x00},  // @
    {0x0E, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11, 0x00, 0x00},  // A
    {0x1E, 0x11, 0x11, 0x1E, 0x11, 0x11, 0x1E, 0x00, 0x00},  // B
    {0x0E, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0E, 0x00, 0x00},  // C
    {0x1C, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1C, 0x00, 0x00},  // D
    {0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x1F, 0x00, 0x00},  // E
    {0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x10, 0x00, 0x00},  // F
    {0x0E, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0F, 0x00, 0x00},  // G
    {0x11, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11, 0x00, 0x00},  // H
    {0x0E, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E, 0x00, 0x00},  // I
    {0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C, 0x00, 0x00},  // J
    {0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11, 0x00, 0x00},  // K
    {0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1F, 0x00, 0x00},  // L
    {0x11, 0x1B, 0x15, 0x15, 0x11, 0x11, 0x11, 0x00, 0x00},  // M
    {0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11, 0x00, 0x00},  // N
    {0x0E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E, 0x00, 0x00},  // O
    {0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10, 0x10, 0x00, 0x00},  // P
    {0x0E, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0D, 0x00, 0x00},  // Q
    {0x1E, 0x11, 0x11, 0x1E, 0x14, 0x12, 0x11, 0x00, 0x00},  // R
    {0x0F, 0x10, 0x10, 0x0E, 0x01, 0x01, 0x1E, 0x00, 0x00},  // S
    {0x1F, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04, 0x00, 0x00},  // T
    {0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E, 0x00, 0x00},  // U
    {0x11, 0x11, 0x11, 0x11, 0x11, 0x0A, 0x04, 0x00, 0x00},  // V
    {0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0A, 0x00, 0x00},  // W
    {0x11, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x11, 0x00, 0x00},  // X
    {0x11, 0x11, 0x11, 0x0A, 0x04, 0x04, 0x04, 0x00, 0x00},  // Y
    {0x1F, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1F, 0x00, 0x00},  // Z
    {0x0E, 0x08, 0x08, 0x08, 0x08, 0x08, 0x0E, 0x00, 0x00},  // [
    {0x00, 0x10, 0x08, 0x04, 0x02, 0x01, 0x00, 0x00, 0x00},  // backslash
    {0x0E, 0x02, 0x02, 0x02, 0x02, 0x02, 0x0E, 0x00, 0x00},  // ]
    {0x04, 0x0A, 0x11, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00},  // ^
    {0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x1F, 0x00, 0x00},  // _
    {0x08, 0x04, 0x02, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00},  // `
    {0x00, 0x00, 0x0E, 0x01, 0x0F, 0x11, 0x0F, 0x00, 0x00},  // a
    {0x10, 0x10, 0x16, 0x19, 0x11, 0x11, 0x1E, 0x00, 0x00},  // b
    {0x00, 0x00, 0x0E, 0x10, 0x10, 0x11, 0x0E, 0x00, 0x00},  // c
    {0x01, 0x01, 0x0D, 0x13, 0x11, 0x11, 0x0F, 0x00, 0x00},  // d
    {0x00, 0x00, 0x0E, 0x11, 0x1F, 0x10, 0x0E, 0x00, 0x00},  // e
    {0x06, 0x09, 0x08, 0x1C, 0x08, 0x08, 0x08, 0x00, 0x00},  // f
    {0x00, 0x00, 0x0F, 0x11, 0x11, 0x11, 0x0F, 0x01, 0x0E},  // g
    {0x10, 0x10, 0x16, 0x19, 0x11, 0x11, 0x11, 0x00, 0x00},  // h
    {0x04, 0x00, 0x0C, 0x04, 0x04, 0x04, 0x0E, 0x00, 0x00},  // i
    {0x02, 0x00, 0x06, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C},  // j
    {0x10, 0x10, 0x12, 0x14, 0x18, 0x14, 0x12, 0x00, 0x00},  // k
    {0x0C, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E, 0x00, 0x00},  // l
    {0x00, 0x00, 0x1A, 0x15, 0x15, 0x11, 0x11, 0x00, 0x00},  // m
    {0x00, 0x00, 0x16, 0x19, 0x11, 0x11, 0x11, 0x00, 0x00},  // n
    {0x00, 0x00, 0x0E, 0x11, 0x11, 0x11, 0x0E, 0x00, 0x00},  // o
    {0x00, 0x00, 0x1E, 0x11, 0x11, 0x11, 0x1E, 0x10, 0x10},  // p
    {0x00, 0x00, 0x0F, 0x11, 0x11, 0x11, 0x0F, 0x01, 0x01},  // q
    {0x00, 0x00, 0x16, 0x19, 0x10, 0x10, 0x10, 0x00, 0x00},  // r
    {0x00, 0x00, 0x0F, 0x10, 0x0E, 0x01, 0x1E, 0x00, 0x00},  // s
    {0x08, 0x08, 0x1C, 0x08, 0x08, 0x09, 0x06, 0x00, 0x00},  // t
    {0x00, 0x00, 0x11, 0x11, 0x11, 0x13, 0x0D, 0x00, 0x00},  // u
    {0x00, 0x00, 0x11, 0x11, 0x11, 0x0A, 0x04, 0x00, 0x00},  // v
    {0x00, 0x00, 0x11, 0x11, 0x15, 0x15, 0x0A, 0x00, 0x00},  // w
    {0x00, 0x00, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x00, 0x00},  // x
    {0x00, 0x00, 0x11, 0x11, 0x11, 0x11, 0x0F, 0x01, 0x0E},  // y
    {0x00, 0x00, 0x1F, 0x02, 0x04, 0x08, 0x1F, 0x00, 0x00},  // z
    {0x02, 0x04, 0x04, 0x08, 0x04, 0x04, 0x02, 0x00, 0x00},  // {
    {0x04, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04, 0x00, 0x00},  // |
    {0x08, 0x04, 0x04, 0x02, 0x04, 0x04, 0x08, 0x00, 0x00},  // }
    {0x00, 0x00, 0x08, 0x15, 0x02, 0x00, 0x00, 0x00, 0x00},  // ~
    {0x0C, 0x12, 0x12, 0x0C, 0x00, 0x00, 0x00, 0x00, 0x00},  // DEG
    {0x04, 0x0A, 0x11, 0x1F, 0x11, 0x0A, 0x04, 0x00, 0x00},  // THETA
    {0x04, 0x0E, 0x15, 0x15, 0x15, 0x0E, 0x04, 0x00, 0x00},  // PHI
    {0x1F, 0x11, 0x11, 0x11, 0x11, 0x11, 0x1F, 0x00, 0x00},  // BOX
}};
constexpr int kGlyphDegree = 95;
constexpr int kGlyphTheta = 96;
constexpr int kGlyphPhi = 97;
constexpr int kGlyphBox = 98;

// Splits UTF-8 `text` into lines of glyph indices into kFont.
std::vector<std::vector<int>> GlyphLines(absl::string_view text) {
  std::vector<std::vector<int>> lines(1);
  for (std::size_t i = 0; i < text.size();) {
    const auto c = static_cast<unsigned char>(text[i]);
    if (c == '\n') {
      lines.emplace_back();
      ++i;
      continue;
    }
    if (c < 0x80) {
      lines.back().push_back(c >= 32 && c <= 126 ? c - 32 : kGlyphBox);
      ++i;
      continue;
    }
    // A multi-byte UTF-8 sequence: its length from the lead byte, clipped to the text.
    std::size_t n = c >= 0xF0 ? 4 : c >= 0xE0 ? 3 : c >= 0xC0 ? 2 : 1;
    n = std::min(n, text.size() - i);
    const auto c1 = n >= 2 ? static_cast<unsigned char>(text[i + 1]) : 0;
    int glyph = kGlyphBox;
    if (n == 2 && c == 0xC2 && c1 == 0xB0) glyph = kGlyphDegree;                 // °
    if (n == 2 && c == 0xCE && (c1 == 0xB8 || c1 == 0x98)) glyph = kGlyphTheta;  // θ Θ
    if (n == 2 && c == 0xCF && (c1 == 0x86 || c1 == 0x95)) glyph = kGlyphPhi;    // φ ϕ
    if (n == 2 && c == 0xCE && c1 == 0xA6) glyph = kGlyphPhi;                    // Φ
    lines.back().push_back(glyph);
    i += n;
  }
  return lines;
}

// Calls fn(x, y) for the top-left corner of every set font pixel of `text` at (x, y); returns the
// x after the last character of the last line.
template <typename Fn>
int ForEachFontPixel(int x, int y, absl::string_view text, int scale, Fn&& fn) {
  const int s = std::max(scale, 1);
  int end_x = x;
  int line_y = y;
  for (const std::vector<int>& line : GlyphLines(text)) {
    int cx = x;
    for (int glyph : line) {
      for (int row = 0; row < kGlyphRows; ++row) {
        const std::uint8_t bits = kFont[glyph][row];
        for (int col = 0; col < kGlyphCols; ++col) {
          if ((bits >> (kGlyphCols - 1 - col)) & 1) fn(cx + col * s, line_y + row * s);
        }
      }
      cx += TextAdvance(s);
    }
    end_x = cx;
    line_y += 10 * s;
  }
  return end_x;
}

struct ColorStop {
  double t;
  double r, g, b;
};

// MATLAB's parula sampled at every 4th of its 64 entries.
constexpr std::array<ColorStop, 17> kParula = {{
    {0 / 63.0, 0.2081, 0.1663, 0.5292},
    {4 / 63.0, 0.1959, 0.2645, 0.7279},
    {8 / 63.0, 0.0117, 0.3875, 0.8820},
    {12 / 63.0, 0.0498, 0.4586, 0.8641},
    {16 / 63.0, 0.0793, 0.5200, 0.8312},
    {20 / 63.0, 0.0343, 0.5966, 0.8199},
    {24 / 63.0, 0.0228, 0.6535, 0.7768},
    {28 / 63.0, 0.0843, 0.6928, 0.7062},
    {32 / 63.0, 0.2178, 0.7250, 0.6193},
    {36 / 63.0, 0.3953, 0.7459, 0.5244},
    {40 / 63.0, 0.5709, 0.7485, 0.4494},
    {44 / 63.0, 0.7184, 0.7411, 0.3905},
    {48 / 63.0, 0.8507, 0.7299, 0.3360},
    {52 / 63.0, 0.9938, 0.7455, 0.2403},
    {56 / 63.0, 0.9697, 0.8481, 0.1475},
    {60 / 63.0, 0.9661, 0.9514, 0.0755},
    {63 / 63.0, 0.9763, 0.9831, 0.0538},
}};

// matplotlib's viridis at t = k / 8.
constexpr std::array<ColorStop, 9> kViridis = {{
    {0.000, 0.267004, 0.004874, 0.329415},
    {0.125, 0.282623, 0.140926, 0.457517},
    {0.250, 0.229739, 0.322361, 0.545706},
    {0.375, 0.172719, 0.448791, 0.557885},
    {0.500, 0.127568, 0.566949, 0.550556},
    {0.625, 0.157851, 0.683765, 0.501686},
    {0.750, 0.369214, 0.788888, 0.382914},
    {0.875, 0.678489, 0.863742, 0.189503},
    {1.000, 0.993248, 0.906157, 0.143936},
}};

template <std::size_t N>
Rgb Interpolate(const std::array<ColorStop, N>& stops, double t) {
  std::size_t k = 1;
  while (k + 1 < N && stops[k].t < t) ++k;
  const ColorStop& a = stops[k - 1];
  const ColorStop& b = stops[k];
  const double u = std::clamp((t - a.t) / (b.t - a.t), 0.0, 1.0);
  return Rgb{ToByte(255 * (a.r + u * (b.r - a.r))), ToByte(255 * (a.g + u * (b.g - a.g))),
             ToByte(255 * (a.b + u * (b.b - a.b)))};
}

absl::Status CheckImage(const Image& image) {
  if (Valid(image)) return absl::OkStatus();
  return absl::InvalidArgumentError(
      absl::StrCat("image: expected width > 0, height > 0 and 3·width·height bytes, got width ",
                   image.width, ", height ", image.height, " and ", image.rgb.size(), " bytes"));
}

}  // namespace

Image MakeImage(int width, int height, Rgb fill) {
  Image image;
  if (width <= 0 || height <= 0) return image;
  image.width = width;
  image.height = height;
  const std::size_t n = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  image.rgb.resize(n * 3);
  for (std::size_t i = 0; i < n; ++i) {
    image.rgb[3 * i] = fill.r;
    image.rgb[3 * i + 1] = fill.g;
    image.rgb[3 * i + 2] = fill.b;
  }
  return image;
}

bool InBounds(const Image& image, int x, int y) {
  return Valid(image) && x >= 0 && y >= 0 && x < image.width && y < image.height;
}

Rgb GetPixel(const Image& image, int x, int y) {
  if (!InBounds(image, x, y)) return Rgb{};
  const std::size_t i = 3 * (static_cast<std::size_t>(y) * image.width + x);
  return Rgb{image.rgb[i], image.rgb[i + 1], image.rgb[i + 2]};
}

void SetPixel(Image& image, int x, int y, Rgb color) {
  if (!InBounds(image, x, y)) return;
  const std::size_t i = 3 * (static_cast<std::size_t>(y) * image.width + x);
  image.rgb[i] = color.r;
  image.rgb[i + 1] = color.g;
  image.rgb[i + 2] = color.b;
}

Rgb MixColor(Rgb a, Rgb b, double t) {
  t = Clamp01(t);
  return Rgb{ToByte(a.r + t * (b.r - a.r)), ToByte(a.g + t * (b.g - a.g)),
             ToByte(a.b + t * (b.b - a.b))};
}

void BlendPixel(Image& image, int x, int y, Rgb color, double alpha) {
  alpha = Clamp01(alpha);
  if (alpha <= 0 || !InBounds(image, x, y)) return;
  if (alpha >= 1) {
    SetPixel(image, x, y, color);
    return;
  }
  SetPixel(image, x, y, MixColor(GetPixel(image, x, y), color, alpha));
}

void FillRect(Image& image, int x, int y, int w, int h, Rgb color, double alpha) {
  if (!Valid(image)) return;
  const int x0 = std::max(x, 0), y0 = std::max(y, 0);
  const int x1 = std::min<long>(static_cast<long>(x) + w, image.width);
  const int y1 = std::min<long>(static_cast<long>(y) + h, image.height);
  for (int py = y0; py < y1; ++py) {
    for (int px = x0; px < x1; ++px) BlendPixel(image, px, py, color, alpha);
  }
}

void DrawImage(Image& dst, const Image& src, int x, int y) {
  if (!Valid(dst) || !Valid(src)) return;
  const int sx0 = std::max(0, -x), sx1 = std::min(src.width, dst.width - x);
  if (sx0 >= sx1) return;
  for (int sy = std::max(0, -y); sy < src.height && y + sy < dst.height; ++sy) {
    const std::size_t from = 3 * (static_cast<std::size_t>(sy) * src.width + sx0);
    const std::size_t to = 3 * (static_cast<std::size_t>(y + sy) * dst.width + (x + sx0));
    std::memcpy(&dst.rgb[to], &src.rgb[from], 3 * static_cast<std::size_t>(sx1 - sx0));
  }
}

void DrawLine(Image& image, double x0, double y0, double x1, double y1, Rgb color, double thickness,
              bool antialias, double alpha) {
  if (!Valid(image)) return;
  const double half = std::max(thickness, 0.0) / 2;
  const auto [xa, xb] = PixelRange(x0, x1, half + 1, image.width);
  const auto [ya, yb] = PixelRange(y0, y1, half + 1, image.height);
  for (int y = ya; y <= yb; ++y) {
    for (int x = xa; x <= xb; ++x) {
      const double d = SegmentDistance(x, y, x0, y0, x1, y1);
      const double coverage = antialias ? std::clamp(half + 0.5 - d, 0.0, 1.0) : (d <= half);
      if (coverage > 0) BlendPixel(image, x, y, color, alpha * coverage);
    }
  }
}

double DrawDashedLine(Image& image, double x0, double y0, double x1, double y1, Rgb color,
                      double thickness, double dash, double gap, double phase) {
  const double period = std::max(dash, 0.0) + std::max(gap, 0.0);
  const double length = std::hypot(x1 - x0, y1 - y0);
  if (!(period > 0) || !std::isfinite(length)) return phase;
  phase = std::fmod(std::max(phase, 0.0), period);
  const double ux = length > 0 ? (x1 - x0) / length : 0, uy = length > 0 ? (y1 - y0) / length : 0;
  double s = 0;
  while (s < length) {
    const double step = std::min(length - s, phase < dash ? dash - phase : period - phase);
    if (phase < dash) {
      DrawLine(image, x0 + ux * s, y0 + uy * s, x0 + ux * (s + step), y0 + uy * (s + step), color,
               thickness);
    }
    s += step;
    phase = std::fmod(phase + step, period);
  }
  return phase;
}

void FillCircle(Image& image, double cx, double cy, double radius, Rgb color, double alpha) {
  if (!Valid(image) || !(radius > 0)) return;
  const auto [xa, xb] = PixelRange(cx, cx, radius + 1, image.width);
  const auto [ya, yb] = PixelRange(cy, cy, radius + 1, image.height);
  for (int y = ya; y <= yb; ++y) {
    for (int x = xa; x <= xb; ++x) {
      const double coverage = std::clamp(radius + 0.5 - std::hypot(x - cx, y - cy), 0.0, 1.0);
      if (coverage > 0) BlendPixel(image, x, y, color, alpha * coverage);
    }
  }
}

void DrawCircle(Image& image, double cx, double cy, double radius, Rgb color, double thickness,
                double alpha) {
  if (!Valid(image) || !(radius > 0)) return;
  const double half = std::max(thickness, 0.0) / 2;
  const auto [xa, xb] = PixelRange(cx, cx, radius + half + 1, image.width);
  const auto [ya, yb] = PixelRange(cy, cy, radius + half + 1, image.height);
  for (int y = ya; y <= yb; ++y) {
    for (int x = xa; x <= xb; ++x) {
      const double d = std::abs(std::hypot(x - cx, y - cy) - radius);
      const double coverage = std::clamp(half + 0.5 - d, 0.0, 1.0);
      if (coverage > 0) BlendPixel(image, x, y, color, alpha * coverage);
    }
  }
}

void FillTriangle(Image& image, double ax, double ay, double bx, double by, double cx, double cy,
                  Rgb color, double alpha) {
  if (!Valid(image)) return;
  const double area2 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax);
  if (!(std::abs(area2) > 1e-9)) return;
  const double sign = area2 > 0 ? 1.0 : -1.0;
  // Inward unit normals and offsets of the three edges: distance = n·p + c, positive inside.
  struct Edge {
    double nx, ny, c;
  };
  auto make_edge = [sign](double px, double py, double qx, double qy) {
    const double len = std::hypot(qx - px, qy - py);
    const double nx = -sign * (qy - py) / len, ny = sign * (qx - px) / len;
    return Edge{nx, ny, -(nx * px + ny * py)};
  };
  const std::array<Edge, 3> edges = {make_edge(ax, ay, bx, by), make_edge(bx, by, cx, cy),
                                     make_edge(cx, cy, ax, ay)};
  const auto [xa, xb] = PixelRange(std::min({ax, bx, cx}), std::max({ax, bx, cx}), 1, image.width);
  const auto [ya, yb] = PixelRange(std::min({ay, by, cy}), std::max({ay, by, cy}), 1, image.height);
  for (int y = ya; y <= yb; ++y) {
    for (int x = xa; x <= xb; ++x) {
      double d = edges[0].nx * x + edges[0].ny * y + edges[0].c;
      for (int k = 1; k < 3; ++k) d = std::min(d, edges[k].nx * x + edges[k].ny * y + edges[k].c);
      const double coverage = std::clamp(d + 0.5, 0.0, 1.0);
      if (coverage > 0) BlendPixel(image, x, y, color, alpha * coverage);
    }
  }
}

void DrawArrowHead(Image& image, double tip_x, double tip_y, double dir_x, double dir_y,
                   double length, double width, Rgb color, double alpha) {
  const double norm = std::hypot(dir_x, dir_y);
  if (!(norm > 0) || !std::isfinite(norm)) return;
  const double ux = dir_x / norm, uy = dir_y / norm;
  const double bx = tip_x - ux * length, by = tip_y - uy * length;
  const double px = -uy * width / 2, py = ux * width / 2;
  FillTriangle(image, tip_x, tip_y, bx + px, by + py, bx - px, by - py, color, alpha);
}

int TextAdvance(int scale) { return 6 * std::max(scale, 1); }

int TextHeight(int scale) { return 7 * std::max(scale, 1); }

int TextWidth(absl::string_view text, int scale) {
  int widest = 0;
  for (const std::vector<int>& line : GlyphLines(text)) {
    if (line.empty()) continue;
    const int w = static_cast<int>(line.size()) * TextAdvance(scale) - std::max(scale, 1);
    widest = std::max(widest, w);
  }
  return widest;
}

int DrawText(Image& image, int x, int y, absl::string_view text, Rgb color, int scale) {
  const int s = std::max(scale, 1);
  return ForEachFontPixel(x, y, text, s,
                          [&](int px, int py) { FillRect(image, px, py, s, s, color); });
}

int DrawTextOutlined(Image& image, int x, int y, absl::string_view text, Rgb color, Rgb outline,
                     int scale) {
  const int s = std::max(scale, 1);
  const int o = std::max(1, s / 2);
  ForEachFontPixel(x, y, text, s, [&](int px, int py) {
    FillRect(image, px - o, py - o, s + 2 * o, s + 2 * o, outline);
  });
  return DrawText(image, x, y, text, color, s);
}

Rgb MapColor(double t, Colormap map) {
  t = Clamp01(t);
  switch (map) {
    case Colormap::kViridis:
      return Interpolate(kViridis, t);
    case Colormap::kParula:
      break;
  }
  return Interpolate(kParula, t);
}

absl::StatusOr<std::string> EncodePng(const Image& image) {
  if (absl::Status s = CheckImage(image); !s.ok()) return s;
  png_image png;
  std::memset(&png, 0, sizeof(png));
  png.version = PNG_IMAGE_VERSION;
  png.width = static_cast<png_uint_32>(image.width);
  png.height = static_cast<png_uint_32>(image.height);
  png.format = PNG_FORMAT_RGB;
  const png_int_32 stride = 3 * image.width;
  // One pass into a buffer of libpng's upper bound: asking for the size first
  // (png_image_write_get_memory_size) would compress the whole image twice.
  png_alloc_size_t size = PNG_IMAGE_PNG_SIZE_MAX(png);
  std::string out(size, '\0');
  if (!png_image_write_to_memory(&png, out.data(), &size, /*convert_to_8_bit=*/0, image.rgb.data(),
                                 stride, nullptr)) {
    const std::string message = png.message;
    png_image_free(&png);
    return absl::InternalError(absl::StrCat("PNG encoding failed: ", message));
  }
  out.resize(size);
  out.shrink_to_fit();
  return out;
}

absl::StatusOr<Image> DecodePng(absl::string_view data) {
  png_image png;
  std::memset(&png, 0, sizeof(png));
  png.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_memory(&png, data.data(), data.size())) {
    const std::string message = png.message;
    png_image_free(&png);
    return absl::InvalidArgumentError(absl::StrCat("not a readable PNG: ", message));
  }
  const std::int64_t pixels = std::int64_t{png.width} * std::int64_t{png.height};
  if (png.width == 0 || png.height == 0 || pixels > kMaxDecodePixels) {
    const std::string size = absl::StrCat(png.width, " × ", png.height);
    png_image_free(&png);
    return absl::InvalidArgumentError(absl::StrCat(
        "PNG size ", size, " is empty or above the limit of ", kMaxDecodePixels, " pixels"));
  }
  png.format = PNG_FORMAT_RGB;
  Image image = MakeImage(static_cast<int>(png.width), static_cast<int>(png.height));
  const png_color black = {0, 0, 0};
  if (!png_image_finish_read(&png, &black, image.rgb.data(), 3 * image.width, nullptr)) {
    const std::string message = png.message;
    png_image_free(&png);
    return absl::InvalidArgumentError(absl::StrCat("PNG decoding failed: ", message));
  }
  return image;
}

absl::Status WritePng(const std::string& path, const Image& image) {
  if (path.empty()) return absl::InvalidArgumentError("PNG path: empty");
  absl::StatusOr<std::string> png = EncodePng(image);
  if (!png.ok()) return png.status();
  return WriteFileAtomic(path, *png);
}

absl::StatusOr<Image> ReadPng(const std::string& path) {
  absl::StatusOr<std::string> data = ReadFileToString(path, kMaxPngFileBytes);
  if (!data.ok()) return data.status();
  absl::StatusOr<Image> image = DecodePng(*data);
  if (!image.ok()) {
    return absl::Status(image.status().code(),
                        absl::StrCat("'", path, "': ", image.status().message()));
  }
  return image;
}

}  // namespace inkcell
