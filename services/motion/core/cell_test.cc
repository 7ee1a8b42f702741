#include "services/motion/core/cell.h"

#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "common/file_util.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"
#include "services/motion/core/kinematics.h"

namespace inkcell::motion {
namespace {

constexpr double kPi = std::numbers::pi;

std::string SourceRoot() {
  const std::string self = __FILE__;
  const std::string rel = "services/motion/core/cell_test.cc";
  EXPECT_TRUE(absl::EndsWith(self, rel)) << self;
  return self.substr(0, self.size() - rel.size());
}

std::string DefaultCellPath() { return SourceRoot() + "deploy/cells/default.json"; }

// Exact, field by field.
void ExpectCellsEqual(const Cell& a, const Cell& b) {
  EXPECT_EQ(a.name, b.name);
  EXPECT_EQ(a.description, b.description);
  EXPECT_EQ(a.robot.d1, b.robot.d1);
  EXPECT_EQ(a.robot.a2, b.robot.a2);
  EXPECT_EQ(a.robot.a3, b.robot.a3);
  EXPECT_EQ(a.robot.d4, b.robot.d4);
  EXPECT_EQ(a.robot.d5, b.robot.d5);
  EXPECT_EQ(a.robot.d6, b.robot.d6);
  EXPECT_EQ(a.limits.pos_min, b.limits.pos_min);
  EXPECT_EQ(a.limits.pos_max, b.limits.pos_max);
  EXPECT_EQ(a.limits.vel, b.limits.vel);
  EXPECT_EQ(a.limits.acc, b.limits.acc);
  EXPECT_EQ(a.limits.jerk, b.limits.jerk);
  EXPECT_EQ(a.T_F_P.matrix(), b.T_F_P.matrix());
  EXPECT_EQ(a.T_W_T.matrix(), b.T_W_T.matrix());
  EXPECT_EQ(a.T_T_B.matrix(), b.T_T_B.matrix());
  EXPECT_EQ(a.T_W_S.matrix(), b.T_W_S.matrix());
  EXPECT_EQ(a.valve_on_delay_s, b.valve_on_delay_s);
  EXPECT_EQ(a.valve_off_delay_s, b.valve_off_delay_s);
  EXPECT_EQ(a.bus_cycle_s, b.bus_cycle_s);
  EXPECT_EQ(a.home, b.home);
  EXPECT_EQ(a.bus, b.bus);
  EXPECT_EQ(a.collision, b.collision);
}

// The default cell's JSON with one edit applied.
std::string EditedDefaultJson(const std::function<void(nlohmann::json&)>& edit) {
  nlohmann::json j = nlohmann::json::parse(CellToJson(DefaultCell()));
  edit(j);
  return j.dump();
}

// The pen pose T_W_P for a tip at `tip` with the pen axis (tool z) along `axis`, turned by
// `roll` about it.
Eigen::Isometry3d PenPose(const Eigen::Vector3d& tip, const Eigen::Vector3d& axis, double roll) {
  const Eigen::Vector3d z = axis.normalized();
  const Eigen::Vector3d helper =
      std::abs(z.y()) < 0.9 ? Eigen::Vector3d::UnitY() : Eigen::Vector3d::UnitX();
  const Eigen::Vector3d x = helper.cross(z).normalized();
  Eigen::Matrix3d R;
  R.col(0) = x;
  R.col(1) = z.cross(x);
  R.col(2) = z;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = R * Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = tip;
  return T;
}

TEST(CellTest, DefaultCellIsValid) { EXPECT_TRUE(DefaultCell().Validate().ok()); }

TEST(CellTest, DefaultCellGeometry) {
  const Cell c = DefaultCell();
  const Eigen::Vector3d ball_centre = (c.T_W_T * c.T_T_B).translation();
  EXPECT_NEAR((ball_centre - Eigen::Vector3d(520, 0, 130)).norm(), 0.0, 1e-12);
  // The simulator's fixed ball centre in S lands on the ball centre in W.
  const Eigen::Vector3d c_S(145.15, -11.8859, -326.682);
  EXPECT_NEAR((c.T_W_S * c_S - ball_centre).norm(), 0.0, 1e-9);
  EXPECT_NEAR((c.T_W_S.linear().col(2) - Eigen::Vector3d(0, 0, -1)).norm(), 0.0, 0.0);
  // Home: pen tip 200 mm above the ball centre, pointing straight down, away from singularities.
  const Kinematics k(c.robot);
  const Eigen::Isometry3d T_W_P = k.Forward(c.home) * c.T_F_P;
  EXPECT_NEAR((T_W_P.translation() - Eigen::Vector3d(520, 0, 330)).norm(), 0.0, 1e-9);
  EXPECT_NEAR((T_W_P.linear().col(2) - Eigen::Vector3d(0, 0, -1)).norm(), 0.0, 1e-12);
  EXPECT_GT(k.WristSingularity(c.home), 0.99);
  EXPECT_GT(k.ShoulderSingularity(c.home), 100.0);
  EXPECT_GT(k.ElbowSingularity(c.home), 0.5);
  EXPECT_EQ(k.BranchOf(c.home), 7);
  // The home is the IK solution nearest to itself.
  const std::optional<Joints> again = k.InverseNearest(k.Forward(c.home), c.home, c.limits);
  ASSERT_TRUE(again.has_value());
  for (int j = 0; j < 6; ++j) EXPECT_NEAR((*again)[j], c.home[j], 1e-9);
}

TEST(CellTest, JsonRoundTripIsExact) {
  const Cell c = DefaultCell();
  const absl::StatusOr<Cell> back = CellFromJson(CellToJson(c));
  ASSERT_TRUE(back.ok()) << back.status();
  ExpectCellsEqual(*back, c);
  // And a cell with every field changed.
  Cell d = c;
  d.name = "other \"cell\"";
  d.description.clear();
  d.robot.a2 = 612.0;
  d.limits.vel[3] = 1.25;
  d.T_T_B =
      Eigen::Translation3d(1, 2, 3) * Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized());
  d.valve_on_delay_s = 0.0;
  d.bus_cycle_s = 0.002;
  d.home = {0.1, -0.2, 0.3, -0.4, 0.5, -0.6};
  const absl::StatusOr<Cell> back2 = CellFromJson(CellToJson(d));
  ASSERT_TRUE(back2.ok()) << back2.status();
  ExpectCellsEqual(*back2, d);
}

TEST(CellTest, DeployFileEqualsDefaultCell) {
  const absl::StatusOr<Cell> loaded = LoadCell(DefaultCellPath());
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  ExpectCellsEqual(*loaded, DefaultCell());
}

// A bus section: 7 drives (q7 first, one with its own PDO entries and name object), the valve
// I/O with valve bit 3 and no e-stop, an e-stop input on bit 5.
std::vector<BusSlave> TestBus() {
  std::vector<BusSlave> bus;
  for (int k = 0; k < 7; ++k) {
    BusSlave b;
    b.axis = k == 0 ? 7 : k;
    b.vendor = 0x0ACE;
    b.product = 0x00402001 + (k % 2);
    b.revision = 0x00010002;
    b.revision_mask = 0xFFFF0000;
    bus.push_back(b);
  }
  bus[1].rx_pdo = {0x60400010, 0x607A0020};
  bus[1].tx_pdo = {0x60410010, 0x60640020};
  bus[1].axis_name_object = 0x2000;
  BusSlave valve;
  valve.role = BusSlave::Role::kValveIo;
  valve.vendor = 0x0ACE;
  valve.product = 0x1001;
  valve.revision = 1;
  valve.valve_bit = 3;
  valve.estop_bit = -1;
  bus.push_back(valve);
  BusSlave estop = valve;
  estop.role = BusSlave::Role::kEstopInput;
  estop.valve_bit = 0;
  estop.estop_bit = 5;
  bus.push_back(estop);
  return bus;
}

TEST(CellTest, BusSectionRoundTripsAndAbsentMeansTheDefaultChain) {
  EXPECT_TRUE(DefaultCell().bus.empty());
  EXPECT_EQ(nlohmann::json::parse(CellToJson(DefaultCell())).count("bus"), 0u);
  Cell c = DefaultCell();
  c.bus = TestBus();
  ASSERT_TRUE(c.Validate().ok()) << c.Validate();
  const std::string text = CellToJson(c);
  const absl::StatusOr<Cell> back = CellFromJson(text);
  ASSERT_TRUE(back.ok()) << back.status();
  ExpectCellsEqual(*back, c);
  // Hex strings and plain numbers alike.
  const nlohmann::json j = nlohmann::json::parse(text);
  EXPECT_EQ(j["bus"]["slaves"][1]["product"], "0x00402002");
  EXPECT_EQ(j["bus"]["slaves"][7]["role"], "valve_io");
  nlohmann::json k = j;
  k["bus"]["slaves"][0]["vendor"] = 2766;
  const absl::StatusOr<Cell> numbers = CellFromJson(k.dump());
  ASSERT_TRUE(numbers.ok()) << numbers.status();
  EXPECT_EQ(numbers->bus[0].vendor, 0x0ACEu);
}

TEST(CellTest, BadBusSectionNamesTheSlaveField) {
  Cell c = DefaultCell();
  c.bus = TestBus();
  const nlohmann::json good = nlohmann::json::parse(CellToJson(c));
  const std::vector<std::pair<std::function<void(nlohmann::json&)>, std::string>> cases = {
      {[](auto& j) { j["bus"]["slaves"][2]["axis"] = 1; },
       "cell field 'bus.slaves[2].axis' = 1 is given twice"},
      {[](auto& j) { j["bus"]["slaves"][2]["axis"] = 8; },
       "cell field 'bus.slaves[2].axis' = 8 must be in [1, 7]"},
      {[](auto& j) { j["bus"]["slaves"][3]["position"] = 7; },
       "cell field 'bus.slaves[3].position' = 7: slaves are listed by position, expected 4"},
      {[](auto& j) { j["bus"]["slaves"][0]["role"] = "drive"; },
       "cell field 'bus.slaves[0].role' = \"drive\" must be \"axis\", \"valve_io\" or "
       "\"estop_input\""},
      {[](auto& j) { j["bus"]["slaves"][0]["vendor"] = "0xACEG"; },
       "cell field 'bus.slaves[0].vendor' must be an unsigned 32-bit integer or a \"0x…\" hex "
       "string, got \"0xACEG\""},
      {[](auto& j) { j["bus"]["slaves"][0]["vendor_id"] = 1; },
       "unknown cell field 'bus.slaves[0].vendor_id'"},
      {[](auto& j) { j["bus"]["slaves"][8]["estop_bit"] = -2; },
       "cell field 'bus.slaves[8].estop_bit' = -2 must be in [-1, 8191] (-1: none)"},
      {[](auto& j) { j["bus"]["slaves"][8]["role"] = "valve_io"; },
       "cell field 'bus.slaves' has 2 valve_io slaves, expected 1"},
      {[](auto& j) { j["bus"]["slaves"].erase(0); },
       "cell field 'bus.slaves[0].position' = 2: slaves are listed by position, expected 1"},
      {[](auto& j) { j["bus"]["slaves"][1]["axis_name_object"] = "0x6040"; },
       "cell field 'bus.slaves[1].axis_name_object' = 0x00006040 is not a vendor object "
       "(0x2000..0x5FFF)"},
  };
  for (const auto& [edit, want] : cases) {
    nlohmann::json j = good;
    edit(j);
    const absl::StatusOr<Cell> cell = CellFromJson(j.dump());
    EXPECT_EQ(cell.status().code(), absl::StatusCode::kInvalidArgument) << want;
    EXPECT_EQ(cell.status().message(), want);
  }
}

TEST(CellTest, MissingFileIsNotFound) {
  const absl::StatusOr<Cell> c = LoadCell(SourceRoot() + "deploy/cells/no-such-cell.json");
  EXPECT_EQ(c.status().code(), absl::StatusCode::kNotFound);
  EXPECT_TRUE(absl::StrContains(c.status().message(), "no-such-cell.json")) << c.status();
}

TEST(CellTest, MalformedJsonIsInvalidArgument) {
  for (const char* text : {"", "{", "[1, 2]", "null", "{\"name\": \"x\"}"}) {
    EXPECT_EQ(CellFromJson(text).status().code(), absl::StatusCode::kInvalidArgument) << text;
  }
}

struct JsonCase {
  const char* what;
  std::function<void(nlohmann::json&)> edit;
  std::vector<const char*> message_has;  // substrings the error message must contain
};

TEST(CellTest, BadJsonNamesTheField) {
  const std::vector<JsonCase> cases = {
      {"unknown top-level key", [](auto& j) { j["bus_cycle"] = 0.001; }, {"bus_cycle"}},
      {"unknown nested key",
       [](auto& j) { j["limits"]["velocity"] = j["limits"]["vel"]; },
       {"limits.velocity"}},
      {"typo in robot", [](auto& j) { j["robot"]["a22"] = 1.0; }, {"robot.a22"}},
      {"missing key", [](auto& j) { j.erase("home"); }, {"missing", "home"}},
      {"missing nested key", [](auto& j) { j["robot"].erase("d5"); }, {"missing", "robot.d5"}},
      {"wrong type", [](auto& j) { j["bus_cycle_s"] = "fast"; }, {"bus_cycle_s", "fast"}},
      {"name not a string", [](auto& j) { j["name"] = 3; }, {"name"}},
      {"short array", [](auto& j) { j["limits"]["acc"].erase(6); }, {"limits.acc", "7"}},
      {"element not a number", [](auto& j) { j["home"][2] = nullptr; }, {"home[2]"}},
      {"huge number", [](auto& j) { j["robot"]["d1"] = 1e308 * 10; }, {"robot.d1"}},
      {"bad transform", [](auto& j) { j["T_W_S"][0][0] = 2.0; }, {"T_W_S", "rotation"}},
      {"transform shape", [](auto& j) { j["T_F_P"].erase(3); }, {"T_F_P"}},
      {"bus cycle out of range", [](auto& j) { j["bus_cycle_s"] = 1; }, {"bus_cycle_s", "1"}},
      {"metres", [](auto& j) { j["robot"]["a2"] = -0.465; }, {"robot.a2", "-0.465"}},
      {"zero velocity", [](auto& j) { j["limits"]["vel"][4] = 0.0; }, {"limits.vel[4]", "0"}},
  };
  for (const JsonCase& c : cases) {
    const std::string text = EditedDefaultJson(c.edit);
    const absl::StatusOr<Cell> cell = CellFromJson(text);
    EXPECT_EQ(cell.status().code(), absl::StatusCode::kInvalidArgument) << c.what;
    for (const char* sub : c.message_has) {
      EXPECT_TRUE(absl::StrContains(cell.status().message(), sub))
          << c.what << ": '" << sub << "' not in: " << cell.status().message();
    }
  }
}

struct ValidateCase {
  const char* what;
  std::function<void(Cell&)> edit;
  std::vector<const char*> message_has;
};

TEST(CellTest, ValidateRejectsWithFieldAndValue) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::vector<ValidateCase> cases = {
      {"empty name", [](Cell& c) { c.name.clear(); }, {"name"}},
      {"a2 too short", [](Cell& c) { c.robot.a2 = -20.0; }, {"robot.a2", "-20"}},
      {"a3 too long", [](Cell& c) { c.robot.a3 = 2500.0; }, {"robot.a3", "2500"}},
      {"d6 zero", [](Cell& c) { c.robot.d6 = 0.0; }, {"robot.d6", "0"}},
      {"d4 negative", [](Cell& c) { c.robot.d4 = -133.3; }, {"robot.d4", "-133.3"}},
      {"d1 not finite", [nan](Cell& c) { c.robot.d1 = nan; }, {"robot.d1", "nan"}},
      {"pos range empty",
       [](Cell& c) { c.limits.pos_min[2] = c.limits.pos_max[2]; },
       {"limits.pos_min[2]", "limits.pos_max[2]"}},
      {"pos not finite",
       [](Cell& c) { c.limits.pos_max[6] = std::numeric_limits<double>::infinity(); },
       {"limits.pos_max[6]", "inf"}},
      {"negative acc", [](Cell& c) { c.limits.acc[6] = -1.0; }, {"limits.acc[6]", "-1"}},
      {"zero jerk", [](Cell& c) { c.limits.jerk[0] = 0.0; }, {"limits.jerk[0]"}},
      {"bus cycle too short", [](Cell& c) { c.bus_cycle_s = 1e-5; }, {"bus_cycle_s", "1e-05"}},
      {"bus cycle too long", [](Cell& c) { c.bus_cycle_s = 0.02; }, {"bus_cycle_s", "0.02"}},
      {"valve on negative",
       [](Cell& c) { c.valve_on_delay_s = -0.001; },
       {"valve_on_delay_s", "-0.001"}},
      {"valve off too slow",
       [](Cell& c) { c.valve_off_delay_s = 0.6; },
       {"valve_off_delay_s", "0.6"}},
      {"transform not finite", [nan](Cell& c) { c.T_W_T.matrix()(1, 3) = nan; }, {"T_W_T[1][3]"}},
      {"rotation scaled", [](Cell& c) { c.T_F_P.linear() *= 1.01; }, {"T_F_P", "rotation"}},
      {"reflection",
       [](Cell& c) { c.T_T_B.linear() = Eigen::Vector3d(1, 1, -1).asDiagonal(); },
       {"T_T_B", "det"}},
      {"home outside limits", [](Cell& c) { c.limits.pos_max[1] = -2.5; }, {"home[1]", "-2.02383"}},
  };
  for (const ValidateCase& vc : cases) {
    Cell c = DefaultCell();
    vc.edit(c);
    const absl::Status s = c.Validate();
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << vc.what;
    for (const char* sub : vc.message_has) {
      EXPECT_TRUE(absl::StrContains(s.message(), sub))
          << vc.what << ": '" << sub << "' not in: " << s.message();
    }
  }
}

