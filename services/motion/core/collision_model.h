// The cell's collision geometry (the cell file's "collision" section): the arm's links, the pen,
// the ball holder and the turntable as capsules, cylinders, boxes and spheres fixed in the frame
// of the part that carries them, the clearance every trajectory sample must keep, and the pairs
// that touch by design. The ball itself is not listed: it is the scan's fitted sphere minus
// `ball_margin_mm` (collision_checker.h), named "ball".
//
//   CollisionModel m = DefaultCollisionModel(cell.robot, cell.T_F_P, cell.T_W_T, cell.T_T_B);
//   m.clearance_mm = 8;
//   INKCELL_RETURN_IF_ERROR(m.Validate());
//
// Units: mm. Frames (CollisionFrame): W the robot base; L1..L5 the standard Denavit–Hartenberg
// link frames of kinematics.h (frame i moves with joints 1..i; L_i = L_{i−1}·Rz(q_i) Tz(d_i)
// Tx(a_i) Rx(α_i)); F the flange (= L6); T the turntable frame turned by the table angle q7
// (T_W_T · Rz(q7)), so a body in T turns with the table.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "Eigen/Geometry"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace inkcell::motion {

struct RobotGeometry;

/// The frame a collision body is fixed in (see the header comment). Index 0..6 along the arm's
/// chain (W, L1, .., L5, F), then T.
enum class CollisionFrame { kW = 0, kL1, kL2, kL3, kL4, kL5, kF, kT };

/// "W", "L1", .., "L5", "F", "T".
absl::string_view CollisionFrameName(CollisionFrame f);

/// One convex primitive in its body's frame, mm.
struct CollisionShape {
  enum class Kind { kCapsule, kCylinder, kBox, kSphere };
  Kind kind = Kind::kCapsule;
  /// Capsule and cylinder: the two end points of the axis (a capsule's hemispheres are centred
  /// on them). Box and sphere: `a` is the centre.
  Eigen::Vector3d a = Eigen::Vector3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  double radius = 0;                               ///< capsule, cylinder, sphere
  Eigen::Vector3d size = Eigen::Vector3d::Zero();  ///< box: edge lengths along the frame's axes
  bool operator==(const CollisionShape&) const = default;
};

struct CollisionBody {
  std::string name;
  CollisionFrame frame = CollisionFrame::kW;
  std::vector<CollisionShape> shapes;
  bool operator==(const CollisionBody&) const = default;
};

/// The body name of the ball (the fitted sphere minus ball_margin_mm).
inline constexpr absl::string_view kBallBodyName = "ball";

struct CollisionModel {
  /// Smallest distance every checked pair keeps at every trajectory sample, mm.
  double clearance_mm = 5.0;
  /// The ball body is the scan's fitted sphere shrunk by this much, mm: the pen's nib reaches
  /// into the grooves, below the fitted surface, but nothing else may come this close.
  double ball_margin_mm = 3.0;
  std::vector<CollisionBody> bodies;
  /// Pairs never checked because they touch by design (the pen's nib and the ball, the holder
  /// and the ball). Besides these, bodies in the same frame and arm bodies in neighbouring frames
  /// of the chain (W–L1, L1–L2, …, L5–F: the links a joint connects) are not checked.
  std::vector<std::pair<std::string, std::string>> allowed;
  bool operator==(const CollisionModel&) const = default;

  /// INVALID_ARGUMENT naming the field ("collision.bodies[3].shapes[0].radius"): clearance_mm
  /// in [0, 100], ball_margin_mm in [0, 50], 1..64 bodies with unique non-empty names other than
  /// "ball", 1..16 shapes each, every number finite, radius in (0, 2000], box edges in (0, 5000],
  /// points within 5000 mm of the frame origin, a cylinder's end points ≥ 0.1 mm apart; allowed
  /// pairs naming known bodies (or "ball").
  absl::Status Validate() const;
};

/// A model for a UR-family arm of geometry `g` (link radii scaled from its link lengths, the
/// links on the DH lines with the upper arm offset by d4 along the joint axes as on a UR arm), a
/// pen along the z axis of T_F_P ending at its origin (a 15 mm nib of radius 1.5 mm, a 7 mm
/// radius shaft, a 31.5 mm radius tool flange) and what carries the ball, chosen by the rotary
/// axis (T_W_T's z):
/// - horizontal (|z·W z| < 0.5; the default cell): a rotary gripper clamping the ball on the axis
///   through its centre T_T_B: "gripper_cups" (frame T: two cups whose 20 mm rims clamp a 110 mm
///   ball and 15 mm spindles to 300 mm from the centre) and "gripper_frame" (frame W: a 30 mm
///   radius drive head and tail stock 300-360 mm out on the axis and 25 mm legs from them down
///   to the floor at W z = −150; nearer or thicker, the forearm meets them on some balls of the
///   12curved pattern, whose grooves come within 20° of the clamped panels' centres);
/// - otherwise: a ball holder on the table axis under the ball centre (a 12 mm post and a 28 mm
///   cup whose rim carries a 110 mm ball) and a 200 mm radius, 30 mm thick turntable top under
///   T's origin.
/// Clearance 5 mm, ball margin 3 mm; allowed: the nib and the ball, and the cups and the frame
/// (the spindles turn in it) or the holder and the ball.
CollisionModel DefaultCollisionModel(const RobotGeometry& g, const Eigen::Isometry3d& T_F_P,
                                     const Eigen::Isometry3d& T_W_T,
                                     const Eigen::Isometry3d& T_T_B);

/// Reads the cell file's "collision" object (JSON text): {"clearance_mm", "ball_margin_mm",
/// "bodies": [{"name", "frame": "W"|"L1".."L5"|"F"|"T", "shapes": [{"type":
/// "capsule"|"cylinder", "a": [x, y, z], "b": [x, y, z], "radius"} | {"type": "box", "centre",
/// "size"} | {"type": "sphere", "centre", "radius"}]}], "allowed": [["nib", "ball"], …]}; all
/// keys required, unknown keys refused. INVALID_ARGUMENT naming the field, then Validate().
absl::StatusOr<CollisionModel> CollisionModelFromJson(absl::string_view text);
/// The JSON text CollisionModelFromJson reads (doubles in shortest round-trip form).
std::string CollisionModelToJson(const CollisionModel& m);

}  // namespace inkcell::motion
