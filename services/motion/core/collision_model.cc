#include "services/motion/core/collision_model.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <set>

#include "absl/strings/str_cat.h"
#include "common/json_util.h"
#include "common/status_macros.h"
#include "nlohmann/json.hpp"
#include "services/motion/core/cell.h"

namespace inkcell::motion {
namespace {

using nlohmann::json;

constexpr std::array<absl::string_view, 8> kFrameNames = {"W",  "L1", "L2", "L3",
                                                          "L4", "L5", "F",  "T"};
constexpr std::array<absl::string_view, 4> kShapeKinds = {"capsule", "cylinder", "box", "sphere"};
constexpr std::size_t kMaxBodies = 64, kMaxShapes = 16;
constexpr double kMaxReachMm = 5000.0;

absl::Status BadField(const std::string& field, absl::string_view what) {
  return absl::InvalidArgumentError(absl::StrCat("cell field 'collision.", field, "' ", what));
}

absl::Status CheckNumber(const std::string& field, double v, double lo, double hi,
                         bool open_lo = false) {
  if (!std::isfinite(v) || v > hi || v < lo || (open_lo && v == lo)) {
    return BadField(
        field, absl::StrCat("= ", v, " must be in ", open_lo ? "(" : "[", lo, ", ", hi, "] mm"));
  }
  return absl::OkStatus();
}

absl::Status CheckPoint(const std::string& field, const Eigen::Vector3d& p) {
  if (!p.allFinite() || p.norm() > kMaxReachMm) {
    return BadField(
        field, absl::StrCat("= [", p.x(), ", ", p.y(), ", ", p.z(), "] must be finite and within ",
                            kMaxReachMm, " mm of the frame origin"));
  }
  return absl::OkStatus();
}

// Rejects keys of `j` outside `keys`, and missing ones.
absl::Status OnlyKeys(const json& j, const std::string& where,
                      std::initializer_list<const char*> keys) {
  if (!j.is_object()) return BadField(where, "must be an object");
  for (const auto& [key, value] : j.items()) {
    if (std::none_of(keys.begin(), keys.end(), [&](const char* k) { return key == k; })) {
      return absl::InvalidArgumentError(absl::StrCat("unknown cell field 'collision.",
                                                     where.empty() ? "" : where + ".", key, "'"));
    }
  }
  for (const char* k : keys) {
    if (!j.contains(k)) {
      return absl::InvalidArgumentError(
          absl::StrCat("missing cell field 'collision.", where.empty() ? "" : where + ".", k, "'"));
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<Eigen::Vector3d> Point(const json& j, const std::string& field) {
  absl::StatusOr<Eigen::Vector3d> v = Vector3FromJson(j, "collision." + field);
  if (!v.ok()) return absl::InvalidArgumentError(absl::StrCat("cell field ", v.status().message()));
  return v;
}

absl::StatusOr<double> Num(const json& j, const std::string& field) {
  if (!j.is_number()) return BadField(field, absl::StrCat("must be a number, got ", j.dump()));
  return j.get<double>();
}

CollisionShape Capsule(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double r) {
  return {CollisionShape::Kind::kCapsule, a, b, r, Eigen::Vector3d::Zero()};
}
CollisionShape Cylinder(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double r) {
  return {CollisionShape::Kind::kCylinder, a, b, r, Eigen::Vector3d::Zero()};
}

}  // namespace

absl::string_view CollisionFrameName(CollisionFrame f) { return kFrameNames[static_cast<int>(f)]; }

absl::Status CollisionModel::Validate() const {
  INKCELL_RETURN_IF_ERROR(CheckNumber("clearance_mm", clearance_mm, 0, 100));
  INKCELL_RETURN_IF_ERROR(CheckNumber("ball_margin_mm", ball_margin_mm, 0, 50));
  if (bodies.empty() || bodies.size() > kMaxBodies) {
    return BadField("bodies", absl::StrCat("has ", bodies.size(), " bodies, need 1..", kMaxBodies));
  }
  std::set<std::string> names;
  for (std::size_t i = 0; i < bodies.size(); ++i) {
    const CollisionBody& b = bodies[i];
    const std::string f = absl::StrCat("bodies[", i, "]");
    if (b.name.empty() || b.name == kBallBodyName || !names.insert(b.name).second) {
      return BadField(f + ".name",
                      absl::StrCat("= '", b.name, "' must be non-empty, unique and not 'ball'"));
    }
    if (static_cast<int>(b.frame) < 0 || static_cast<int>(b.frame) >= 8) {
      return BadField(f + ".frame", "is not a frame");
    }
    if (b.shapes.empty() || b.shapes.size() > kMaxShapes) {
      return BadField(f + ".shapes",
                      absl::StrCat("has ", b.shapes.size(), " shapes, need 1..", kMaxShapes));
    }
    for (std::size_t k = 0; k < b.shapes.size(); ++k) {
      const CollisionShape& s = b.shapes[k];
      const std::string g = absl::StrCat(f, ".shapes[", k, "]");
      INKCELL_RETURN_IF_ERROR(CheckPoint(
          g + (s.kind == CollisionShape::Kind::kCapsule || s.kind == CollisionShape::Kind::kCylinder
                   ? ".a"
                   : ".centre"),
          s.a));
      switch (s.kind) {
        case CollisionShape::Kind::kCylinder:
          if (!((s.b - s.a).norm() >= 0.1)) {
            return BadField(g + ".b", "must be at least 0.1 mm from a (the cylinder's axis)");
          }
          [[fallthrough]];
        case CollisionShape::Kind::kCapsule:
          INKCELL_RETURN_IF_ERROR(CheckPoint(g + ".b", s.b));
          [[fallthrough]];
        case CollisionShape::Kind::kSphere:
          INKCELL_RETURN_IF_ERROR(CheckNumber(g + ".radius", s.radius, 0, 2000, true));
          break;
        case CollisionShape::Kind::kBox:
          for (int d = 0; d < 3; ++d) {
            INKCELL_RETURN_IF_ERROR(
                CheckNumber(absl::StrCat(g, ".size[", d, "]"), s.size[d], 0, 5000, true));
          }
          break;
      }
    }
  }
  for (std::size_t i = 0; i < allowed.size(); ++i) {
    for (const std::string* n : {&allowed[i].first, &allowed[i].second}) {
      if (*n != kBallBodyName && !names.count(*n)) {
        return BadField(absl::StrCat("allowed[", i, "]"),
                        absl::StrCat("names '", *n, "', which is not a body"));
      }
    }
  }
  return absl::OkStatus();
}

CollisionModel DefaultCollisionModel(const RobotGeometry& g, const Eigen::Isometry3d& T_F_P,
                                     const Eigen::Isometry3d& T_W_T,
                                     const Eigen::Isometry3d& T_T_B) {
  using V = Eigen::Vector3d;
  // Link radii in proportion to the link lengths, as on UR-family arms (a UR5: 425 mm upper arm
  // of ~45 mm radius, ~38 mm wrists around 95 mm wrist offsets).
  const double r_base = 0.45 * g.d1, r_shoulder = 0.37 * g.d1, r_upper = 0.11 * std::abs(g.a2),
               r_fore = 0.10 * std::abs(g.a3), r_wrist = 0.38 * g.d5;
  CollisionModel m;
  m.bodies.push_back(
      {"base", CollisionFrame::kW, {Cylinder(V(0, 0, 0), V(0, 0, 0.6 * g.d1), r_base)}});
  // L1: y1 is up (the q1 axis), z1 the shoulder (q2) axis; the upper arm sits d4 along it.
  m.bodies.push_back({"shoulder",
                      CollisionFrame::kL1,
                      {Capsule(V(0, -0.4 * g.d1, 0), V(0, 0, 0), r_shoulder),
                       Capsule(V(0, 0, 0), V(0, 0, g.d4), r_shoulder)}});
  // L2's origin is the elbow; the shoulder is at −a2 along x2.
  m.bodies.push_back({"upper_arm",
                      CollisionFrame::kL2,
                      {Capsule(V(-g.a2, 0, g.d4), V(0, 0, g.d4), r_upper),
                       Capsule(V(0, 0, g.d4), V(0, 0, 0), r_fore)}});
  // L3's origin is on the wrist-1 (q4) axis; the wrist-1 housing runs d4 along it.
  m.bodies.push_back(
      {"forearm",
       CollisionFrame::kL3,
       {Capsule(V(-g.a3, 0, 0), V(0, 0, 0), r_fore), Capsule(V(0, 0, 0), V(0, 0, g.d4), r_wrist)}});
  m.bodies.push_back(
      {"wrist_1", CollisionFrame::kL4, {Capsule(V(0, 0, 0), V(0, 0, g.d5), r_wrist)}});
  m.bodies.push_back(
      {"wrist_2", CollisionFrame::kL5, {Cylinder(V(0, 0, 0), V(0, 0, g.d6), r_wrist)}});
  // The pen along T_F_P's z axis, its tip at T_F_P's origin: a tool flange, the shaft, the nib.
  const V tip = T_F_P.translation(), u = T_F_P.linear().col(2);
  constexpr double kNib = 15, kNibR = 1.5, kShaftR = 7, kFlange = 15, kFlangeR = 31.5;
  CollisionBody pen{"pen", CollisionFrame::kF, {Cylinder(V(0, 0, 0), V(0, 0, kFlange), kFlangeR)}};
  const double along = tip.dot(u);  // tip's distance from the flange along the pen
  if (along > kNib + 2 * kShaftR + kFlange) {
    pen.shapes.push_back(
        Capsule(tip - (kNib + kShaftR) * u, tip - (along - kFlange - kShaftR) * u, kShaftR));
  }
  m.bodies.push_back(pen);
  m.bodies.push_back(
      {"pen_nib", CollisionFrame::kF, {Capsule(tip - kNib * u, tip - kNibR * u, kNibR)}});
  const V c = T_T_B.translation();
  if (std::abs(T_W_T.linear().col(2).z()) < 0.5) {
    // A horizontal axis: a rotary gripper. Two cups on the axis whose 20 mm rims clamp a 110 mm
    // ball and the spindles behind them turn with the ball (frame T: never checked against the
    // ball, which turns with them); the drive head and the tail stock at the spindles' ends and
    // the legs that carry them down to the floor 150 mm below the robot base stand still (W).
    constexpr double kCupR = 20;
    const double contact = std::sqrt(110.0 * 110.0 - kCupR * kCupR);
    constexpr double kCup = 20, kSpindleEnd = 300, kHead = 60, kHeadR = 30, kLegR = 25;
    constexpr double kFloorZ = -150;
    CollisionBody cups{"gripper_cups", CollisionFrame::kT, {}};
    CollisionBody heads{"gripper_frame", CollisionFrame::kW, {}};
    const V axis_W = T_W_T.linear().col(2), centre_W = T_W_T * c;
    for (double side : {1.0, -1.0}) {
      const V z(0, 0, side);
      // Capsules, not cylinders: FCL computes capsule–capsule distances in closed form, and the
      // arm is capsules; against cylinders it runs GJK, which took half of a refused plan's time.
      cups.shapes.push_back(Capsule(c + contact * z, c + (contact + kCup) * z, kCupR));
      cups.shapes.push_back(Capsule(c + (contact + kCup) * z, c + kSpindleEnd * z, 15));
      const V head_a = centre_W + side * kSpindleEnd * axis_W;
      const V head_b = centre_W + side * (kSpindleEnd + kHead) * axis_W;
      heads.shapes.push_back(Capsule(head_a, head_b, kHeadR));
      const V foot = 0.5 * (head_a + head_b);
      heads.shapes.push_back(Capsule(foot, V(foot.x(), foot.y(), kFloorZ), kLegR));
    }
    m.bodies.push_back(std::move(cups));
    m.bodies.push_back(std::move(heads));
    // The spindles turn in the head and the tail stock: joined by design.
    m.allowed = {{"pen_nib", std::string(kBallBodyName)}, {"gripper_cups", "gripper_frame"}};
    return m;
  }
  // The holder: a post on the table axis under the ball and a cup whose 28 mm rim carries a
  // 110 mm ball (a size-5 ball; a larger one sits on the rim a little higher, still touching).
  const double rim = c.z() - std::sqrt(110.0 * 110.0 - 28.0 * 28.0);
  m.bodies.push_back({"holder",
                      CollisionFrame::kT,
                      {Cylinder(V(c.x(), c.y(), 0), V(c.x(), c.y(), rim - 20), 12),
                       Cylinder(V(c.x(), c.y(), rim - 20), V(c.x(), c.y(), rim), 28)}});
  m.bodies.push_back({"turntable", CollisionFrame::kT, {Cylinder(V(0, 0, -30), V(0, 0, 0), 200)}});
  m.allowed = {{"pen_nib", std::string(kBallBodyName)}, {"holder", std::string(kBallBodyName)}};
  return m;
}

absl::StatusOr<CollisionModel> CollisionModelFromJson(absl::string_view text) {
  const json j = json::parse(text.begin(), text.end(), nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return absl::InvalidArgumentError("cell field 'collision' is not JSON");
  INKCELL_RETURN_IF_ERROR(OnlyKeys(j, "", {"clearance_mm", "ball_margin_mm", "bodies", "allowed"}));
  CollisionModel m;
  INKCELL_ASSIGN_OR_RETURN(m.clearance_mm, Num(j["clearance_mm"], "clearance_mm"));
  INKCELL_ASSIGN_OR_RETURN(m.ball_margin_mm, Num(j["ball_margin_mm"], "ball_margin_mm"));
  const json& bodies = j["bodies"];
  if (!bodies.is_array() || bodies.size() > kMaxBodies) {
    return BadField("bodies", absl::StrCat("must be an array of at most ", kMaxBodies, " bodies"));
  }
  for (std::size_t i = 0; i < bodies.size(); ++i) {
    const std::string f = absl::StrCat("bodies[", i, "]");
    INKCELL_RETURN_IF_ERROR(OnlyKeys(bodies[i], f, {"name", "frame", "shapes"}));
    CollisionBody b;
    if (!bodies[i]["name"].is_string()) return BadField(f + ".name", "must be a string");
    b.name = bodies[i]["name"].get<std::string>();
    const json& frame = bodies[i]["frame"];
    const auto* fr = std::find_if(kFrameNames.begin(), kFrameNames.end(), [&](absl::string_view n) {
      return frame.is_string() && frame.get<std::string>() == n;
    });
    if (fr == kFrameNames.end()) {
      return BadField(f + ".frame", absl::StrCat("= ", frame.dump().substr(0, 32),
                                                 " must be \"W\", \"L1\"..\"L5\", \"F\" or \"T\""));
    }
    b.frame = static_cast<CollisionFrame>(fr - kFrameNames.begin());
    const json& shapes = bodies[i]["shapes"];
    if (!shapes.is_array() || shapes.size() > kMaxShapes) {
      return BadField(f + ".shapes", absl::StrCat("must be an array of at most ", kMaxShapes));
    }
    for (std::size_t k = 0; k < shapes.size(); ++k) {
      const std::string g = absl::StrCat(f, ".shapes[", k, "]");
      const json& s = shapes[k];
      const json type = s.is_object() && s.contains("type") ? s["type"] : json();
      const auto* kind = std::find_if(kShapeKinds.begin(), kShapeKinds.end(), [&](auto n) {
        return type.is_string() && type.get<std::string>() == n;
      });
      if (kind == kShapeKinds.end()) {
        return BadField(g + ".type", absl::StrCat("= ", type.dump().substr(0, 32),
                                                  " must be \"capsule\", \"cylinder\", \"box\" "
                                                  "or \"sphere\""));
      }
      CollisionShape sh;
      sh.kind = static_cast<CollisionShape::Kind>(kind - kShapeKinds.begin());
      switch (sh.kind) {
        case CollisionShape::Kind::kCapsule:
        case CollisionShape::Kind::kCylinder: {
          INKCELL_RETURN_IF_ERROR(OnlyKeys(s, g, {"type", "a", "b", "radius"}));
          INKCELL_ASSIGN_OR_RETURN(sh.a, Point(s["a"], g + ".a"));
          INKCELL_ASSIGN_OR_RETURN(sh.b, Point(s["b"], g + ".b"));
          INKCELL_ASSIGN_OR_RETURN(sh.radius, Num(s["radius"], g + ".radius"));
          break;
        }
        case CollisionShape::Kind::kBox: {
          INKCELL_RETURN_IF_ERROR(OnlyKeys(s, g, {"type", "centre", "size"}));
          INKCELL_ASSIGN_OR_RETURN(sh.a, Point(s["centre"], g + ".centre"));
          INKCELL_ASSIGN_OR_RETURN(sh.size, Point(s["size"], g + ".size"));
          break;
        }
        case CollisionShape::Kind::kSphere: {
          INKCELL_RETURN_IF_ERROR(OnlyKeys(s, g, {"type", "centre", "radius"}));
          INKCELL_ASSIGN_OR_RETURN(sh.a, Point(s["centre"], g + ".centre"));
          INKCELL_ASSIGN_OR_RETURN(sh.radius, Num(s["radius"], g + ".radius"));
          break;
        }
      }
      b.shapes.push_back(sh);
    }
    m.bodies.push_back(std::move(b));
  }
  const json& allowed = j["allowed"];
  if (!allowed.is_array() || allowed.size() > kMaxBodies * kMaxBodies) {
    return BadField("allowed", "must be an array of [name, name] pairs");
  }
  for (std::size_t i = 0; i < allowed.size(); ++i) {
    const json& p = allowed[i];
    if (!p.is_array() || p.size() != 2 || !p[0].is_string() || !p[1].is_string()) {
      return BadField(absl::StrCat("allowed[", i, "]"), "must be a pair of body names");
    }
    m.allowed.emplace_back(p[0].get<std::string>(), p[1].get<std::string>());
  }
  INKCELL_RETURN_IF_ERROR(m.Validate());
  return m;
}

std::string CollisionModelToJson(const CollisionModel& m) {
  using ordered_json = nlohmann::ordered_json;
  auto vec = [](const Eigen::Vector3d& v) { return ordered_json::array({v.x(), v.y(), v.z()}); };
  ordered_json j;
  j["clearance_mm"] = m.clearance_mm;
  j["ball_margin_mm"] = m.ball_margin_mm;
  ordered_json bodies = ordered_json::array();
  for (const CollisionBody& b : m.bodies) {
    ordered_json shapes = ordered_json::array();
    for (const CollisionShape& s : b.shapes) {
      ordered_json e;
      e["type"] = kShapeKinds[static_cast<int>(s.kind)];
      switch (s.kind) {
        case CollisionShape::Kind::kCapsule:
        case CollisionShape::Kind::kCylinder:
          e["a"] = vec(s.a);
          e["b"] = vec(s.b);
          e["radius"] = s.radius;
          break;
        case CollisionShape::Kind::kBox:
          e["centre"] = vec(s.a);
          e["size"] = vec(s.size);
          break;
        case CollisionShape::Kind::kSphere:
          e["centre"] = vec(s.a);
          e["radius"] = s.radius;
          break;
      }
      shapes.push_back(e);
    }
    ordered_json body;
    body["name"] = b.name;
    body["frame"] = CollisionFrameName(b.frame);
    body["shapes"] = shapes;
    bodies.push_back(body);
  }
  j["bodies"] = bodies;
  ordered_json allowed = ordered_json::array();
  for (const auto& [a, b] : m.allowed) allowed.push_back({a, b});
  j["allowed"] = allowed;
  return j.dump();
}

}  // namespace inkcell::motion
