// The planning stage's result types: ink curves and transitions in the ball frame B.
//
// A Plan is what the motion stage consumes: curves in ink order, each a dense polyline at the pen
// contact point (groove bottom) with outward surface normals (the pen axis is −normal) and unit
// tangents in the ink direction, plus the transitions between consecutive curves.
#pragma once

#include <string>
#include <vector>

#include "Eigen/Geometry"

namespace inkcell::planning {

/// One groove curve, ready to ink. All vectors in frame B, millimetres.
struct InkCurve {
  std::string name;                       ///< "ring-1", "ring-2", "loop-1", ... or "curve-N"
  bool closed = false;                    ///< true: the last point connects back to the first
  std::vector<Eigen::Vector3d> points;    ///< pen contact points, ≤ 1 mm apart, in ink order
  std::vector<Eigen::Vector3d> normals;   ///< outward unit surface normal per point
  std::vector<Eigen::Vector3d> tangents;  ///< unit tangent per point, in the ink direction
  double length_mm = 0;                   ///< polyline length (closed: including the closing edge)
  std::size_t nodes = 0;                  ///< path points (layer nodes) the curve was fitted to
};

/// The tool pose at point `i` of `curve`, in frame B: origin at the pen contact point, tool z
/// along the pen into the surface (−normal), tool x along the ink direction.
inline Eigen::Isometry3d ToolPoseB(const InkCurve& curve, std::size_t i) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  const Eigen::Vector3d z = -curve.normals[i];
  const Eigen::Vector3d x = (curve.tangents[i] - curve.tangents[i].dot(z) * z).normalized();
  T.linear().col(0) = x;
  T.linear().col(1) = z.cross(x);
  T.linear().col(2) = z;
  T.translation() = curve.points[i];
  return T;
}

/// How the pen goes from the end of one curve to the start of the next.
enum class TransitionKind {
  kContinue,  ///< the next curve starts where this one ends: pen stays down, slows at the corner
  kBlend,     ///< pen lifts along a G1 Bézier (the seed paper's transition point J) and lands
  kRetract,   ///< retract along the normal to the safe height, travel, approach
};
/// "continue", "blend" or "retract" (plan.json's names).
inline const char* TransitionKindName(TransitionKind kind) {
  switch (kind) {
    case TransitionKind::kContinue:
      return "continue";
    case TransitionKind::kBlend:
      return "blend";
    case TransitionKind::kRetract:
      return "retract";
  }
  return "?";
}

/// A transition path, frame B, mm. The valve is off on every transition point.
struct Transition {
  std::string from, to;  ///< curve names
  TransitionKind kind = TransitionKind::kRetract;
  std::vector<Eigen::Vector3d>
      points;  ///< pen tip positions, from the end of `from` to `to`'s start
  std::vector<Eigen::Vector3d>
      normals;                       ///< outward surface normal under each point (pen axis = −n)
  std::vector<double> speed_factor;  ///< fraction of the ink speed at each point (0, 1]
  double length_mm = 0;
};

/// Per-layer diagnostics of the slicing (paper Fig. 14/15).
struct LayerNode {
  int layer = 0;  ///< layer index (0 = the +X polar cap)
  Eigen::Vector3d centroid =
      Eigen::Vector3d::Zero();  ///< raw segment centroid (B, mm): inside the sphere on curves
  Eigen::Vector3d point =
      Eigen::Vector3d::Zero();  ///< after being put back on the groove bottom centreline
  bool crossing = false;        ///< near a groove crossing (excluded from chaining)
  bool split = false;           ///< came from a segment split along its extent
  bool bridged = false;         ///< not measured: continues a groove through a junction or gap
};

/// A stretch of the detected groove network that no ink curve covers (the plan's self-check).
struct UncoveredStretch {
  Eigen::Vector3d start = Eigen::Vector3d::Zero();   ///< one end, frame B, mm (groove floor)
  Eigen::Vector3d end = Eigen::Vector3d::Zero();     ///< the other end, frame B, mm
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();  ///< its middle, frame B, mm
  double length_mm = 0;                              ///< along the groove
  /// "groove": detected groove floor far from every curve; "off_floor": a curve stretch whose
  /// groove floor lies more than the tolerance aside (it would ink beside it); "off_centre": a
  /// curve stretch whose groove's centre of symmetry (its walls) lies aside, where a flat floor
  /// shows no floor line to be beside (CoverageOptions::centre_tolerance_mm); "gap": a curve
  /// ends without meeting another groove (an unscanned or undetected stretch between `start` and
  /// `end`, or beyond `start` when no other end faces it); "detached": a valley connected to no
  /// inked groove (PlanCoverage::detached).
  std::string kind = "groove";
};

/// How much of the detected groove network the path covers (DESIGN §5.4b).
struct PlanCoverage {
  /// Covered floor length / (covered + uncovered length), in [0, 1].
  double fraction = 1.0;
  double covered_length_mm = 0;             ///< groove-floor length within reach of an ink curve
  double uncovered_length_mm = 0;           ///< sum of `uncovered`
  std::vector<UncoveredStretch> uncovered;  ///< longest first
  /// Valleys connected to no inked groove and shorter than a seam piece could be (kind
  /// "detached"): not inked and not counted, listed for people. Longest first.
  std::vector<UncoveredStretch> detached;
};

/// Where grooves meet (cross, touch tangentially, merge or run side by side) and what the
/// topology did there.
struct Junction {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  ///< frame B, mm
  int grooves = 0;         ///< grooves (curve branches / 2) meeting there
  std::string resolution;  ///< e.g. "crossing: 2 grooves continued straight through"
};

/// Maps curves and transitions by the rigid transform T (points moved, directions rotated), e.g.
/// T_S_B to take a plan from the ball frame into the scan frame.
inline void TransformPlan(const Eigen::Isometry3d& T, std::vector<InkCurve>* curves,
                          std::vector<Transition>* transitions) {
  const Eigen::Matrix3d R = T.linear();
  for (InkCurve& c : *curves) {
    for (auto& p : c.points) p = T * p;
    for (auto& v : c.normals) v = R * v;
    for (auto& v : c.tangents) v = R * v;
  }
  for (Transition& t : *transitions) {
    for (auto& p : t.points) p = T * p;
    for (auto& v : t.normals) v = R * v;
  }
}

}  // namespace inkcell::planning
