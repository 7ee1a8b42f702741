// Simulated 3D scans of grooved balls with exact ground truth.
//
// A ball of radius R (the mean outer surface) carries a network of grooves; every groove
// centreline is a circle on the sphere (a great circle for the rings, a small circle for the
// loops), described in the ball frame B by an axis and an angular radius. Points are sampled
// uniformly over the visible surface, displaced by the groove depth profile, a zero-mean pebble
// texture and Gaussian noise, then placed in the scanner frame S by T_S_B. Logos (holes with no
// returns), a holder cap, a one-sided view, uniform outliers and floating blobs make the hard
// cases of a real scan.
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
};

/// "paper", "8panel" or "12panel"; INVALID_ARGUMENT otherwise.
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

/// The circles of a pattern, rings first.
std::vector<GrooveCircle> PatternCircles(GroovePattern pattern);

/// Cross-section of a groove: depth below the surface as a function of the distance d from the
/// centreline (|d| ≤ width/2).
enum class GrooveProfile {
  kU,     ///< depth · cos²(π d / width): rounded
  kV,     ///< depth · (1 − 2|d|/width)
  kFlat,  ///< flat bottom over the middle half, cosine walls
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
  double holder_cap_deg = 0.0;        ///< unscanned cap (holder) centred on a panel; 0 = none
  bool one_sided = false;             ///< only the half facing the scanner (+Z of S) is seen
  bool random_pose = true;            ///< random rotation and position of B in S
  /// With random_pose false: random rotation at the fixed position (145.15, −11.8859,
  /// −326.682) mm in S (where the default cell's scanner sees the ball holder).
  bool random_rotation = false;
  bool metres = false;           ///< write the cloud in metres instead of millimetres
  std::size_t points = 500'000;  ///< points in the cloud (outliers included)

  /// INVALID_ARGUMENT naming the field when a value is out of its sensible range.
  absl::Status Validate() const;
};

/// A groove centreline sampled densely (≤ 0.25 mm spacing) at the groove bottom.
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

/// Truth as JSON: {"units":"mm","frame":"scan","sphere":{"center":[..],"radius":r},
/// "T_S_B":[[4x4 row-major]],"groove":{"width":w,"depth":d},"pattern":..,"file_units":..,
/// "seed":..,"points":..,"outliers":..,"centrelines":[{"name":..,"closed":true,"points":[[x,y,z],..]}]}
std::string TruthToJson(const ScanTruth& truth);
absl::StatusOr<ScanTruth> TruthFromJson(absl::string_view json_text);

}  // namespace inkcell::sim