TEST(CellTest, DefaultConstructedCellDoesNotValidate) {
  EXPECT_EQ(Cell{}.Validate().code(), absl::StatusCode::kInvalidArgument);
}

// Pen poses on the ball (radius 108.75 mm, centre W (520, 0, 130)), pen along the inward
// normal, polar angle 0–120° from the top, azimuth 180° ± 40° (the side facing the robot).
TEST(CellTest, DefaultCellReachesTheBallFacingSide) {
  const Cell c = DefaultCell();
  const Kinematics k(c.robot);
  const Eigen::Vector3d centre = (c.T_W_T * c.T_T_B).translation();
  constexpr double kRadius = 108.75;
  const Eigen::Isometry3d T_P_F = c.T_F_P.inverse();
  int total = 0, fixed_roll = 0, any_roll = 0;
  double min_wrist = 1.0, min_shoulder = std::numeric_limits<double>::infinity();
  double min_elbow = 1.0;
  for (int ip = 0; ip <= 24; ++ip) {
    const double polar = ip * 5.0 * kPi / 180.0;
    for (int ia = 0; ia <= 16; ++ia) {
      const double azimuth = (140.0 + ia * 5.0) * kPi / 180.0;
      const Eigen::Vector3d n(std::sin(polar) * std::cos(azimuth),
                              std::sin(polar) * std::sin(azimuth), std::cos(polar));
      ++total;
      bool any = false;
      for (int r = 0; r < 12; ++r) {
        const Eigen::Isometry3d T_W_F =
            PenPose(centre + kRadius * n, -n, r * 2.0 * kPi / 12.0) * T_P_F;
        const std::optional<Joints> q = k.InverseNearest(T_W_F, c.home, c.limits);
        if (!q) continue;
        if (r == 0) {
          ++fixed_roll;
          min_wrist = std::min(min_wrist, k.WristSingularity(*q));
          min_shoulder = std::min(min_shoulder, k.ShoulderSingularity(*q));
          min_elbow = std::min(min_elbow, k.ElbowSingularity(*q));
          const Eigen::Isometry3d T_W_P = k.Forward(*q) * c.T_F_P;
          EXPECT_NEAR((T_W_P.translation() - (centre + kRadius * n)).norm(), 0.0, 1e-9);
          EXPECT_NEAR((T_W_P.linear().col(2) + n).norm(), 0.0, 1e-9);
        }
        any = true;
      }
      if (any) ++any_roll;
    }
  }
  std::printf(
      "reachability (ball facing side, polar 0-120 deg, azimuth 180 +- 40 deg): %d/%d = %.1f%% "
      "with a fixed pen roll, %d/%d = %.1f%% with the best of 12 rolls; nearest to singular at "
      "the fixed roll: |sin q5| %.3f, shoulder %.1f mm, |sin q3| %.3f\n",
      fixed_roll, total, 100.0 * fixed_roll / total, any_roll, total, 100.0 * any_roll / total,
      min_wrist, min_shoulder, min_elbow);
  EXPECT_EQ(any_roll, total);
  EXPECT_EQ(fixed_roll, total);
}

}  // namespace
}  // namespace inkcell::motion
