// Simulated 3D scans of grooved balls with exact ground truth.
//
// A ball of radius R (the mean outer surface) carries a network of grooves. Every groove
// centreline is a seam polyline on the sphere (seam_layout.h): circles for the simple patterns,
// real layouts (the classic 8-panel ball's curved seams tangent to the equator, wavy 12-panel
// seams, shallow crossings, seams side by side) for the others. The surface can be pillowed
// (panels bulging in or out, rounding into the grooves), out of round (an ellipsoid) and
// faceted (a low-poly mesh of the same surface, as an artist's model sampled by a scanner). Points
// are sampled uniformly over the visible surface, displaced by the groove depth profile, a
// zero-mean pebble texture and Gaussian noise, then placed in the scanner frame S by T_S_B. Logos
// (holes with no returns), a holder cap, a one-sided view, uniform outliers and floating blobs make
// the hard cases of a real scan.
//
//   inkcell::sim::ScanSimOptions options;
//   options.seed = 7;
//   options.logos = 1;
//   absl::StatusOr<inkcell::sim::SimulatedScan> scan = inkcell::sim::SimulateScan(options);
//   // scan->cloud: points in file units (mm or m); scan->truth: everything in mm, frame S.
//
// Ball frame B (matches the scan stage's frame): origin at the sphere centre; X is the polar axis
// where the two great-circle rings cross (the poles are ±X); ring-1 lies in the XY plane (axis Z),
// ring-2 in the XZ plane (axis Y).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "Eigen/Geometry"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/point_cloud.h"
#include "sim/scan/seam_layout.h"

