// Groove topology: from path points to groove curves (DESIGN.md §5.4).
//
// 1. Path points away from crossings are linked to their nearest neighbour ahead and behind
//    along the local groove direction; only mutual links are kept, so every point has ≤ 2 links
//    and the graph falls apart into chains and cycles.
// 2. Chains end at crossings (whose points were flagged) and at scan holes. Chain ends are
//    joined across such gaps by the straightest continuation: two ends that face each other (in
//    the tangent plane at the gap's middle; across a long merged channel a curved seam's ends
//    may meet at an angle, a hairpin never passes) and whose last path points lie on one plane
//    curve (a groove is locally a circle on the sphere). At a crossing this pairs a groove with
//    itself; where a seam runs tangentially into another, the wrong pairings are not planar.
//    A gap longer than `long_gap_mm` (two seams crossing at 5-10° share a channel 150 mm long)
//    is joined only by a nearly planar pairing and only where path points lie all along it
//    (a merged channel was scanned; a seam under the holder or in a scan hole was not).
// 3. A chain joined to itself is a closed curve.
// Nothing here knows the ball's pattern: 8- and 12-panel balls come out the same way.
//
//   auto curves = inkcell::planning::BuildCurves(nodes, options);
#pragma once

#include <vector>

#include "absl/status/statusor.h"
#include "services/planning/core/path_points.h"

namespace inkcell::planning {

struct TopologyOptions {
  double link_distance_mm = 16.0;     ///< farthest neighbour a path point links to
  double max_link_angle_deg = 25.0;   ///< off the groove direction
  double merge_distance_mm = 1.5;     ///< path points closer than this are one point
  double max_gap_mm = 250.0;          ///< longest gap bridged between two chain ends
  double short_gap_mm = 25.0;         ///< longer gaps allow ends that meet at an angle
  double max_join_rms_mm = 0.6;       ///< plane-fit RMS of the two ends' points
  double long_gap_mm = 100.0;         ///< gaps longer than this (a shallow crossing's channel)
  double max_long_join_rms_mm = 0.1;  ///< need a plane-fit RMS this small
  double long_gap_reach_mm = 9.0;     ///< and path points this close all along the gap
  int join_points = 4;                ///< path points per end used for the join test
  /// Join cost = weight × plane-fit RMS + 0.01 × min(gap, long_gap_mm): a seam's own ends fit
  /// within 0.01-0.08 mm, a junction's wrong pairings 0.15-0.6 mm; at 1 a wrong pairing 60 mm
  /// across could beat a right one 140 mm across.
  double join_rms_weight = 3.0;
  int min_chain_points = 4;  ///< shorter chains are dropped (noise)
  absl::Status Validate() const;
};

/// A groove curve as an ordered list of indices into the nodes.
struct NodeChain {
  std::vector<int> nodes;
  bool closed = false;
};

struct TopologyResult {
  std::vector<NodeChain> curves;
  std::size_t links = 0;            ///< mutual neighbour links
  std::size_t joins = 0;            ///< gaps bridged
  std::size_t dropped_chains = 0;   ///< short chains discarded
  std::size_t crossing_points = 0;  ///< path points flagged at crossings
};

/// INVALID_ARGUMENT for bad options.
absl::StatusOr<TopologyResult> BuildCurves(const std::vector<PathNode>& nodes,
                                           const TopologyOptions& options);

}  // namespace inkcell::planning
