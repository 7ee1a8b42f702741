// Coverage and overflow of the ink against the grooves (paper §3.10, DESIGN.md §7), a per-region
// breakdown (near the poles vs elsewhere) and the overlay picture a person judges at a glance.
//
//   coverage           = |ink ∩ groove| / |groove|
//   overflow_of_ink    = |ink \ groove| / |ink|      (the paper's overflow rate)
//   overflow_of_groove = |ink \ groove| / |groove|
//
//   InspectionMetrics m = ComputeMetrics(groove, ink, inspected, &polar, {0.95, 0.05});
//   inkcell::Image overlay = RenderOverlay(before, groove, ink, inspected, m);
//
// All counts are pixels of the before image inside the `inspected` mask. From masks a pixel counts
// whole; from fractions (the classical segmentation's sub-pixel groove and ink fractions, see
// segmentation.h) a pixel counts the fraction of it that is groove / ink, so the counts are areas
// in pixels: |ink ∩ groove| = Σ c (c the covered part of a pixel, by default min(g, b)),
// |ink \ groove| = Σ b − Σ c.
#pragma once

#include <cstddef>
#include <string>

#include "common/raster.h"
#include "services/inspection/core/image.h"

namespace inkcell::inspection {

/// Pixel areas and ratios of one region. Areas are in pixels (whole numbers when counted from
/// masks); ratios are fractions (0.95 = 95 %), 0 when their denominator is 0.
struct RegionMetrics {
  double groove_px = 0;    ///< |groove|
  double ink_px = 0;       ///< |ink|
  double covered_px = 0;   ///< |ink ∩ groove|
  double overflow_px = 0;  ///< |ink \ groove|
  double missed_px = 0;    ///< |groove \ ink|
  double coverage = 0;
  double overflow_of_ink = 0;
  double overflow_of_groove = 0;
};

/// Pass/fail thresholds (the recipe's min_coverage and max_overflow, fractions).
struct Thresholds {
  double min_coverage = 0.95;
  double max_overflow = 0.05;  ///< applies to overflow_of_ink
};

struct InspectionMetrics {
  RegionMetrics all;
  bool has_regions = false;  ///< polar/elsewhere filled (a polar mask was given)
  RegionMetrics polar;       ///< pixels of the polar mask
  RegionMetrics elsewhere;   ///< the rest
  Thresholds thresholds;
  bool pass = false;
  std::string verdict;  ///< one line: why it passed or failed
};

/// The counts of one region (`region` may be null: every pixel).
RegionMetrics CountRegion(const Mask& groove, const Mask& ink, const Mask& inspected,
                          const Mask* region, bool invert_region = false);

/// The areas of one region from per-pixel fractions in [0, 1] (`region` may be null).
/// `covered_fraction` (optional) is the part of each pixel that is both groove and ink; null:
/// min(groove, ink). |ink \ groove| = max(0, |ink| − |ink ∩ groove|), likewise |groove \ ink|.
RegionMetrics MeasureRegion(const GreyImage& groove_fraction, const GreyImage& ink_fraction,
                            const GreyImage* covered_fraction, const Mask& inspected,
                            const Mask* region, bool invert_region = false);

/// The metrics inside `inspected` (masks of equal size; `polar` optional, same size). Pass needs
/// a non-empty groove mask, coverage ≥ min_coverage and overflow_of_ink ≤ max_overflow.
InspectionMetrics ComputeMetrics(const Mask& groove, const Mask& ink, const Mask& inspected,
                                 const Mask* polar, const Thresholds& thresholds);

/// The same from per-pixel groove, ink and (optional) covered fractions (sub-pixel areas, see
/// the header comment and MeasureRegion).
InspectionMetrics ComputeMetrics(const GreyImage& groove_fraction, const GreyImage& ink_fraction,
                                 const GreyImage* covered_fraction, const Mask& inspected,
                                 const Mask* polar, const Thresholds& thresholds);

/// The overlay: the before image (grey, dimmed) with covered groove pixels green, missed groove
/// pixels red, overflow ink magenta, the groove outline cyan, the inspected region's border grey,
/// and a legend with the numbers and PASS/FAIL in the top-left corner.
Image RenderOverlay(const GreyImage& before, const Mask& groove, const Mask& ink,
                    const Mask& inspected, const InspectionMetrics& metrics);

}  // namespace inkcell::inspection
