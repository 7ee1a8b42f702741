#include "services/motion/core/cell.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <initializer_list>
#include <numbers>
#include <span>
#include <string>
#include <utility>

#include "absl/strings/str_cat.h"
#include "common/file_util.h"
#include "common/json_util.h"
#include "common/status_macros.h"
#include "nlohmann/json.hpp"

namespace inkcell::motion {
namespace {

using nlohmann::json;

constexpr const char* kAxisLimitNames[] = {"pos_min", "pos_max", "vel", "acc", "jerk"};
constexpr const char* kGeometryNames[] = {"d1", "a2", "a3", "d4", "d5", "d6"};
constexpr std::size_t kMaxCellFileBytes = std::size_t{1} << 20;

// ---- Validation -------------------------------------------------------------------------------

absl::Status Invalid(absl::string_view field, double value, absl::string_view requirement) {
  return absl::InvalidArgumentError(
      absl::StrCat("cell field '", field, "' = ", value, " ", requirement));
}

absl::Status Finite(absl::string_view field, double v) {
  if (!std::isfinite(v)) return Invalid(field, v, "must be a finite number");
  return absl::OkStatus();
}

// v in [lo, hi] (closed) after a finiteness check.
absl::Status InRange(absl::string_view field, double v, double lo, double hi,
                     absl::string_view unit) {
  INKCELL_RETURN_IF_ERROR(Finite(field, v));
  if (v < lo || v > hi) {
    return Invalid(field, v, absl::StrCat("must be in [", lo, ", ", hi, "] ", unit));
  }
  return absl::OkStatus();
}

absl::Status ValidateTransform(absl::string_view field, const Eigen::Isometry3d& T) {
  const Eigen::Matrix4d& m = T.matrix();
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) {
      INKCELL_RETURN_IF_ERROR(Finite(absl::StrCat(field, "[", r, "][", c, "]"), m(r, c)));
    }
  }
  const Eigen::Matrix3d R = m.topLeftCorner<3, 3>();
  const double orth = (R * R.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (orth > 1e-6 || R.determinant() < 0) {
    return absl::InvalidArgumentError(absl::StrCat(
        "cell field '", field, "' rotation part is not a proper rotation (|R·Rᵀ − I| = ", orth,
        ", det = ", R.determinant(), ")"));
  }
  if (m.row(3) != Eigen::RowVector4d(0, 0, 0, 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("cell field '", field, "' last row must be [0, 0, 0, 1]"));
  }
  return absl::OkStatus();
}

std::array<double, 6> GeometryValues(const RobotGeometry& g) {
  return {g.d1, g.a2, g.a3, g.d4, g.d5, g.d6};
}

// The five limit arrays in kAxisLimitNames order.
std::array<std::array<double, 7>*, 5> LimitArrays(AxisLimits& l) {
  return {&l.pos_min, &l.pos_max, &l.vel, &l.acc, &l.jerk};
}
std::array<const std::array<double, 7>*, 5> LimitArrays(const AxisLimits& l) {
  return {&l.pos_min, &l.pos_max, &l.vel, &l.acc, &l.jerk};
}

// ---- JSON reading -----------------------------------------------------------------------------

// `j` must be an object holding every key of `required`, optionally keys of `optional`, and
// nothing else.
absl::Status CheckObject(const json& j, absl::string_view field,
                         std::initializer_list<const char*> required,
                         std::initializer_list<const char*> optional = {}) {
  if (!j.is_object()) {
    return absl::InvalidArgumentError(absl::StrCat("cell field '", field, "' must be an object"));
  }
  for (const auto& [key, value] : j.items()) {
    auto same = [&](const char* k) { return key == k; };
    if (std::none_of(required.begin(), required.end(), same) &&
        std::none_of(optional.begin(), optional.end(), same)) {
      return absl::InvalidArgumentError(absl::StrCat(
          "unknown cell field '", field.empty() ? "" : absl::StrCat(field, "."), key, "'"));
    }
  }
  for (const char* key : required) {
    if (!j.contains(key)) {
      return absl::InvalidArgumentError(absl::StrCat(
          "missing cell field '", field.empty() ? "" : absl::StrCat(field, "."), key, "'"));
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<double> Number(const json& j, absl::string_view field) {
  if (!j.is_number()) {
    return absl::InvalidArgumentError(
        absl::StrCat("cell field '", field, "' must be a number, got ", j.dump()));
  }
  const double v = j.get<double>();
  INKCELL_RETURN_IF_ERROR(Finite(field, v));
  return v;
}

absl::Status NumberArray(const json& j, absl::string_view field, std::span<double> out) {
  if (!j.is_array() || j.size() != out.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat("cell field '", field, "' must be an array of ", out.size(), " numbers"));
  }
  for (std::size_t i = 0; i < out.size(); ++i) {
    INKCELL_ASSIGN_OR_RETURN(out[i], Number(j[i], absl::StrCat(field, "[", i, "]")));
  }
  return absl::OkStatus();
}

absl::StatusOr<Eigen::Isometry3d> Transform(const json& j, absl::string_view field) {
  absl::StatusOr<Eigen::Isometry3d> T = IsometryFromJson(j, field);
  if (!T.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("cell field ", T.status().message()));
  }
  return T;
}

constexpr const char* kRoleNames[] = {"axis", "valve_io", "estop_input"};
constexpr std::size_t kMaxBusSlaves = 72;
constexpr int kMaxIoBit = 8191;

// An unsigned 32-bit field: a JSON integer or a "0x…" hex string (identities read as hex).
absl::StatusOr<std::uint32_t> U32(const json& j, absl::string_view field) {
  if (j.is_number_unsigned()) {
    const std::uint64_t v = j.get<std::uint64_t>();
    if (v <= 0xFFFFFFFFu) return static_cast<std::uint32_t>(v);
  } else if (j.is_string()) {
    const std::string t = j.get<std::string>();
    if (t.size() > 2 && t.size() <= 10 && t[0] == '0' && (t[1] == 'x' || t[1] == 'X') &&
        std::all_of(t.begin() + 2, t.end(),
                    [](char c) { return std::isxdigit(static_cast<unsigned char>(c)) != 0; })) {
      return static_cast<std::uint32_t>(std::stoul(t.substr(2), nullptr, 16));
    }
  }
  return absl::InvalidArgumentError(absl::StrCat("cell field '", field,
                                                 "' must be an unsigned 32-bit integer or a "
                                                 "\"0x…\" hex string, got ",
                                                 j.dump().substr(0, 64)));
}

absl::StatusOr<int> Int(const json& j, absl::string_view field) {
  if (!j.is_number_integer()) {
    return absl::InvalidArgumentError(
        absl::StrCat("cell field '", field, "' must be an integer, got ", j.dump().substr(0, 64)));
  }
  const std::int64_t v = j.get<std::int64_t>();
  if (v < -1000000 || v > 1000000) {
    return absl::InvalidArgumentError(
        absl::StrCat("cell field '", field, "' = ", v, " is out of range"));
  }
  return static_cast<int>(v);
}

std::string Hex(std::uint32_t v) {
  char b[16];
  std::snprintf(b, sizeof b, "0x%08X", v);
  return b;
}

absl::StatusOr<std::vector<BusSlave>> BusFromJson(const json& j) {
  INKCELL_RETURN_IF_ERROR(CheckObject(j, "bus", {"slaves"}));
  const json& list = j["slaves"];
  if (!list.is_array() || list.size() > kMaxBusSlaves) {
    return absl::InvalidArgumentError(absl::StrCat(
        "cell field 'bus.slaves' must be an array of at most ", kMaxBusSlaves, " slaves"));
  }
  std::vector<BusSlave> bus;
  for (std::size_t i = 0; i < list.size(); ++i) {
    const json& e = list[i];
    const std::string f = absl::StrCat("bus.slaves[", i, "]");
    // With an ESI file the identity may come from it (a file of one device).
    const bool esi = e.is_object() && e.contains("esi");
    const bool identity_in_file =
        !esi || e.contains("vendor") || e.contains("product") || e.contains("revision");
    INKCELL_RETURN_IF_ERROR(
        identity_in_file ? CheckObject(e, f, {"position", "role", "vendor", "product", "revision"},
                                       {"axis", "revision_mask", "rx_pdo", "tx_pdo", "valve_bit",
                                        "estop_bit", "axis_name_object", "esi"})
                         : CheckObject(e, f, {"position", "role"},
                                       {"axis", "revision_mask", "rx_pdo", "tx_pdo", "valve_bit",
                                        "estop_bit", "axis_name_object", "esi"}));
    BusSlave b;
    b.identity_in_file = identity_in_file;
    INKCELL_ASSIGN_OR_RETURN(int position, Int(e["position"], f + ".position"));
    if (position != static_cast<int>(i) + 1) {
      return absl::InvalidArgumentError(absl::StrCat("cell field '", f, ".position' = ", position,
                                                     ": slaves are listed by position, expected ",
                                                     i + 1));
    }
    const json& role = e["role"];
    const auto* r = std::find_if(std::begin(kRoleNames), std::end(kRoleNames),
                                 [&](const char* n) { return role.is_string() && role == n; });
    if (r == std::end(kRoleNames)) {
      return absl::InvalidArgumentError(absl::StrCat("cell field '", f,
                                                     ".role' = ", role.dump().substr(0, 64),
                                                     " must be \"axis\", \"valve_io\" or "
                                                     "\"estop_input\""));
    }
    b.role = static_cast<BusSlave::Role>(r - std::begin(kRoleNames));
    if (b.role == BusSlave::Role::kAxis) {
      if (!e.contains("axis")) {
        return absl::InvalidArgumentError(absl::StrCat("missing cell field '", f, ".axis'"));
      }
      INKCELL_ASSIGN_OR_RETURN(b.axis, Int(e["axis"], f + ".axis"));
    } else if (e.contains("axis")) {
      return absl::InvalidArgumentError(
          absl::StrCat("cell field '", f, ".axis' is for role axis only"));
    }
    if (b.identity_in_file) {
      INKCELL_ASSIGN_OR_RETURN(b.vendor, U32(e["vendor"], f + ".vendor"));
      INKCELL_ASSIGN_OR_RETURN(b.product, U32(e["product"], f + ".product"));
      INKCELL_ASSIGN_OR_RETURN(b.revision, U32(e["revision"], f + ".revision"));
    }
    if (esi) {
      const json& p = e["esi"];
      if (!p.is_string() || p.get<std::string>().empty() || p.get<std::string>().size() > 4096) {
        return absl::InvalidArgumentError(
            absl::StrCat("cell field '", f, ".esi' must be a file path (1..4096 bytes), got ",
                         p.dump().substr(0, 64)));
      }
      b.esi = p.get<std::string>();
    }
    if (e.contains("revision_mask")) {
      INKCELL_ASSIGN_OR_RETURN(b.revision_mask, U32(e["revision_mask"], f + ".revision_mask"));
    }
    for (const auto& [key, out] :
         {std::pair<const char*, std::vector<std::uint32_t>*>{"rx_pdo", &b.rx_pdo},
          {"tx_pdo", &b.tx_pdo}}) {
      if (!e.contains(key)) continue;
      const json& a = e[key];
      if (!a.is_array() || a.size() > 64) {
        return absl::InvalidArgumentError(
            absl::StrCat("cell field '", f, ".", key, "' must be an array of at most 64 entries"));
      }
      for (std::size_t k = 0; k < a.size(); ++k) {
        INKCELL_ASSIGN_OR_RETURN(std::uint32_t v,
                                 U32(a[k], absl::StrCat(f, ".", key, "[", k, "]")));
        out->push_back(v);
      }
    }
    if (e.contains("valve_bit")) {
      INKCELL_ASSIGN_OR_RETURN(b.valve_bit, Int(e["valve_bit"], f + ".valve_bit"));
    }
    if (e.contains("estop_bit")) {
      INKCELL_ASSIGN_OR_RETURN(b.estop_bit, Int(e["estop_bit"], f + ".estop_bit"));
    }
    if (e.contains("axis_name_object")) {
      INKCELL_ASSIGN_OR_RETURN(std::uint32_t o,
                               U32(e["axis_name_object"], f + ".axis_name_object"));
      if (o > 0xFFFF) {
        return absl::InvalidArgumentError(absl::StrCat(
            "cell field '", f, ".axis_name_object' = ", Hex(o), " is not an object index"));
      }
      b.axis_name_object = static_cast<std::uint16_t>(o);
    }
    bus.push_back(std::move(b));
  }
  return bus;
}

absl::Status ValidateBus(const std::vector<BusSlave>& bus) {
  if (bus.empty()) return absl::OkStatus();
  if (bus.size() > kMaxBusSlaves) {
    return absl::InvalidArgumentError(absl::StrCat("cell field 'bus.slaves' has ", bus.size(),
                                                   " slaves, at most ", kMaxBusSlaves));
  }
  std::array<int, kAxes> seen{};
  int valves = 0;
  for (std::size_t i = 0; i < bus.size(); ++i) {
    const BusSlave& b = bus[i];
    const std::string f = absl::StrCat("bus.slaves[", i, "]");
    if (b.role == BusSlave::Role::kAxis) {
      if (b.axis < 1 || b.axis > kAxes)
        return Invalid(f + ".axis", b.axis, absl::StrCat("must be in [1, ", kAxes, "]"));
      if (seen[b.axis - 1]++) return Invalid(f + ".axis", b.axis, "is given twice");
      if (b.axis_name_object != 0 && (b.axis_name_object < 0x2000 || b.axis_name_object > 0x5FFF)) {
        return absl::InvalidArgumentError(
            absl::StrCat("cell field '", f, ".axis_name_object' = ", Hex(b.axis_name_object),
                         " is not a vendor object (0x2000..0x5FFF)"));
      }
    }
    if (b.role == BusSlave::Role::kValveIo) ++valves;
    if (b.valve_bit < 0 || b.valve_bit > kMaxIoBit)
      return Invalid(f + ".valve_bit", b.valve_bit,
                     absl::StrCat("must be in [0, ", kMaxIoBit, "]"));
    if (b.estop_bit < -1 || b.estop_bit > kMaxIoBit)
      return Invalid(f + ".estop_bit", b.estop_bit,
                     absl::StrCat("must be in [-1, ", kMaxIoBit, "] (-1: none)"));
  }
  for (int a = 0; a < kAxes; ++a) {
    if (!seen[a])
      return absl::InvalidArgumentError(
          absl::StrCat("cell field 'bus.slaves' has no slave for axis ", a + 1));
  }
  if (valves != 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("cell field 'bus.slaves' has ", valves, " valve_io slaves, expected 1"));
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status Cell::Validate() const {
  if (name.empty()) return absl::InvalidArgumentError("cell field 'name' is empty");

  const std::array<double, 6> geo = GeometryValues(robot);
  for (int i = 0; i < 6; ++i) {
    const std::string field = absl::StrCat("robot.", kGeometryNames[i]);
    INKCELL_RETURN_IF_ERROR(Finite(field, geo[i]));
    if (i == 1 || i == 2) {  // a2, a3: the two arm links, either sign (UR convention negative)
      if (!(std::abs(geo[i]) > 50.0 && std::abs(geo[i]) < 2000.0)) {
        return Invalid(field, geo[i], "must have a magnitude in (50, 2000) mm (metres given?)");
      }
    } else if (!(geo[i] > 0.0 && geo[i] <= 1000.0)) {  // d1, d4, d5, d6: offsets
      return Invalid(field, geo[i], "must be in (0, 1000] mm");
    }
  }

  const std::array<const std::array<double, 7>*, 5> arrays = LimitArrays(limits);
  for (int a = 0; a < 5; ++a) {
    for (int i = 0; i < 7; ++i) {
      const std::string field = absl::StrCat("limits.", kAxisLimitNames[a], "[", i, "]");
      const double v = (*arrays[a])[i];
      INKCELL_RETURN_IF_ERROR(Finite(field, v));
      if (a >= 2 && !(v > 0.0)) return Invalid(field, v, "must be > 0");
    }
  }
  for (int i = 0; i < 7; ++i) {
    if (!(limits.pos_min[i] < limits.pos_max[i])) {
      return absl::InvalidArgumentError(
          absl::StrCat("cell field 'limits.pos_min[", i, "]' = ", limits.pos_min[i],
                       " must be below 'limits.pos_max[", i, "]' = ", limits.pos_max[i]));
    }
  }

  for (const auto& [field, T] : {std::pair<const char*, const Eigen::Isometry3d*>{"T_F_P", &T_F_P},
                                 {"T_W_T", &T_W_T},
                                 {"T_T_B", &T_T_B},
                                 {"T_W_S", &T_W_S}}) {
    INKCELL_RETURN_IF_ERROR(ValidateTransform(field, *T));
  }

  INKCELL_RETURN_IF_ERROR(InRange("valve_on_delay_s", valve_on_delay_s, 0.0, 0.5, "s"));
  INKCELL_RETURN_IF_ERROR(InRange("valve_off_delay_s", valve_off_delay_s, 0.0, 0.5, "s"));
  INKCELL_RETURN_IF_ERROR(InRange("bus_cycle_s", bus_cycle_s, 0.0001, 0.01, "s"));

  for (int i = 0; i < 6; ++i) {
    const std::string field = absl::StrCat("home[", i, "]");
    INKCELL_RETURN_IF_ERROR(Finite(field, home[i]));
    if (home[i] < limits.pos_min[i] || home[i] > limits.pos_max[i]) {
      return Invalid(field, home[i],
                     absl::StrCat("is outside the joint limits [", limits.pos_min[i], ", ",
                                  limits.pos_max[i], "] rad"));
    }
  }
  for (int i = 0; i < kAxes; ++i) {
    const std::string field = absl::StrCat("park[", i, "]");
    INKCELL_RETURN_IF_ERROR(Finite(field, park[i]));
    if (park[i] < limits.pos_min[i] || park[i] > limits.pos_max[i]) {
      return Invalid(field, park[i],
                     absl::StrCat("is outside the axis limits [", limits.pos_min[i], ", ",
                                  limits.pos_max[i], "] rad"));
    }
  }
  INKCELL_RETURN_IF_ERROR(collision.Validate());
  return ValidateBus(bus);
}

Eigen::Isometry3d BallInCell(const Cell& cell, const Eigen::Isometry3d& T_W_S,
                             const Eigen::Isometry3d& T_S_B, double table_rad) {
  return cell.T_W_T * Eigen::AngleAxisd(table_rad, Eigen::Vector3d::UnitZ()) *
         cell.T_W_T.inverse() * T_W_S * T_S_B;
}

Cell DefaultCell() {
  constexpr double kTwoPi = 2.0 * std::numbers::pi;
  Cell c;
  c.name = "default";
  c.description =
      "Default inking cell. The robot geometry is an approximation of a ~900 mm-reach UR-family "
      "collaborative arm of the SIASUN GCR5-910 class, not its data sheet. mm, rad, s.";
  // The RobotGeometry defaults: an approximation of a ~900 mm-reach collaborative arm of the
  // SIASUN GCR5-910 class (UR-family kinematics), not its data sheet.
  c.robot = RobotGeometry{};
  for (int i = 0; i < 6; ++i) {
    c.limits.pos_min[i] = -kTwoPi;
    c.limits.pos_max[i] = kTwoPi;
    c.limits.vel[i] = 3.14;
    c.limits.acc[i] = 15.0;
    c.limits.jerk[i] = 500.0;
  }
  c.limits.pos_min[6] = -1000.0;  // the turntable turns continuously
  c.limits.pos_max[6] = 1000.0;
  c.limits.vel[6] = 6.28;
  c.limits.acc[6] = 20.0;
  c.limits.jerk[6] = 500.0;

  c.T_F_P = Eigen::Isometry3d::Identity();
  c.T_F_P.translation() = Eigen::Vector3d(0.0, 0.0, 120.0);  // pen tip on the flange z axis
  // The ball is clamped by a rotary gripper on a horizontal axis through its centre at
  // W (520, 0, 130), as in the seed paper's cell: turning the ball brings every groove but the
  // clamped panels to the upper side, where the arm reaches it from above. (A turntable under the
  // ball leaves everything below about −45° latitude out of reach: the arm's links meet the ball
  // and the table there.) T's x and y are turned about the axis so that the motion planner's
  // preferred azimuth (MotionOptions::preferred_azimuth_rad, 3.40 rad) points 40° from straight
  // up towards the robot: the contact point is kept on the ball's upper side, facing the arm.
  // (At 20° the 8- and 12-panel balls needed the −0.35 rad offset on most curves, 5 and 9 choices
  // solved; at 40° the first choice is clear on paper, 8- and 12-panel balls of seeds 2-4.)
  {
    constexpr double kTowardRobot = 0.7, kPreferredAzimuth = 3.40;
    // The axis turned 0.6 rad from W y towards W x: along W y it is parallel to the arm's
    // shoulder and elbow axes, and a groove near a clamped panel, whose normal then points along
    // it, puts the wrist in its singularity (q5 = 0) at every table angle.
    constexpr double kGripperYawRad = 0.6;
    const double g = -kTowardRobot - kPreferredAzimuth;
    const Eigen::Vector3d x(std::sin(g), 0.0, std::cos(g)), z = Eigen::Vector3d::UnitY();
    Eigen::Matrix3d R;
    R << x, z.cross(x), z;
    c.T_W_T = Eigen::Isometry3d::Identity();
    c.T_W_T.linear() = Eigen::AngleAxisd(-kGripperYawRad, Eigen::Vector3d::UnitZ()) * R;
    c.T_W_T.translation() = Eigen::Vector3d(520.0, 0.0, 130.0);
  }
  c.T_T_B = Eigen::Isometry3d::Identity();  // the ball centre on the gripper axis
  // Scanner looking down (x kept, y and z flipped), placed so that the S point
  // (145.15, −11.8859, −326.682), where the simulator puts a ball with a fixed pose, maps to the
  // ball centre W (520, 0, 130): t = (520, 0, 130) − R·c_S.
  c.T_W_S = Eigen::Isometry3d::Identity();
  c.T_W_S.linear() = Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();
  c.T_W_S.translation() = Eigen::Vector3d(374.85, -11.8859, -196.682);

  c.valve_on_delay_s = 0.015;
  c.valve_off_delay_s = 0.010;
  c.bus_cycle_s = 0.001;
  // Pen tip at W (520, 0, 330), 200 mm above the ball centre, pointing straight down: the
  // branch-7 solution (shoulder bit 1, wrist q5 < 0, elbow q3 < 0; elbow up and forward) of the
  // flange pose (R = diag(1, −1, −1), p = (520, 0, 450)), with q6 set to 0 (q6 only turns the
  // pen about its own axis). kinematics_test/cell_test check it by forward kinematics.
  c.home = {0.25924013709247351, -2.0238263758602884, -1.1953268340730792,
            1.648356883138471,   -1.5707963267948966, 0.0};
  // Park: the pen 137 mm above the ball centre and 277 mm from it on the robot's side, the
  // gripper at 0 — where `park_pose_bench --search` puts it (the pose 30 mm clear of the largest
  // simulated ball, 110.2 mm fitted, and every park move of its 30 balls 10 mm clear): the mean
  // park moves per ball (to the start and back) take 1.49 s from here against 2.69 s from the
  // pose folded over the ball that the turntable cell used. (Searched with the gripper axis
  // along W y; with its 0.6 rad yaw and the contact 40° towards the robot the moves take 1.69 s
  // a ball from here, every one ≥ 10 mm clear; a search with the yaw found 1.62 s: kept.)
  c.park = {0.2592, -2.0301, -1.8578, 1.3671, -1.8833, 0.0, 0.0};
  c.collision = DefaultCollisionModel(c.robot, c.T_F_P, c.T_W_T, c.T_T_B);
  return c;
}

absl::StatusOr<Cell> CellFromJson(absl::string_view text) {
  const json j = json::parse(text.begin(), text.end(), nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return absl::InvalidArgumentError("cell is not valid JSON");
  INKCELL_RETURN_IF_ERROR(
      CheckObject(j, "",
                  {"name", "robot", "limits", "T_F_P", "T_W_T", "T_T_B", "T_W_S",
                   "valve_on_delay_s", "valve_off_delay_s", "bus_cycle_s", "home"},
                  {"description", "park", "bus", "collision"}));
  Cell c;
  if (!j["name"].is_string()) {
    return absl::InvalidArgumentError(
        absl::StrCat("cell field 'name' must be a string, got ", j["name"].dump()));
  }
  c.name = j["name"].get<std::string>();
  if (j.contains("description")) {
    if (!j["description"].is_string()) {
      return absl::InvalidArgumentError(
          absl::StrCat("cell field 'description' must be a string, got ", j["description"].dump()));
    }
    c.description = j["description"].get<std::string>();
  }

  const json& robot = j["robot"];
  INKCELL_RETURN_IF_ERROR(CheckObject(robot, "robot", {"d1", "a2", "a3", "d4", "d5", "d6"}));
  std::array<double*, 6> geo = {&c.robot.d1, &c.robot.a2, &c.robot.a3,
                                &c.robot.d4, &c.robot.d5, &c.robot.d6};
  for (int i = 0; i < 6; ++i) {
    INKCELL_ASSIGN_OR_RETURN(
        *geo[i], Number(robot[kGeometryNames[i]], absl::StrCat("robot.", kGeometryNames[i])));
  }

  const json& limits = j["limits"];
  INKCELL_RETURN_IF_ERROR(
      CheckObject(limits, "limits", {"pos_min", "pos_max", "vel", "acc", "jerk"}));
  const std::array<std::array<double, 7>*, 5> arrays = LimitArrays(c.limits);
  for (int a = 0; a < 5; ++a) {
    INKCELL_RETURN_IF_ERROR(NumberArray(limits[kAxisLimitNames[a]],
                                        absl::StrCat("limits.", kAxisLimitNames[a]), *arrays[a]));
  }

  INKCELL_ASSIGN_OR_RETURN(c.T_F_P, Transform(j["T_F_P"], "T_F_P"));
  INKCELL_ASSIGN_OR_RETURN(c.T_W_T, Transform(j["T_W_T"], "T_W_T"));
  INKCELL_ASSIGN_OR_RETURN(c.T_T_B, Transform(j["T_T_B"], "T_T_B"));
  INKCELL_ASSIGN_OR_RETURN(c.T_W_S, Transform(j["T_W_S"], "T_W_S"));
  INKCELL_ASSIGN_OR_RETURN(c.valve_on_delay_s, Number(j["valve_on_delay_s"], "valve_on_delay_s"));
  INKCELL_ASSIGN_OR_RETURN(c.valve_off_delay_s,
                           Number(j["valve_off_delay_s"], "valve_off_delay_s"));
  INKCELL_ASSIGN_OR_RETURN(c.bus_cycle_s, Number(j["bus_cycle_s"], "bus_cycle_s"));
  INKCELL_RETURN_IF_ERROR(NumberArray(j["home"], "home", c.home));
  if (j.contains("park")) {
    INKCELL_RETURN_IF_ERROR(NumberArray(j["park"], "park", c.park));
  } else {
    for (int i = 0; i < kRobotJoints; ++i) c.park[i] = c.home[i];
    c.park[kTurntableAxis] = 0.0;
  }
  if (j.contains("bus")) {
    INKCELL_ASSIGN_OR_RETURN(c.bus, BusFromJson(j["bus"]));
  }
  if (j.contains("collision")) {
    INKCELL_ASSIGN_OR_RETURN(c.collision, CollisionModelFromJson(j["collision"].dump()));
  } else {
    c.collision = DefaultCollisionModel(c.robot, c.T_F_P, c.T_W_T, c.T_T_B);
  }

  INKCELL_RETURN_IF_ERROR(c.Validate());
  return c;
}

absl::StatusOr<Cell> LoadCell(const std::string& path) {
  absl::StatusOr<std::string> text = ReadFileToString(path, kMaxCellFileBytes);
  if (!text.ok()) {
    return absl::Status(text.status().code(),
                        absl::StrCat("cell file '", path, "': ", text.status().message()));
  }
  absl::StatusOr<Cell> cell = CellFromJson(*text);
  if (!cell.ok()) {
    return absl::Status(cell.status().code(),
                        absl::StrCat("cell file '", path, "': ", cell.status().message()));
  }
  // ESI paths are relative to the cell file.
  const std::size_t slash = path.rfind('/');
  for (BusSlave& b : cell->bus) {
    if (!b.esi.empty() && b.esi[0] != '/' && slash != std::string::npos) {
      b.esi = path.substr(0, slash + 1) + b.esi;
    }
  }
  return cell;
}

std::string CellToJson(const Cell& cell) {
  // ordered_json keeps the keys in the order the header documents.
  using ordered_json = nlohmann::ordered_json;
  ordered_json j;
  j["name"] = cell.name;
  j["description"] = cell.description;
  const std::array<double, 6> geo = GeometryValues(cell.robot);
  ordered_json& robot = j["robot"] = ordered_json::object();
  for (int i = 0; i < 6; ++i) robot[kGeometryNames[i]] = geo[i];
  const std::array<const std::array<double, 7>*, 5> arrays = LimitArrays(cell.limits);
  ordered_json& limits = j["limits"] = ordered_json::object();
  for (int a = 0; a < 5; ++a) limits[kAxisLimitNames[a]] = *arrays[a];
  j["T_F_P"] = ordered_json(ToJson(cell.T_F_P));
  j["T_W_T"] = ordered_json(ToJson(cell.T_W_T));
  j["T_T_B"] = ordered_json(ToJson(cell.T_T_B));
  j["T_W_S"] = ordered_json(ToJson(cell.T_W_S));
  j["valve_on_delay_s"] = cell.valve_on_delay_s;
  j["valve_off_delay_s"] = cell.valve_off_delay_s;
  j["bus_cycle_s"] = cell.bus_cycle_s;
  j["home"] = cell.home;
  j["park"] = cell.park;
  j["collision"] = ordered_json::parse(CollisionModelToJson(cell.collision));
  if (!cell.bus.empty()) {
    ordered_json slaves = ordered_json::array();
    for (std::size_t i = 0; i < cell.bus.size(); ++i) {
      const BusSlave& b = cell.bus[i];
      ordered_json e;
      e["position"] = i + 1;
      e["role"] = kRoleNames[static_cast<int>(b.role)];
      if (b.role == BusSlave::Role::kAxis) e["axis"] = b.axis;
      if (!b.esi.empty()) e["esi"] = b.esi;
      if (b.identity_in_file) {
        e["vendor"] = Hex(b.vendor);
        e["product"] = Hex(b.product);
        e["revision"] = Hex(b.revision);
      }
      e["revision_mask"] = Hex(b.revision_mask);
      for (const auto& [key, v] :
           {std::pair<const char*, const std::vector<std::uint32_t>*>{"rx_pdo", &b.rx_pdo},
            {"tx_pdo", &b.tx_pdo}}) {
        if (v->empty()) continue;
        ordered_json a = ordered_json::array();
        for (std::uint32_t x : *v) a.push_back(Hex(x));
        e[key] = a;
      }
      if (b.role == BusSlave::Role::kValveIo) e["valve_bit"] = b.valve_bit;
      if (b.role != BusSlave::Role::kAxis) e["estop_bit"] = b.estop_bit;
      if (b.axis_name_object != 0) e["axis_name_object"] = Hex(b.axis_name_object);
      slaves.push_back(e);
    }
    j["bus"]["slaves"] = slaves;
  }
  return j.dump(2) + "\n";
}

}  // namespace inkcell::motion
