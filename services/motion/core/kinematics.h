// Forward and analytic inverse kinematics of a UR-family 6R arm (spherical-ish wrist with
// offsets, the classic closed form with up to 8 solutions).
//
//   inkcell::motion::Kinematics k(cell.robot);
//   Eigen::Isometry3d T_W_F = k.Forward(q);                  // flange pose in the base frame
//   std::vector<inkcell::motion::IkSolution> all = k.Inverse(T_W_F);
//   std::optional<Joints> q2 = k.InverseNearest(T_W_F, q_prev, cell.limits);
//
// Units: mm, rad. Joint angles are wrapped into (−π, π] by Inverse; InverseNearest picks, for
// every joint, the 2π-equivalent closest to the reference so a path stays continuous.
#pragma once

#include <array>
#include <optional>
#include <vector>

#include "Eigen/Geometry"
#include "common/angles.h"
#include "services/motion/core/cell.h"

namespace inkcell::motion {

/// Robot joint angles q1..q6 (rad), index 0–5.
using Joints = std::array<double, 6>;

/// One inverse-kinematics solution. Branch bits (the same numbering Kinematics::BranchOf gives
/// for any configuration):
///   bit 2 shoulder: 0 when the wrist centre p5 lies on the −x1 side of the plane through the
///         q1 axis and the q2 axis (x1 = (cos q1, sin q1, 0) in W, the direction the arm's
///         zero pose points away from: q = 0 stretches it along −x1), i.e.
///         q1 = atan2(p5y, p5x) + π/2 + acos(d4/r) with r = |p5 in the xy plane|; 1 on the +x1
///         side, q1 = atan2(p5y, p5x) + π/2 − acos(d4/r). The two q1 differ by 2·acos(d4/r):
///         close to π far from the base axis, 0 at the shoulder singularity r = d4;
///   bit 1 wrist:    0 for sin q5 ≥ 0, 1 for sin q5 < 0;
///   bit 0 elbow:    0 for sin q3 ≥ 0, 1 for sin q3 < 0.
/// The default cell's home is branch 7 (elbow up and forward, wrist q5 = −π/2).
struct IkSolution {
  Joints q;        ///< rad, each wrapped into (−π, π]
  int branch = 0;  ///< 0–7: shoulder (bit 2), wrist (bit 1), elbow (bit 0)
};

/// Kinematics of one UR-family arm. Standard DH, link i: Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)
/// with alpha = {π/2, 0, 0, π/2, −π/2, 0}, a = {0, a2, a3, 0, 0, 0}, d = {d1, 0, 0, d4, d5, d6}
/// and no joint offsets, so q = 0 is the UR zero pose (arm stretched along −x1 for a2, a3 < 0).
/// Thread-safe (const, no state besides the geometry).
class Kinematics {
 public:
  explicit Kinematics(const RobotGeometry& g);

  /// Flange pose T_W_F (maps flange coordinates into W; mm) for joint angles q (rad).
  Eigen::Isometry3d Forward(const Joints& q) const;
  /// The DH link frames in W for q: [0] = W itself, [i] = frame i (moves with joints 1..i), so
  /// [6] = Forward(q).
  std::array<Eigen::Isometry3d, 7> LinkFrames(const Joints& q) const;
  /// All real solutions (0 to 8) of Forward(q) = T_W_F, each verified by Forward (position within
  /// 1e-6 mm, rotation matrix element-wise within 1e-9; worse ones are dropped), ordered by
  /// branch. At a wrist singularity, |sin q5| < 1e-9, the q2, q3, q4 and q6 axes are parallel and
  /// the solutions form a one-parameter family: q6 is set to 0 (or, when that member is out of
  /// the arm's reach, to the reachable q6 nearest 0) and q2..q4 take the rest, so q2..q4 may
  /// differ from the configuration that produced the pose. Coincident branches (shoulder or elbow
  /// exactly singular) are all returned, each with its own branch number. Empty when the pose is
  /// out of reach or not finite. With the wrist and the elbow both within ~1e-8 of singular,
  /// rounding may lose solutions (the arm is then stretched at its reach boundary).
  std::vector<IkSolution> Inverse(const Eigen::Isometry3d& T_W_F) const;
  /// The solution closest (max-norm over joints, after 2π unwrapping toward `reference`) to
  /// `reference` that lies within the position limits of `limits` (axes 0–5); nullopt if none.
  /// Each joint independently takes the 2π-equivalent nearest to its reference value among
  /// those inside [pos_min, pos_max]; ties go to the lower branch number.
  std::optional<Joints> InverseNearest(const Eigen::Isometry3d& T_W_F, const Joints& reference,
                                       const AxisLimits& limits) const;
  /// As InverseNearest, also returning the branch of the chosen solution.
  std::optional<IkSolution> InverseNearestSolution(const Eigen::Isometry3d& T_W_F,
                                                   const Joints& reference,
                                                   const AxisLimits& limits) const;
  /// Singularity measures: small values mean close to a singularity.
  /// Wrist: |sin q5| in [0, 1]; 0 when the q4 and q6 axes are aligned.
  double WristSingularity(const Joints& q) const;
  /// Shoulder, mm: horizontal distance of the wrist centre p5 (intersection of the q5 and q6
  /// axes, p5 = p_flange − d6·z_flange) from the q1 axis, measured in the arm plane, i.e. with the
  /// constant d4 shoulder offset removed: |p5 · x1| = sqrt(p5x² + p5y² − d4²). 0 at the shoulder
  /// singularity, where the two shoulder branches meet and q1 is ill-conditioned.
  double ShoulderSingularity(const Joints& q) const;
  /// Elbow: |sin q3| in [0, 1]; 0 with the arm stretched or folded (workspace boundary).
  double ElbowSingularity(const Joints& q) const;
  /// The branch number (see IkSolution) of configuration q, so that
  /// Inverse(Forward(q)) contains q (wrapped) under the branch BranchOf(q), away from
  /// singularities.
  int BranchOf(const Joints& q) const;
  /// The wrist centre p5 in W (mm) for configuration q.
  Eigen::Vector3d WristCentre(const Joints& q) const;
  const RobotGeometry& geometry() const { return g_; }

 private:
  RobotGeometry g_;
};

/// The pen tip in W for a joint vector (robot FK, pen offset).
Eigen::Vector3d PenTipW(const Cell& cell, const Kinematics& k, const std::array<double, kAxes>& q);
/// The ball frame in W at table angle q7.
Eigen::Isometry3d BallInWorld(const Cell& cell, const Eigen::Matrix3d& R_T_B, double q7);

}  // namespace inkcell::motion