namespace inkcell::sim {

/// Groove networks.
enum class GroovePattern {
  /// The seed paper's ball: ring-1, ring-2 and one loop (axis (0,1,1)/√2, 60°) that crosses each
  /// ring twice.
  kPaper,
  /// A standard 8-panel ball: ring-1, ring-2 and two loops around ±Z (50°), each crossing
  /// ring-2 twice.
  kEightPanel,
  /// A 12-panel ball: ring-1, ring-2 and four loops around ±Y and ±Z (40°).
  kTwelvePanel,
  /// The classic 8-panel basketball: equator (ring-1, XY plane) and meridian (ring-2, XZ plane)
  /// crossing at ±X, and two curved seams, one on each side of the equator, at latitude
  /// ±45°·sin²(longitude): each touches the equator tangentially at ±X, where the meridian
  /// crosses it, so four grooves meet there; for ±15° of longitude around each junction a curved
  /// seam lies within one groove width (6 mm) of the equator.
  kClassicEight,
  /// The same with a gap: latitude ±(2.5° + 45°·sin²(longitude)); the curved seams cross the
  /// meridian 2.5° from the equator and never touch it.
  kClassicEightGap,
  /// A 12-panel ball with curved, non-planar seams: ring-1, ring-2 and four loops around ±Y, ±Z
  /// whose angular radius is 36° + 4°·sin(3ψ) (ψ: azimuth about the loop's axis).
  kTwelveCurved,
  /// ring-1, ring-2 and a third great circle (ring-3) crossing ring-1 at ±Y at a shallow angle
  /// (ScanSimOptions::crossing_deg, 5–20°).
  kShallowCrossing,
  /// ring-1, ring-2 and a loop that runs beside ring-1, 9 mm centre to centre at its closest
  /// (less than two groove widths) and within 12 mm of it for about 100 mm.
  kSideBySide,
  /// ring-1, ring-2 and a curved, non-planar seam (ring-3) crossing ring-1 at ±Y at a shallow
  /// angle (ScanSimOptions::crossing_deg, 1–30°): latitude a·sin ψ − 0.06·sin 3ψ above ring-1
  /// (ψ: longitude from +Y, a = tan(crossing) + 0.18), so it bends away from ring-1 on both sides
  /// of each crossing (geodesic radius of curvature ≈ 300 mm 30-70 mm out) and crosses ring-2 at
  /// ±X at latitude ±(a + 0.06).
  kCurvedShallowCrossing,
};

/// "paper", "8panel", "12panel", "classic8", "classic8-gap", "12curved", "shallow",
/// "side-by-side" or "curved-shallow"; INVALID_ARGUMENT otherwise.
absl::StatusOr<GroovePattern> ParseGroovePattern(absl::string_view name);
absl::string_view GroovePatternName(GroovePattern pattern);
/// "paper", "eight_panel", "twelve_panel": names usable as GoogleTest parameter names.
std::string GroovePatternTestName(GroovePattern pattern);

/// One groove centreline in the ball frame: the unit vectors u with u·axis = cos(angular_radius).
struct GrooveCircle {
  std::string name;           ///< "ring-1", "ring-2", "loop-1", ...
  Eigen::Vector3d axis;       ///< unit vector, frame B
  double angular_radius_rad;  ///< π/2 for a great circle
};

/// The circles of a circle pattern (paper, 8panel, 12panel), rings first; empty for the layouts
/// whose seams are not circles (use PatternSeams).
std::vector<GrooveCircle> PatternCircles(GroovePattern pattern);

/// The centrelines of a pattern (`crossing_deg` for kShallowCrossing and
/// kCurvedShallowCrossing), frame B,
/// unit vectors ≤ `spacing_rad` apart, rings first.
std::vector<Seam> PatternSeams(GroovePattern pattern, double crossing_deg, double spacing_rad);

/// Cross-section of a groove: depth below the surface as a function of the distance d from the
/// centreline (|d| ≤ width/2).
enum class GrooveProfile {
  kU,     ///< depth · cos²(π d / width): rounded
  kV,     ///< depth · (1 − 2|d|/width)
  kFlat,  ///< flat bottom over the middle half, steep cosine walls
};
absl::StatusOr<GrooveProfile> ParseGrooveProfile(absl::string_view name);  // "u", "v", "flat"

/// Everything the simulator can vary. Lengths in mm, angles in degrees where the name says so.
struct ScanSimOptions {
  std::uint64_t seed = 1;
  double radius_mm = 110.25;  ///< mean outer surface radius (size 5 ball)
  GroovePattern pattern = GroovePattern::kPaper;
  double groove_width_mm = 6.0;
  double groove_depth_mm = 1.5;
  GrooveProfile profile = GrooveProfile::kU;
  double pebble_amplitude_mm = 0.08;  ///< zero-mean texture amplitude on the panels (0 = smooth);
                                      ///< fades to 0 at the groove bottom (channels are smooth)
  double pebble_size_mm = 2.5;        ///< texture wavelength
  double noise_sigma_mm = 0.03;       ///< isotropic Gaussian noise per coordinate
  double outlier_fraction = 0.0;      ///< share of points replaced by uniform outliers in the box
  int floating_blobs = 0;             ///< clusters of ~300 points 10–40 mm off the surface
  int logos = 0;                      ///< black-logo holes (no returns), placed inside panels
  double logo_radius_deg = 22.0;      ///< angular radius of each logo hole
  /// Unscanned cap (the holder) centred on the panel farthest from the grooves, or, clamped
  /// (clamp_axis_S), one on each clamped panel (the gripper's cups); degrees, 0 = none.
  double holder_cap_deg = 0.0;
  bool one_sided = false;   ///< only the half facing the scanner (+Z of S) is seen
  bool random_pose = true;  ///< random rotation and position of B in S
  /// With random_pose false: random rotation at the fixed position (145.15, −11.8859,
  /// −326.682) mm in S (where the default cell's scanner sees the ball holder).
  bool random_rotation = false;
  /// With random_pose false and this non-zero (a direction in S): the ball is clamped by a
  /// rotary gripper whose axis is this direction: B's antipodal pair of panel points farthest
  /// from every groove lies on it (where a loader clamps a ball: on panels), turned about it at
  /// random. Zero: random_rotation as above.
  Eigen::Vector3d clamp_axis_S = Eigen::Vector3d::Zero();
  double crossing_deg = 12.0;  ///< k(Curved)ShallowCrossing: ring-3's angle to ring-1, degrees
  /// Pillowed panels: each panel's surface is raised or lowered by a smooth random field of up
  /// to ±pillow_mm, rounding into the grooves over `pillow_round_mm` from the groove edge.
  double pillow_mm = 0.0;
  double pillow_round_mm = 12.0;
  /// Out of round: the ball is an ellipsoid with semi-axes R·(1 + out_of_round·(1, −1, 0.3))
  /// along X, Y, Z of B (0.005 = ±0.5 %).
  double out_of_round = 0.0;
  /// Faceted surface: the same surface as a mesh of flat triangles (an icosphere) with edges of
  /// about this length, mm; 0 = smooth.
  double facet_mm = 0.0;
  bool metres = false;           ///< write the cloud in metres instead of millimetres
  std::size_t points = 500'000;  ///< points in the cloud (outliers included)

