// The cell description: robot geometry and limits, pen, turntable, where the ball sits, the
// scanner placement, the ink valve and the bus cycle. Loaded from JSON (deploy/cells/*.json).
//
//   absl::StatusOr<inkcell::motion::Cell> cell =
//       inkcell::motion::LoadCell("deploy/cells/default.json");
//   inkcell::motion::Cell def = inkcell::motion::DefaultCell();  // the same, built in
//
// Units: millimetres, radians, seconds. Frames: W robot base, T turntable (origin on the table
// axis at the table surface, z up along the axis), S scanner, B ball, F robot flange.
#pragma once

#include <array>
#include <string>

#include "Eigen/Geometry"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "services/motion/core/axes.h"

namespace inkcell::motion {

/// UR-family 6R arm in standard Denavit–Hartenberg form (UR convention: a2, a3 negative, alpha =
/// {π/2, 0, 0, π/2, −π/2, 0}), mm.
struct RobotGeometry {
  double d1 = 162.5;   ///< base to shoulder height
  double a2 = -465.0;  ///< upper arm
  double a3 = -400.0;  ///< forearm
  double d4 = 133.3;   ///< shoulder offset: wrist-1 frame off the arm plane, along the q2 axis
  double d5 = 99.7;    ///< wrist 1 to wrist 2
  double d6 = 99.6;    ///< wrist 3 to flange
};

/// Per-axis limits; index 0–5 the robot joints, 6 the turntable.
struct AxisLimits {
  std::array<double, kAxes> pos_min{};  ///< rad
  std::array<double, kAxes> pos_max{};  ///< rad
  std::array<double, kAxes> vel{};      ///< rad/s (> 0)
  std::array<double, kAxes> acc{};      ///< rad/s² (> 0)
  std::array<double, kAxes> jerk{};     ///< rad/s³ (> 0; informational for now)
};

/// The whole cell. A default-constructed Cell has zero limits and identity transforms and does
/// not validate; start from DefaultCell() or LoadCell().
struct Cell {
  std::string name = "default";
  /// Free text carried through the JSON file (optional key "description").
  std::string description;
  /// An approximation of a 900 mm-reach collaborative arm in the SIASUN GCR5-910 class, not its
  /// data sheet.
  RobotGeometry robot;
  AxisLimits limits;
  Eigen::Isometry3d T_F_P = Eigen::Isometry3d::Identity();  ///< pen tip in the flange frame
  /// Turntable frame T in W at table angle 0; the table axis (q7) turns about T's z axis.
  Eigen::Isometry3d T_W_T = Eigen::Isometry3d::Identity();
  /// Ball frame in the turntable frame at table angle 0 (where the ball sat when scanned).
  Eigen::Isometry3d T_T_B = Eigen::Isometry3d::Identity();
  /// Scanner placement: maps scanner (S) coordinates into W.
  Eigen::Isometry3d T_W_S = Eigen::Isometry3d::Identity();
  double valve_on_delay_s = 0.015;   ///< command → ink flowing
  double valve_off_delay_s = 0.010;  ///< command → ink stopped
  double bus_cycle_s = 0.001;        ///< EtherCAT cycle = trajectory sample period, s
  /// Robot configuration the cell starts from and returns to (rad).
  std::array<double, 6> home{};

  /// OK, or INVALID_ARGUMENT naming the first bad field and its value: every number finite;
  /// |a2|, |a3| in (50, 2000) mm; d1, d4, d5, d6 in (0, 1000] mm; per axis pos_min < pos_max and
  /// vel, acc, jerk > 0; transforms proper rigid (rotation orthonormal to 1e-6, det +1); valve
  /// delays in [0, 0.5] s; bus_cycle_s in [0.0001, 0.01] s; home within the position limits.
  absl::Status Validate() const;
};

/// The built-in default cell (also in deploy/cells/default.json, which must stay equal to it):
/// ball centre at W (520, 0, 130) mm on a turntable at W (520, 0, −150), pen 120 mm along the
/// flange z axis, home with the pen tip at W (520, 0, 330) pointing straight down.
Cell DefaultCell();
/// Reads and validates a cell JSON file. NOT_FOUND when the file cannot be opened;
/// INVALID_ARGUMENT (prefixed with the path) for malformed JSON, a missing or unknown key, a
/// wrong type or a value Validate() rejects.
absl::StatusOr<Cell> LoadCell(const std::string& path);
/// Parses and validates cell JSON. Keys (all required except "description"): "name",
/// "description", "robot" {d1, a2, a3, d4, d5, d6} (mm), "limits" {pos_min, pos_max, vel, acc,
/// jerk} (arrays of 7 numbers: joints 1–6 then the turntable; rad, rad/s, rad/s², rad/s³),
/// "T_F_P", "T_W_T", "T_T_B", "T_W_S" (4×4 row-major, mm), "valve_on_delay_s",
/// "valve_off_delay_s", "bus_cycle_s" (s), "home" (6 numbers, rad). Unknown keys at any level
/// are INVALID_ARGUMENT so a typo cannot pass silently.
absl::StatusOr<Cell> CellFromJson(absl::string_view text);
/// The JSON text CellFromJson reads (keys in the order above, doubles in shortest round-trip
/// form, so CellFromJson(CellToJson(c)) reproduces c exactly).
std::string CellToJson(const Cell& cell);

}  // namespace inkcell::motion
