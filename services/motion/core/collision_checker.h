// Collision checking along a trajectory: a CollisionChecker gives the distances of the cell's
// body pairs at one axis state (fcl_collision_checker.h builds one on FCL from the cell's
// collision model), and CheckClearance sweeps a whole sequence of samples with it, proving every
// sample clear without computing every distance at every sample.
//
//   auto checker = MakeFclCollisionChecker(cell, ball_radius_mm);
//   ClearanceResult r = CheckClearance(**checker, traj.samples.size(),
//       [&](std::size_t k) -> const AxisState& { return traj.samples[k].q; },
//       cell.collision.clearance_mm, /*stop_at_first=*/false);
//   if (r.first) { /* sample r.first->sample: pair r.first->pair at r.first->distance_mm */ }
//
// Units: mm, rad. Axis states are q1..q6 (the robot) and q7 (the turntable), as in trajectory.h.
//
// The proof between checked samples: each body has lever arms (mm per rad of each axis) that
// bound how far any of its points can move when that axis turns, in any configuration (a point
// on link i is no farther from joint j's axis than the chain's link lengths from j to i plus the
// body's extent from its frame). From sample k to k', no point of body A moves more than
// M_A(k, k') = Σ over the steps between them of Σ_j lever_A[j]·|Δq_j|, so a pair at distance d
// at k stays above d − M_A − M_B. A pair is computed again only where that bound has used up
// part of its margin d − clearance; every sample in between is proven clear. (Between two
// samples the drives move each joint monotonically from one set point to the next, so the bound
// covers the continuous motion too.)
#pragma once

#include <array>
#include <cstddef>
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "absl/functional/function_ref.h"
#include "services/motion/core/axes.h"

namespace inkcell::motion {

/// q1..q7, rad.
using AxisState = std::array<double, kAxes>;

/// Two bodies, by index into CollisionChecker::body_names().
struct BodyPair {
  int a = 0, b = 0;
};

/// Distances between the cell's bodies. Implementations are immutable after construction and
/// thread-safe.
class CollisionChecker {
 public:
  virtual ~CollisionChecker() = default;
  /// Every body, by index.
  virtual const std::vector<std::string>& body_names() const = 0;
  /// The pairs that are checked (all others touch by design or are joined by a joint).
  virtual const std::vector<BodyPair>& pairs() const = 0;
  /// For each i, the distance (mm) between the bodies of pairs()[which[i]] at q into out[i]:
  /// the smallest distance between any shape of one and any of the other; negative when they
  /// overlap (an implementation may give the depth or just −1).
  virtual void Distances(const AxisState& q, std::span<const std::size_t> which,
                         std::span<double> out) const = 0;
  /// Lever arms of body `body`, mm per rad of each axis (see the header comment): a bound, in
  /// every configuration, on how far a point of the body moves per radian of that axis.
  virtual const AxisState& Levers(int body) const = 0;
};

/// The smallest distance of one pair over a sweep.
struct PairClearance {
  BodyPair pair;
  std::string a, b;  ///< the bodies' names
  /// Smallest distance at a sample where it was computed, mm, and that sample. Every other
  /// sample is proven to be at least `lower_bound_mm` (≤ min_mm).
  double min_mm = std::numeric_limits<double>::infinity();
  std::size_t sample = 0;
  double lower_bound_mm = std::numeric_limits<double>::infinity();
};

/// The first sample (in order) where a pair is closer than the clearance.
struct ClearanceViolation {
  std::size_t sample = 0;
  std::size_t pair = 0;  ///< index into ClearanceResult::pairs
  double distance_mm = 0;
};

struct ClearanceResult {
  std::vector<PairClearance> pairs;  ///< in CollisionChecker::pairs() order
  std::optional<ClearanceViolation> first;
  std::size_t samples = 0;
  std::size_t queries = 0;  ///< pair distances computed (samples × pairs without the proof)
  /// The pair with the smallest min_mm (index into pairs), and that distance; none without pairs.
  std::optional<std::size_t> closest;
};

/// Sweeps samples 0..n−1 (sample(k) gives the axis state of sample k): every sample of every
/// pair is either computed or proven by the lever-arm bound to be ≥ clearance_mm. With
/// stop_at_first it returns at the first violation (its minima then cover the samples up to it).
ClearanceResult CheckClearance(const CollisionChecker& checker, std::size_t n,
                               absl::FunctionRef<const AxisState&(std::size_t)> sample,
                               double clearance_mm, bool stop_at_first);

}  // namespace inkcell::motion
