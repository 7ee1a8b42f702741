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
#include <cstdint>
#include <string>
#include <vector>

#include "Eigen/Geometry"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "services/motion/core/axes.h"
#include "services/motion/core/collision_model.h"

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
  std::array<double, kAxes> jerk{};     ///< rad/s³ (> 0; every 1 ms sample stays within it)
};

/// One slave of the cell's EtherCAT chain, by position (the cell file's optional "bus" section):
/// the identity it must have, what it is for, and where needed the PDO entries wanted and the
/// bit of each I/O signal. Without a bus section the chain is the default one (7 inkcell CSP
/// drives q1..q7, then the valve I/O with valve and e-stop on bit 0).
struct BusSlave {
  enum class Role { kAxis, kValveIo, kEstopInput };
  Role role = Role::kAxis;
  int axis = 1;  ///< kAxis: 1..7 (q1..q6 the robot, q7 the turntable)
  std::uint32_t vendor = 0;
  std::uint32_t product = 0;
  std::uint32_t revision = 0;
  std::uint32_t revision_mask = 0xFFFFFFFF;  ///< revision bits compared (0: any revision)
  /// kAxis: wanted RxPDO / TxPDO entries (index << 16 | subindex << 8 | bits), written where the
  /// drive lets the master configure its PDOs; empty: the drive's mapping as it is.
  std::vector<std::uint32_t> rx_pdo, tx_pdo;
  int valve_bit = 0;                   ///< kValveIo: output bit of the ink valve
  int estop_bit = 0;                   ///< kValveIo / kEstopInput: input bit; -1 none
  std::uint16_t axis_name_object = 0;  ///< kAxis: vendor object for the axis name; 0 none
  /// An ESI (ETG.2000 XML) file of the device, read at bring-up for what the entry does not
  /// spell out: identity, PDO entries, AssignActivate. LoadCell makes a relative path relative
  /// to the cell file. Empty: none.
  std::string esi;
  /// False when vendor/product/revision were left out because the ESI file gives them (its
  /// only device); then they are 0 here.
  bool identity_in_file = true;
  bool operator==(const BusSlave&) const = default;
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
  /// Where every trajectory starts and ends (rad, q1..q6 and the turntable q7; the table's
  /// angle modulo whole turns): the planner moves from it to the first path sample and from the
  /// last back to it, so each ball's execution starts where the previous one ended. Optional in
  /// the file ("park", 7 numbers); absent: home with the table at 0.
  std::array<double, kAxes> park{};
  /// The EtherCAT chain by position (index 0 = the first slave); empty: the default chain.
  std::vector<BusSlave> bus;
  /// The bodies every trajectory sample is checked against and the clearance it keeps
  /// (collision_model.h).
  CollisionModel collision;

  /// OK, or INVALID_ARGUMENT naming the first bad field and its value: every number finite;
  /// |a2|, |a3| in (50, 2000) mm; d1, d4, d5, d6 in (0, 1000] mm; per axis pos_min < pos_max and
  /// vel, acc, jerk > 0; transforms proper rigid (rotation orthonormal to 1e-6, det +1); valve
  /// delays in [0, 0.5] s; bus_cycle_s in [0.0001, 0.01] s; home within the position limits;
  /// park within the position limits; bus empty or ≤ 72 slaves with every axis 1..7 exactly once,
  /// exactly one valve_io, bits in [0, 8191] (e-stop −1 for none), axis_name_object 0 or in
  /// 0x2000..0x5FFF; the collision model as CollisionModel::Validate says.
  absl::Status Validate() const;
};

/// Where a scanned ball is in W with the turntable at `table_rad`: T_W_T · Rz(table_rad) ·
/// T_W_T⁻¹ · T_W_S · T_S_B (T_W_S the scanner placement the scan was taken with). At the park
/// angle it is where every trajectory starts and ends — where the inspection camera sees it.
Eigen::Isometry3d BallInCell(const Cell& cell, const Eigen::Isometry3d& T_W_S,
                             const Eigen::Isometry3d& T_S_B, double table_rad);

/// The built-in default cell (also in deploy/cells/default.json, which must stay equal to it):
/// ball centre at W (520, 0, 130) mm on a turntable at W (520, 0, −150), pen 120 mm along the
/// flange z axis, home with the pen tip at W (520, 0, 330) pointing straight down, park with the
/// arm folded close over the ball (the shortest park moves under 30 mm of clearance to the ball;
/// tools/bench/park_pose_bench.cc); the collision model DefaultCollisionModel(robot, T_F_P,
/// T_T_B).
Cell DefaultCell();
/// Reads and validates a cell JSON file. NOT_FOUND when the file cannot be opened;
/// INVALID_ARGUMENT (prefixed with the path) for malformed JSON, a missing or unknown key, a
/// wrong type or a value Validate() rejects.
absl::StatusOr<Cell> LoadCell(const std::string& path);
/// Parses and validates cell JSON. Keys (all required except "description"): "name",
/// "description", "robot" {d1, a2, a3, d4, d5, d6} (mm), "limits" {pos_min, pos_max, vel, acc,
/// jerk} (arrays of 7 numbers: joints 1–6 then the turntable; rad, rad/s, rad/s², rad/s³),
/// "T_F_P", "T_W_T", "T_T_B", "T_W_S" (4×4 row-major, mm), "valve_on_delay_s",
/// "valve_off_delay_s", "bus_cycle_s" (s), "home" (6 numbers, rad); optional "bus" {"slaves":
/// [{"position": 1, "role": "axis"|"valve_io"|"estop_input", "axis": 1..7, "vendor",
/// "product", "revision", optional "revision_mask", "rx_pdo", "tx_pdo", "valve_bit",
/// "estop_bit", "axis_name_object", "esi"}]} — identities and PDO entries as numbers or "0x…" hex
/// strings, positions 1, 2, … in order; with "esi" (an ESI file path) vendor/product/revision
/// may all be left out for a file of one device; optional "park" (7 numbers, rad; absent: home
/// and table 0); optional "collision" (CollisionModelFromJson's
/// object; absent: DefaultCollisionModel of the file's robot, pen and holder). Unknown keys at any
/// level are INVALID_ARGUMENT so a typo cannot pass silently.
absl::StatusOr<Cell> CellFromJson(absl::string_view text);
/// The JSON text CellFromJson reads (keys in the order above, doubles in shortest round-trip
/// form, so CellFromJson(CellToJson(c)) reproduces c exactly).
std::string CellToJson(const Cell& cell);

}  // namespace inkcell::motion
