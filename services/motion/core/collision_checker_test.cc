// The collision model, the FCL checker against distances worked out by hand, and the sweep's
// proof against computing every pair at every sample.
#include "services/motion/core/collision_checker.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <numbers>
#include <optional>
#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"
#include "services/motion/core/cell.h"
#include "services/motion/core/fcl_collision_checker.h"
#include "services/motion/core/kinematics.h"

namespace inkcell::motion {
namespace {

using Kind = CollisionShape::Kind;

CollisionShape Shape(Kind kind, Eigen::Vector3d a, Eigen::Vector3d b, double r) {
  return {kind, a, b, r, Eigen::Vector3d::Zero()};
}

// The index of the pair (a, b) in the checker's pairs, either order; -1 when not checked.
int PairIndex(const CollisionChecker& c, const std::string& a, const std::string& b) {
  const auto& n = c.body_names();
  for (std::size_t p = 0; p < c.pairs().size(); ++p) {
    const std::string& x = n[c.pairs()[p].a];
    const std::string& y = n[c.pairs()[p].b];
    if ((x == a && y == b) || (x == b && y == a)) return static_cast<int>(p);
  }
  return -1;
}

double Distance(const CollisionChecker& c, const AxisState& q, const std::string& a,
                const std::string& b) {
  const int p = PairIndex(c, a, b);
  EXPECT_GE(p, 0) << a << " / " << b;
  if (p < 0) return NAN;
  const std::size_t which[] = {static_cast<std::size_t>(p)};
  double out[1] = {0};
  c.Distances(q, which, out);
  return out[0];
}

AxisState Home(const Cell& cell) {
  AxisState q{};
  for (int j = 0; j < 6; ++j) q[j] = cell.home[j];
  return q;
}

// The default cell on a turntable instead of its gripper: the table axis W z through the ball
// centre W (520, 0, 130), its top (T's origin) at W z = −150.
Cell TurntableCell() {
  Cell cell = DefaultCell();
  cell.T_W_T = Eigen::Isometry3d::Identity();
  cell.T_W_T.translation() = Eigen::Vector3d(520.0, 0.0, -150.0);
  cell.T_T_B = Eigen::Isometry3d::Identity();
  cell.T_T_B.translation() = Eigen::Vector3d(0.0, 0.0, 280.0);
  return cell;
}

// A cell whose bodies sit at places where the distances are known by hand, on a turntable.
Cell ProbeCell() {
  Cell cell = TurntableCell();
  CollisionModel& m = cell.collision;
  m.bodies.clear();
  m.allowed.clear();
  // 200 mm above the ball centre W (520, 0, 130), a rod along W y.
  m.bodies.push_back(
      {"rod", CollisionFrame::kW, {Shape(Kind::kCapsule, {520, 0, 330}, {520, 100, 330}, 5)}});
  // A sphere on the table 100 mm off its axis, 50 mm above the table top (T origin at
  // W (520, 0, −150)).
  m.bodies.push_back(
      {"bead", CollisionFrame::kT, {Shape(Kind::kSphere, {100, 0, 50}, {0, 0, 0}, 10)}});
  // A box in W beside where the bead goes at q7 = π/2: W (520, 100, −100).
  CollisionShape box = Shape(Kind::kBox, {520, 160, -100}, {0, 0, 0}, 0);
  box.size = {40, 40, 40};  // its face towards the bead at y = 140
  m.bodies.push_back({"block", CollisionFrame::kW, {box}});
  // 30 mm beyond the pen tip along the pen axis at home: W (520, 0, 300).
  m.bodies.push_back(
      {"target", CollisionFrame::kW, {Shape(Kind::kSphere, {520, 0, 300}, {0, 0, 0}, 10)}});
  m.bodies.push_back(
      {"nib", CollisionFrame::kF, {Shape(Kind::kCapsule, {0, 0, 105}, {0, 0, 120}, 0.0001)}});
  return cell;
}

TEST(FclCollisionChecker, DistancesMatchTheGeometryWorkedOutByHand) {
  const Cell cell = ProbeCell();
  ASSERT_TRUE(cell.Validate().ok()) << cell.Validate();
  auto c = MakeFclCollisionChecker(cell, 110.0);
  ASSERT_TRUE(c.ok()) << c.status();
  AxisState q = Home(cell);
  // Rod axis 200 mm from the ball centre; the ball body is 110 − 3 (margin) = 107 mm.
  EXPECT_NEAR(Distance(**c, q, "rod", "ball"), 200.0 - 5.0 - 107.0, 0.01);
  // The ball is on the table axis: turning the table does not move it.
  q[6] = 1.234;
  EXPECT_NEAR(Distance(**c, q, "rod", "ball"), 88.0, 0.01);
  // The bead at q7 = π/2 is at W (520, 100, −100), its surface 30 mm from the box face at y = 140
  // (GJK: within 0.01 mm).
  q[6] = std::numbers::pi / 2;
  EXPECT_NEAR(Distance(**c, q, "bead", "block"), 140.0 - 100.0 - 10.0, 0.01);
  q[6] = 0;  // at W (620, 0, −100): the box's nearest corner edge at (540, 140, −100)
  EXPECT_NEAR(Distance(**c, q, "bead", "block"), std::hypot(80.0, 140.0) - 10.0, 0.01);
  // The pen tip at home is W (520, 0, 330) pointing down: 30 mm to the target centre.
  q = Home(cell);
  const Kinematics kin(cell.robot);
  const Eigen::Vector3d tip =
      (kin.Forward({q[0], q[1], q[2], q[3], q[4], q[5]}) * cell.T_F_P).translation();
  ASSERT_LT((tip - Eigen::Vector3d(520, 0, 330)).norm(), 1e-6);
  EXPECT_NEAR(Distance(**c, q, "nib", "target"), 30.0 - 10.0, 0.01);
  // Overlap is negative: the target centred on the tip takes in the nib.
  Cell deep = cell;
  deep.collision.bodies[3].shapes[0].a = {520, 0, 330};
  auto c2 = MakeFclCollisionChecker(deep, 110.0);
  ASSERT_TRUE(c2.ok());
  EXPECT_LT(Distance(**c2, q, "nib", "target"), 0.0);
}

// What carries the ball follows the rotary axis: a horizontal one (the default cell) is a
// gripper clamping the ball on it, a vertical one a turntable with a holder under the ball.
TEST(DefaultCollisionModel, GripperOnAHorizontalAxisHolderOnAVerticalOne) {
  auto names = [](const CollisionModel& m) {
    std::vector<std::string> v;
    for (const CollisionBody& b : m.bodies) v.push_back(b.name);
    return v;
  };
  const Cell cell = DefaultCell();
  const CollisionModel gripper =
      DefaultCollisionModel(cell.robot, cell.T_F_P, cell.T_W_T, cell.T_T_B);
  EXPECT_EQ(gripper, cell.collision);
  const std::vector<std::string> g = names(gripper);
  EXPECT_NE(std::find(g.begin(), g.end(), "gripper_cups"), g.end());
  EXPECT_NE(std::find(g.begin(), g.end(), "gripper_frame"), g.end());
  EXPECT_EQ(std::find(g.begin(), g.end(), "holder"), g.end());
  // The cups on the axis through the ball centre, touching a 110 mm ball at their 20 mm rims.
  const CollisionBody& cups = gripper.bodies[g.size() - 2];
  ASSERT_EQ(cups.frame, CollisionFrame::kT);
  EXPECT_NEAR(cups.shapes[0].a.norm(), std::sqrt(110.0 * 110.0 - 20.0 * 20.0), 1e-9);
  EXPECT_NEAR(cups.shapes[0].a.head<2>().norm(), 0.0, 1e-12);
  EXPECT_EQ(cups.shapes[0].radius, 20.0);
  const Cell table = TurntableCell();
  const std::vector<std::string> h =
      names(DefaultCollisionModel(table.robot, table.T_F_P, table.T_W_T, table.T_T_B));
  EXPECT_NE(std::find(h.begin(), h.end(), "holder"), h.end());
  EXPECT_NE(std::find(h.begin(), h.end(), "turntable"), h.end());
  EXPECT_EQ(std::find(h.begin(), h.end(), "gripper_cups"), h.end());
}

TEST(FclCollisionChecker, PairsLeaveOutNeighboursSameFrameAndAllowed) {
  const Cell cell = DefaultCell();
  auto c = MakeFclCollisionChecker(cell, 110.0);
  ASSERT_TRUE(c.ok()) << c.status();
  EXPECT_EQ(PairIndex(**c, "pen_nib", "ball"), -1);       // allowed: the nib touches the groove
  EXPECT_EQ(PairIndex(**c, "gripper_cups", "ball"), -1);  // they clamp it (same frame too)
  EXPECT_EQ(PairIndex(**c, "gripper_cups", "gripper_frame"), -1);  // allowed: turn in it
  EXPECT_EQ(PairIndex(**c, "forearm", "wrist_1"), -1);             // L3–L4: joint 4 joins them
  EXPECT_EQ(PairIndex(**c, "pen", "pen_nib"), -1);                 // both in F
  EXPECT_EQ(PairIndex(**c, "wrist_2", "pen"), -1);                 // L5–F
  EXPECT_GE(PairIndex(**c, "pen", "ball"), 0);
  EXPECT_GE(PairIndex(**c, "pen_nib", "gripper_cups"), 0);
  EXPECT_GE(PairIndex(**c, "pen", "gripper_frame"), 0);
  EXPECT_GE(PairIndex(**c, "forearm", "wrist_2"), 0);  // the arm against itself, L3–L5
  EXPECT_GE(PairIndex(**c, "upper_arm", "pen"), 0);
  EXPECT_GE(PairIndex(**c, "wrist_1", "gripper_frame"), 0);
  // Home is clear of everything by more than the clearance.
  std::vector<std::size_t> all(c->get()->pairs().size());
  for (std::size_t i = 0; i < all.size(); ++i) all[i] = i;
  std::vector<double> d(all.size());
  (*c)->Distances(Home(cell), all, d);
  for (std::size_t i = 0; i < d.size(); ++i) {
    EXPECT_GT(d[i], cell.collision.clearance_mm) << (*c)->body_names()[(*c)->pairs()[i].a] << " / "
                                                 << (*c)->body_names()[(*c)->pairs()[i].b];
  }
  // The pen's lever arm about q1 is the whole chain plus the pen's reach from the flange.
  const int pen = 6;
  ASSERT_EQ((*c)->body_names()[pen], "pen");
  const RobotGeometry& g = cell.robot;
  const double chain = g.d1 + std::abs(g.a2) + std::abs(g.a3) + g.d4 + g.d5 + g.d6;
  EXPECT_NEAR((*c)->Levers(pen)[0], chain + 98 + 7, 1e-9);  // the shaft's end (0, 0, 98), r 7
  EXPECT_EQ((*c)->Levers(pen)[6], 0.0);
}

// A sweep from home down into the ball: the proof's answer against every pair at every sample.
TEST(CheckClearance, AgreesWithEveryPairAtEverySample) {
  const Cell cell = DefaultCell();
  auto c = MakeFclCollisionChecker(cell, 110.0);
  ASSERT_TRUE(c.ok()) << c.status();
  const Kinematics kin(cell.robot);
  // Pen straight down, its tip from W z = 330 (200 mm over the centre) to z = 200 (the pen's
  // shaft 70 mm into where the ball is); the table turns meanwhile.
  std::vector<AxisState> samples;
  Joints ref = cell.home;
  for (int k = 0; k <= 1300; ++k) {
    Eigen::Isometry3d T_W_P = Eigen::Isometry3d::Identity();
    T_W_P.linear() = Eigen::Vector3d(1, -1, -1).asDiagonal();
    T_W_P.translation() = Eigen::Vector3d(520, 0, 330 - 0.1 * k);
    auto sol = kin.InverseNearest(T_W_P * cell.T_F_P.inverse(), ref, cell.limits);
    ASSERT_TRUE(sol.has_value()) << k;
    ref = *sol;
    AxisState q{};
    for (int j = 0; j < 6; ++j) q[j] = (*sol)[j];
    q[6] = 0.002 * k;
    samples.push_back(q);
  }
  const double clearance = cell.collision.clearance_mm;
  const ClearanceResult r = CheckClearance(
      **c, samples.size(), [&](std::size_t k) -> const AxisState& { return samples[k]; }, clearance,
      false);
  // Brute force.
  const std::size_t np = (*c)->pairs().size();
  std::vector<std::size_t> all(np);
  for (std::size_t i = 0; i < np; ++i) all[i] = i;
  std::vector<double> d(np), truth_min(np, 1e300);
  std::optional<std::pair<std::size_t, std::size_t>> first;
  for (std::size_t k = 0; k < samples.size(); ++k) {
    (*c)->Distances(samples[k], all, d);
    for (std::size_t p = 0; p < np; ++p) {
      truth_min[p] = std::min(truth_min[p], d[p]);
      if (d[p] < clearance && !first) first = {k, p};
    }
  }
  ASSERT_TRUE(first.has_value());
  ASSERT_TRUE(r.first.has_value());
  EXPECT_EQ(r.first->sample, first->first);
  EXPECT_EQ(r.first->pair, first->second);
  EXPECT_EQ((*c)->body_names()[(*c)->pairs()[r.first->pair].a] + "/" +
                (*c)->body_names()[(*c)->pairs()[r.first->pair].b],
            "pen/ball");
  // Pen shaft end 15 mm above the tip; the ball body's top is at z = 130 + 107: the shaft comes
  // within 5 mm when the tip is at z = 237 + 5 − 15 = 227, i.e. sample (330 − 227) / 0.1 = 1030.
  EXPECT_NEAR(static_cast<double>(r.first->sample), 1030.0, 1.0);
  for (std::size_t p = 0; p < np; ++p) {
    EXPECT_LE(r.pairs[p].lower_bound_mm, truth_min[p] + 1e-9) << p;
    EXPECT_GE(r.pairs[p].min_mm, truth_min[p] - 1e-9) << p;
  }
  EXPECT_LT(r.queries, samples.size() * np / 4);  // the proof saves most of the work
  std::printf("sweep: %zu samples × %zu pairs, %zu distances computed (%.1f %%)\n", samples.size(),
              np, r.queries, 100.0 * r.queries / (samples.size() * np));
}

TEST(CollisionModel, JsonRoundTripAndFieldErrors) {
  const Cell cell = DefaultCell();
  const std::string text = CollisionModelToJson(cell.collision);
  auto back = CollisionModelFromJson(text);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(*back, cell.collision);
  auto edited = [&](const std::function<void(nlohmann::json&)>& f) {
    nlohmann::json j = nlohmann::json::parse(text);
    f(j);
    return CollisionModelFromJson(j.dump()).status();
  };
  absl::Status s = edited([](nlohmann::json& j) { j["bodies"][2]["shapes"][0]["radius"] = -1; });
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(absl::StrContains(s.message(), "collision.bodies[2].shapes[0].radius")) << s;
  s = edited([](nlohmann::json& j) { j["bodies"][0]["frame"] = "L9"; });
  EXPECT_TRUE(absl::StrContains(s.message(), "collision.bodies[0].frame")) << s;
  s = edited([](nlohmann::json& j) { j["clearence_mm"] = 5; });
  EXPECT_TRUE(absl::StrContains(s.message(), "unknown cell field 'collision.clearence_mm'")) << s;
  s = edited([](nlohmann::json& j) { j["allowed"][0][0] = "nobody"; });
  EXPECT_TRUE(absl::StrContains(s.message(), "'nobody'")) << s;
  s = edited([](nlohmann::json& j) { j["bodies"][1]["name"] = "ball"; });
  EXPECT_TRUE(absl::StrContains(s.message(), "collision.bodies[1].name")) << s;
  s = edited([](nlohmann::json& j) { j["clearance_mm"] = std::nan(""); });
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  // A cell file without the section gets the model of its own robot, pen and holder.
  nlohmann::json cj = nlohmann::json::parse(CellToJson(cell));
  cj.erase("collision");
  cj["robot"]["a2"] = -600.0;
  auto c2 = CellFromJson(cj.dump());
  ASSERT_TRUE(c2.ok()) << c2.status();
  EXPECT_EQ(c2->collision, DefaultCollisionModel(c2->robot, c2->T_F_P, c2->T_W_T, c2->T_T_B));
  EXPECT_NE(c2->collision, cell.collision);
  // The ball body must not be empty.
  EXPECT_EQ(MakeFclCollisionChecker(cell, 2.0).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(MakeFclCollisionChecker(cell, NAN).status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace inkcell::motion
