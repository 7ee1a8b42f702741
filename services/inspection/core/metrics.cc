#include "services/inspection/core/metrics.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_format.h"

namespace inkcell::inspection {
namespace {

constexpr Rgb kCovered{40, 210, 60};
constexpr Rgb kMissed{235, 40, 40};
constexpr Rgb kOverflow{230, 40, 230};
constexpr Rgb kOutline{0, 220, 255};
constexpr Rgb kRoi{150, 150, 150};

double Ratio(double a, double b) { return b <= 0 ? 0.0 : a / b; }

void FinishRatios(RegionMetrics& r) {
  r.coverage = Ratio(r.covered_px, r.groove_px);
  r.overflow_of_ink = Ratio(r.overflow_px, r.ink_px);
  r.overflow_of_groove = Ratio(r.overflow_px, r.groove_px);
}

void Judge(InspectionMetrics& m) {
  const Thresholds& t = m.thresholds;
  if (m.all.groove_px <= 0) {
    m.pass = false;
    m.verdict = "FAIL: no groove found in the before image";
  } else if (m.all.coverage < t.min_coverage) {
    m.pass = false;
    m.verdict = absl::StrFormat("FAIL: coverage %.2f %% < %.2f %%", 100 * m.all.coverage,
                                100 * t.min_coverage);
  } else if (m.all.overflow_of_ink > t.max_overflow) {
    m.pass = false;
    m.verdict = absl::StrFormat("FAIL: overflow %.2f %% of the ink > %.2f %%",
                                100 * m.all.overflow_of_ink, 100 * t.max_overflow);
  } else {
    m.pass = true;
    m.verdict = absl::StrFormat("PASS: coverage %.2f %% >= %.2f %%, overflow %.2f %% <= %.2f %%",
                                100 * m.all.coverage, 100 * t.min_coverage,
                                100 * m.all.overflow_of_ink, 100 * t.max_overflow);
  }
}

}  // namespace

RegionMetrics CountRegion(const Mask& groove, const Mask& ink, const Mask& inspected,
                          const Mask* region, bool invert_region) {
  RegionMetrics r;
  const std::size_t n = inspected.data.size();
  if (groove.data.size() != n || ink.data.size() != n ||
      (region != nullptr && region->data.size() != n)) {
    return r;
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (!inspected.data[i]) continue;
    if (region != nullptr && ((region->data[i] != 0) == invert_region)) continue;
    const bool g = groove.data[i] != 0, k = ink.data[i] != 0;
    r.groove_px += g;
    r.ink_px += k;
    r.covered_px += g && k;
    r.overflow_px += k && !g;
    r.missed_px += g && !k;
  }
  FinishRatios(r);
  return r;
}

namespace {

// Sums of the groove, ink and covered fractions over some pixels.
struct Sums {
  double groove = 0, ink = 0, covered = 0;
  void Add(double g, double k, double c) {
    groove += g;
    ink += k;
    covered += c;
  }
  Sums operator+(const Sums& o) const {
    return {groove + o.groove, ink + o.ink, covered + o.covered};
  }
};

RegionMetrics FromSums(const Sums& s) {
  RegionMetrics r;
  // The covered area is estimated per pixel from both images (segmentation.h); where it exceeds
  // the ink area (the two estimates differ by their errors) the ink area is raised to it, so
  // |ink| = |ink ∩ groove| + |ink \ groove| holds.
  r.groove_px = std::max(0.0, s.groove);
  r.covered_px = std::clamp(s.covered, 0.0, r.groove_px);
  r.ink_px = std::max({0.0, s.ink, r.covered_px});
  r.overflow_px = r.ink_px - r.covered_px;
  r.missed_px = s.groove - r.covered_px;
  FinishRatios(r);
  return r;
}

bool SameSize(const GreyImage& groove, const GreyImage& ink, const GreyImage* covered,
              const Mask& inspected, const Mask* region) {
  const std::size_t n = inspected.data.size();
  return groove.data.size() == n && ink.data.size() == n &&
         (covered == nullptr || covered->data.size() == n) &&
         (region == nullptr || region->data.size() == n);
}

}  // namespace

RegionMetrics MeasureRegion(const GreyImage& groove, const GreyImage& ink, const GreyImage* covered,
                            const Mask& inspected, const Mask* region, bool invert_region) {
  if (!SameSize(groove, ink, covered, inspected, region)) return {};
  Sums s;
  const std::size_t n = inspected.data.size();
  for (std::size_t i = 0; i < n; ++i) {
    if (!inspected.data[i]) continue;
    if (region != nullptr && ((region->data[i] != 0) == invert_region)) continue;
    // Not clamped to [0, 1]: sub-pixel estimates carry zero-mean errors that cancel in the sums.
    const double g = groove.data[i], k = ink.data[i];
    s.Add(g, k, covered != nullptr ? covered->data[i] : std::min(g, k));
  }
  return FromSums(s);
}

InspectionMetrics ComputeMetrics(const Mask& groove, const Mask& ink, const Mask& inspected,
                                 const Mask* polar, const Thresholds& t) {
  InspectionMetrics m;
  m.thresholds = t;
  m.all = CountRegion(groove, ink, inspected, nullptr);
  if (polar != nullptr && polar->data.size() == inspected.data.size()) {
    m.has_regions = true;
    m.polar = CountRegion(groove, ink, inspected, polar, false);
    m.elsewhere = CountRegion(groove, ink, inspected, polar, true);
  }
  Judge(m);
  return m;
}

InspectionMetrics ComputeMetrics(const GreyImage& groove, const GreyImage& ink,
                                 const GreyImage* covered, const Mask& inspected, const Mask* polar,
                                 const Thresholds& t) {
  InspectionMetrics m;
  m.thresholds = t;
  if (polar == nullptr || polar->data.size() != inspected.data.size()) {
    m.all = MeasureRegion(groove, ink, covered, inspected, nullptr);
  } else if (SameSize(groove, ink, covered, inspected, polar)) {
    // One pass for both regions (the whole is their sum), as MeasureRegion counts them.
    Sums in_polar, elsewhere;
    const std::size_t n = inspected.data.size();
    for (std::size_t i = 0; i < n; ++i) {
      if (!inspected.data[i]) continue;
      const double g = groove.data[i], k = ink.data[i];
      (polar->data[i] != 0 ? in_polar : elsewhere)
          .Add(g, k, covered != nullptr ? covered->data[i] : std::min(g, k));
    }
    m.has_regions = true;
    m.all = FromSums(in_polar + elsewhere);
    m.polar = FromSums(in_polar);
    m.elsewhere = FromSums(elsewhere);
  }
  Judge(m);
  return m;
}

Image RenderOverlay(const GreyImage& before, const Mask& groove, const Mask& ink,
                    const Mask& inspected, const InspectionMetrics& m) {
  Image img = MakeImage(before.width, before.height);
  const std::size_t n = static_cast<std::size_t>(before.width) * before.height;
  if (before.data.size() != n || groove.data.size() != n || ink.data.size() != n ||
      inspected.data.size() != n) {
    return img;
  }
  const Mask outline = [&] {
    Mask o = MakeMask(groove.width, groove.height);
    for (int y = 0; y < groove.height; ++y) {
      for (int x = 0; x < groove.width; ++x) {
        if (!groove.at(x, y)) continue;
        const bool edge = x == 0 || y == 0 || x == groove.width - 1 || y == groove.height - 1 ||
                          !groove.at(x - 1, y) || !groove.at(x + 1, y) || !groove.at(x, y - 1) ||
                          !groove.at(x, y + 1);
        o.Set(x, y, edge);
      }
    }
    return o;
  }();
  for (int y = 0; y < before.height; ++y) {
    for (int x = 0; x < before.width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * before.width + x;
      const auto v = static_cast<std::uint8_t>(std::clamp(before.data[i] * 0.6f, 0.f, 1.f) * 255);
      Rgb c{v, v, v};
      if (inspected.data[i]) {
        const bool g = groove.data[i] != 0, k = ink.data[i] != 0;
        if (g && k) c = MixColor(c, kCovered, 0.75);
        if (g && !k) c = kMissed;
        if (!g && k) c = kOverflow;
        if (outline.data[i]) c = kOutline;
      } else {
        const bool border = (x > 0 && inspected.data[i - 1]) ||
                            (x + 1 < before.width && inspected.data[i + 1]) ||
                            (y > 0 && inspected.data[i - before.width]) ||
                            (y + 1 < before.height && inspected.data[i + before.width]);
        if (border) c = kRoi;
      }
      SetPixel(img, x, y, c);
    }
  }
  const int scale = std::max(1, before.width / 500);
  const int line = 10 * scale;
  int y = 4 * scale;
  const Rgb black{0, 0, 0};
  auto text = [&](const std::string& s, Rgb c) {
    DrawTextOutlined(img, 4 * scale, y, s, c, black, scale);
    y += line;
  };
  text(m.pass ? "PASS" : "FAIL", m.pass ? kCovered : kMissed);
  text(absl::StrFormat("coverage %.2f %%", 100 * m.all.coverage), kCovered);
  text(absl::StrFormat("missed   %.2f %%", 100 * (1 - m.all.coverage)), kMissed);
  text(absl::StrFormat("overflow %.2f %% of ink, %.2f %% of groove", 100 * m.all.overflow_of_ink,
                       100 * m.all.overflow_of_groove),
       kOverflow);
  text("groove outline", kOutline);
  if (m.has_regions) {
    text(absl::StrFormat("poles: cov %.1f %% ovf %.1f %%; elsewhere: cov %.1f %% ovf %.1f %%",
                         100 * m.polar.coverage, 100 * m.polar.overflow_of_ink,
                         100 * m.elsewhere.coverage, 100 * m.elsewhere.overflow_of_ink),
         Rgb{255, 255, 255});
  }
  return img;
}

}  // namespace inkcell::inspection
