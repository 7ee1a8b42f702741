// The plan's self-check (DESIGN §5.4b): how much of the detected groove network the ink curves
// cover, and every stretch they miss.
//
// Groove floor: the groove points (frame B) thinned to one per `cell_mm` cell, kept where they lie
// within `floor_band_mm` of the deepest groove point around them (radius 0.6 × groove width) —
// the bottom of the channel, whatever the panels around it do. A floor point is covered when an
// ink curve passes within `tolerance_mm + groove_width/4` of it (a quarter width: the half-width
// of a flat floor). Covered length is the length of ink curve that has floor under it;
// uncovered floor points are clustered into stretches (length = extent along the groove).
// Where the cross-section under the path shows the groove's own floor (floor_profile.h) farther
// than `tolerance_mm` aside, the stretch is "off_floor": inked beside the floor, counted as
// uncovered (this is what catches a path gone astray in a junction next to another groove's
// floor). A flat floor has no floor line to be beside, so the walls decide as well: where the
// cross-section's centre of symmetry (FindGrooveCentre, this groove's points alone) lies more than
// `centre_tolerance_mm` from the path for `min_off_centre_mm` of curve, the stretch is
// "off_centre", counted as uncovered and the plan incomplete. Neither is judged within one groove
// width of a junction or where another curve runs alongside. Uncovered floor in a short piece of
// its own, connected to no inked floor, is
// "detached": listed apart, not counted (a valley that is not part of the seam network). An open
// curve whose end meets no other groove is a gap: a groove that the scan or the
// detection lost (a seam under the holder, a scan hole); it makes the plan incomplete whatever the
// fraction says.
//
//   inkcell::planning::CoverageOptions o;
//   o.groove_width_mm = recipe.groove_width_mm;
//   inkcell::planning::PlanCoverage c = inkcell::planning::MeasureCoverage(groove_B, curves, o);
//   bool complete = inkcell::planning::CoverageComplete(c, 0.99);
#pragma once

#include <vector>

#include "Eigen/Core"
#include "common/spatial_grid.h"
#include "services/planning/core/plan.h"

namespace inkcell::planning {

struct CoverageOptions {
  double groove_width_mm = 6.0;  ///< recipe groove width
  double tolerance_mm = 0.5;     ///< beyond the floor band's half-width (groove_width / 4)
  double cell_mm = 0.75;         ///< floor sampling
  double floor_band_mm = 0.3;    ///< floor = within this of the local deepest point
  double min_stretch_mm = 2.0;   ///< shorter uncovered clusters are noise
  double floor_search_mm = 1.5;  ///< the floor under the path is looked for this far aside
  double network_link_mm = 3.0;  ///< groove points this close are one piece of the network
  /// A piece of groove points connected to no inked floor and no longer than this is a valley
  /// of its own (a sunk sliver of panel), reported in `detached`, not counted; 0: none is.
  double max_detached_mm = 40.0;
  /// The groove's centre of symmetry (FindGrooveCentre) is looked for this far either side of
  /// the path; 0: not checked.
  double centre_search_mm = 1.5;
  /// Ink farther than this from the centre of symmetry is "off_centre", mm: below the coverage
  /// tolerance, because the centre found is itself 0.05-0.1 mm short of a path's real offset
  /// where the path has left the groove's middle.
  double centre_tolerance_mm = 0.35;
  /// A run of off-centre ink shorter than this (2 mm between samples) is the cross-section's
  /// noise, mm: a single sample's centre is off by 0.5-1 mm about once in 150, and runs of 6 mm
  /// (four samples) were found on 4 of 18 plans of the standard patterns whose ink is within
  /// 0.1-0.2 mm of the true centreline everywhere (planning_stage_test).
  double min_off_centre_mm = 10.0;
};

/// `groove_B`: the groove points the plan was made from (frame B, mm); `curves`: the ink curves.
/// `floor_grid`: a SpatialGrid over groove_B (any cell; FloorGridCell(groove_width_mm) is the
/// fast one), when the caller has one already (null: built here).
/// `junctions`: where grooves meet (BridgeJunctions). Within one groove width of a junction's
/// position the seams lie on one floor (a tangent kiss: 0.26 mm apart 6 mm out), and the
/// cross-section there is no single groove's, so "beside the floor" is not judged there.
PlanCoverage MeasureCoverage(const std::vector<Eigen::Vector3f>& groove_B,
                             const std::vector<InkCurve>& curves, const CoverageOptions& options,
                             const SpatialGrid* floor_grid = nullptr,
                             const std::vector<Junction>& junctions = {});

/// True when the fraction reaches `min_fraction`, no curve ends in a gap, no stretch of curve
/// longer than `max_off_floor_mm` lies beside its groove's floor and none is off its centre.
bool CoverageComplete(const PlanCoverage& coverage, double min_fraction,
                      double max_off_floor_mm = 4.0);

}  // namespace inkcell::planning
