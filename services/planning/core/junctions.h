// Junctions: where grooves cross, touch tangentially, merge or run side by side (DESIGN §5.4).
//
// Path points near a junction are not trusted (path_points.h flags them: the neighbourhood holds
// more than one groove), so every groove's chain of path points stops on both sides of it and
// topology joins the ends that continue each other. This stage follows each groove through the
// gap on its own centreline: in a gnomonic chart about the gap (great circles are straight lines
// there), one quartic y(x) is fitted to both sides' last path points at once, so the curve
// across the gap is held by measurements on both sides of it (each side's own slope and
// curvature, from a few noisy points, put 80 mm bridges up to 1.7 mm off); its small misses at
// the two ends are blended out with a quintic smoothstep, so the bridge starts and ends on the
// path with the fit's slope and curvature. A seam that runs tangentially into another (the
// classic ball's curved seams at the equator) comes out on its own curve, not the merged
// channel's middle. Inside the gap, wherever the groove's own floor is visible (two
// merged grooves still show two valleys), bridge points are moved onto it and the rest is
// bridged again, shorter. A short run of path points between two gaps (the merged channel's
// middle at a shallow crossing, measured for a few millimetres as a groove of its own) is
// dropped first: it belongs to neither seam's direction. Every gap becomes bridge nodes (flag
// `bridged`); nearby gaps are one junction in the report. A track into a gap also ends where
// another gap's bridge (fitted from its own sides first) runs alongside within min_separation
// widths: two seams crossing at 5-8° merge into one valley with no neighbour to see, and a track
// beyond follows the merged floor (0.4-0.8 mm off). A track's last floor that jumps off the bridge
// held by the rest of the measured points is dropped before the gap is bridged from them.
//
//   SpatialGrid grid(groove_B, FloorGridCell(w));
//   std::vector<Junction> j = BridgeJunctions(&nodes, &topology, groove_B, &grid, {});
#pragma once

#include <vector>

#include "common/spatial_grid.h"
#include "services/planning/core/path_points.h"
#include "services/planning/core/plan.h"
#include "services/planning/core/topology.h"

namespace inkcell::planning {

struct JunctionOptions {
  double min_gap_mm = 25.0;      ///< consecutive path points farther apart than this are a gap
  int side_points = 6;           ///< path points per side fitted for the continuation
  double side_span_mm = 40.0;    ///< and no farther than this from the gap
  double spacing_mm = 2.0;       ///< spacing of the bridge nodes
  double cluster_mm = 20.0;      ///< gaps whose middles are this close are one junction
  double groove_width_mm = 6.0;  ///< recipe groove width (the floor search looks ±1 width)
  double max_snap_mm = 0.45;     ///< farthest a bridge point moves onto a measured floor
  double island_mm = 15.0;       ///< runs of path points this short between two gaps are dropped
  /// Runs of path points between two gaps that lie this close to another seam's bridge all the
  /// way are the merged channel's middle at a shallow crossing: they are reflected about that
  /// bridge onto their own seam, mm.
  double shared_mm = 2.0;
  /// Path points farther than this across the curve through their neighbours (two on each side)
  /// are dropped before bridging: a cross-section fit gone astray; so is a track's last floor
  /// this far off the bridge the rest of the measured points hold across the gap, where the
  /// floor before it lies within half of this of theirs (a floor that jumps off the track), mm.
  double max_node_offset_mm = 0.25;
  /// Cross-sections in a row without the groove's own floor before its track into a gap ends:
  /// at 0 a classic ball's curved seams were tracked 0-16 mm into their tangent junctions (noisy
  /// sections) and bridged 0.3-0.5 mm off; at 2 they are tracked to the merge (lateral RMS
  /// 0.026-0.059 mm on 10 seeds); at 4 a track can jump onto the other groove.
  int track_misses = 2;
  /// A track ends where the other groove of a merged channel (its valley, or another gap's bridge
  /// within 30° of parallel) is closer than this × the groove width: nearer the merge the two
  /// valleys blur into one, and a track that goes on follows the merged floor onto the other
  /// groove.
  double min_separation = 0.3;
  /// A track ends where its floor lies farther than this × the groove width from the bridge
  /// fitted to both sides: it has jumped onto another groove.
  double max_departure = 0.15;
};

/// Inserts bridge nodes into `nodes` and the chains of `topology`; returns the junctions.
/// `groove` (frame B, mm) are the groove points, indexed by `grid` (any cell;
/// FloorGridCell(groove_width_mm) is the fast one; null: bridge without measuring): where a bridge
/// point finds its own groove's floor in them (a valley with walls on both sides within
/// max_snap_mm), it is put there and the rest of the gap is bridged again from the measured points.
std::vector<Junction> BridgeJunctions(std::vector<PathNode>* nodes, TopologyResult* topology,
                                      const std::vector<Eigen::Vector3f>& groove,
                                      const SpatialGrid* grid, const JunctionOptions& options);

}  // namespace inkcell::planning