  /// INVALID_ARGUMENT naming the field when a value is out of its sensible range.
  absl::Status Validate() const;
};

/// A groove centreline sampled densely (≤ 0.25 mm spacing) at the groove bottom (on an
/// out-of-round ball: on the ellipsoid).
struct TrueCentreline {
  std::string name;
  bool closed = true;
  std::vector<Eigen::Vector3d> points;  ///< frame S, mm, at radius R − depth
};

/// Ground truth of a simulated scan. Always millimetres, frame S.
struct ScanTruth {
  Eigen::Vector3d center_mm;  ///< sphere centre in S
  double radius_mm = 0;       ///< mean outer surface radius
  Eigen::Isometry3d T_S_B;    ///< ball frame in the scanner frame
  double groove_width_mm = 0;
  double groove_depth_mm = 0;
  std::string pattern;            ///< GroovePatternName
  std::string file_units = "mm";  ///< units of the cloud file: "mm" or "m"
  std::vector<TrueCentreline> centrelines;
  std::uint64_t seed = 0;
  std::size_t points = 0;    ///< points in the cloud
  std::size_t outliers = 0;  ///< of which uniform outliers and blob points
};

struct SimulatedScan {
  PointCloud cloud;  ///< frame S, in ScanTruth::file_units
  ScanTruth truth;
};

/// Generates a scan. Same options (including seed) ⇒ bit-identical output.
absl::StatusOr<SimulatedScan> SimulateScan(const ScanSimOptions& options);

/// The default cell's gripper axis (W (sin 0.6, cos 0.6, 0), cell.cc) seen from its scanner
/// (S = diag(1, −1, −1) of W).
inline const Eigen::Vector3d kCellClampAxisS{0.5646424733950354, -0.8253356149096783, 0.0};

/// The simulated cell's ball `index` (0-based) of a run seeded `run_seed`: the paper, 8-panel
/// and 12-panel patterns in turn, 0.05 mm noise, 1 % outliers, clamped in the default cell's
/// rotary gripper on its panel pair farthest from the grooves, turned about the gripper axis at
/// random (seed run_seed·1000 + index). The demo, the e2e tests and the soak scan these balls.
ScanSimOptions CellBallScanOptions(std::uint64_t run_seed, int index);

/// Truth as JSON: {"units":"mm","frame":"scan","sphere":{"center":[..],"radius":r},
/// "T_S_B":[[4x4 row-major]],"groove":{"width":w,"depth":d},"pattern":..,"file_units":..,
/// "seed":..,"points":..,"outliers":..,"centrelines":[{"name":..,"closed":true,"points":[[x,y,z],..]}]}
std::string TruthToJson(const ScanTruth& truth);
absl::StatusOr<ScanTruth> TruthFromJson(absl::string_view json_text);

}  // namespace inkcell::sim
