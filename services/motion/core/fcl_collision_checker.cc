#include "services/motion/core/fcl_collision_checker.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/status_macros.h"
#include "fcl/geometry/shape/box.h"
#include "fcl/geometry/shape/capsule.h"
#include "fcl/geometry/shape/cylinder.h"
#include "fcl/geometry/shape/sphere.h"
#include "fcl/narrowphase/distance.h"
#include "services/motion/core/kinematics.h"

namespace inkcell::motion {
namespace {

constexpr int kTableFrame = static_cast<int>(CollisionFrame::kT);

struct FclShape {
  std::shared_ptr<fcl::CollisionGeometryd> geometry;
  Eigen::Isometry3d local = Eigen::Isometry3d::Identity();  // shape in its body's frame
};

struct FclBody {
  int frame = 0;  // CollisionFrame index
  std::vector<FclShape> shapes;
};

// A capsule's or cylinder's pose: centred between a and b, its z axis along b − a.
Eigen::Isometry3d AxisPose(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = 0.5 * (a + b);
  if ((b - a).norm() > 0) {
    T.linear() = Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), b - a)
                     .normalized()
                     .toRotationMatrix();
  }
  return T;
}

FclShape ToFcl(const CollisionShape& s) {
  FclShape out;
  const double len = (s.b - s.a).norm();
  switch (s.kind) {
    case CollisionShape::Kind::kCapsule:
      out.local = AxisPose(s.a, s.b);
      if (len > 0) {
        out.geometry = std::make_shared<fcl::Capsuled>(s.radius, len);
      } else {
        out.geometry = std::make_shared<fcl::Sphered>(s.radius);
      }
      break;
    case CollisionShape::Kind::kCylinder:
      out.local = AxisPose(s.a, s.b);
      out.geometry = std::make_shared<fcl::Cylinderd>(s.radius, len);
      break;
    case CollisionShape::Kind::kBox:
      out.local.translation() = s.a;
      out.geometry = std::make_shared<fcl::Boxd>(s.size.x(), s.size.y(), s.size.z());
      break;
    case CollisionShape::Kind::kSphere:
      out.local.translation() = s.a;
      out.geometry = std::make_shared<fcl::Sphered>(s.radius);
      break;
  }
  return out;
}

// How far from its frame's origin a point of the shape can be, mm.
double Extent(const CollisionShape& s) {
  switch (s.kind) {
    case CollisionShape::Kind::kCapsule:
    case CollisionShape::Kind::kCylinder:
      return std::max(s.a.norm(), s.b.norm()) + s.radius;
    case CollisionShape::Kind::kBox:
      return s.a.norm() + 0.5 * s.size.norm();
    case CollisionShape::Kind::kSphere:
      return s.a.norm() + s.radius;
  }
  return 0;
}

// How far the shape (as a set) moves per radian of the table, in T: a sphere or a cylinder on
// the table axis turns into itself.
double TableLever(const CollisionShape& s) {
  const double ra = std::hypot(s.a.x(), s.a.y()), rb = std::hypot(s.b.x(), s.b.y());
  switch (s.kind) {
    case CollisionShape::Kind::kSphere:
      return ra;
    case CollisionShape::Kind::kCylinder:
      if (ra < 1e-9 && rb < 1e-9) return 0;
      [[fallthrough]];
    case CollisionShape::Kind::kCapsule:
      return std::max(ra, rb) + s.radius;
    case CollisionShape::Kind::kBox:
      return ra + 0.5 * s.size.norm();
  }
  return 0;
}

class FclCollisionChecker final : public CollisionChecker {
 public:
  FclCollisionChecker(const Cell& cell, std::vector<std::string> names, std::vector<FclBody> bodies,
                      std::vector<BodyPair> pairs, std::vector<AxisState> levers)
      : kin_(cell.robot),
        T_W_T_(cell.T_W_T),
        names_(std::move(names)),
        bodies_(std::move(bodies)),
        pairs_(std::move(pairs)),
        levers_(std::move(levers)) {}

  const std::vector<std::string>& body_names() const override { return names_; }
  const std::vector<BodyPair>& pairs() const override { return pairs_; }
  const AxisState& Levers(int body) const override { return levers_[body]; }

  void Distances(const AxisState& q, std::span<const std::size_t> which,
                 std::span<double> out) const override {
    const std::array<Eigen::Isometry3d, 7> links =
        kin_.LinkFrames({q[0], q[1], q[2], q[3], q[4], q[5]});
    std::array<Eigen::Isometry3d, 8> frames;
    std::copy(links.begin(), links.end(), frames.begin());
    frames[kTableFrame] = T_W_T_ * Eigen::AngleAxisd(q[6], Eigen::Vector3d::UnitZ());
    // Unsigned: an overlap is −1 without its depth. FCL's signed distance (EPA on libccd) can
    // loop without end on a thin shape deep inside another, and any overlap is refused anyway.
    const fcl::DistanceRequestd request(/*enable_nearest_points=*/false,
                                        /*enable_signed_distance=*/false);
    for (std::size_t i = 0; i < which.size(); ++i) {
      const BodyPair& p = pairs_[which[i]];
      const FclBody& a = bodies_[p.a];
      const FclBody& b = bodies_[p.b];
      double best = std::numeric_limits<double>::infinity();
      for (const FclShape& sa : a.shapes) {
        const fcl::Transform3d ta = frames[a.frame] * sa.local;
        for (const FclShape& sb : b.shapes) {
          fcl::DistanceResultd result;
          const double d = fcl::distance(sa.geometry.get(), ta, sb.geometry.get(),
                                         frames[b.frame] * sb.local, request, result);
          best = std::min(best, d < 0 ? -1.0 : d);
        }
      }
      out[i] = best;
    }
  }

 private:
  Kinematics kin_;
  Eigen::Isometry3d T_W_T_;
  std::vector<std::string> names_;
  std::vector<FclBody> bodies_;
  std::vector<BodyPair> pairs_;
  std::vector<AxisState> levers_;
};

}  // namespace

absl::StatusOr<std::unique_ptr<CollisionChecker>> MakeFclCollisionChecker(const Cell& cell,
                                                                          double ball_radius_mm) {
  const CollisionModel& m = cell.collision;
  INKCELL_RETURN_IF_ERROR(m.Validate());
  const double r_ball = ball_radius_mm - m.ball_margin_mm;
  if (!std::isfinite(ball_radius_mm) || !(r_ball > 0) || ball_radius_mm > 2000) {
    return absl::InvalidArgumentError(absl::StrCat(
        "ball radius ", ball_radius_mm, " mm: need a finite radius above the ball margin (",
        m.ball_margin_mm, " mm) and at most 2000 mm"));
  }
  // Distances from each joint's axis along the chain: link k (1..6) spans sqrt(a_k² + d_k²).
  const RobotGeometry& g = cell.robot;
  const std::array<double, 7> link = {0.0, g.d1, std::abs(g.a2), std::abs(g.a3), g.d4, g.d5, g.d6};
  std::vector<std::string> names;
  std::vector<FclBody> bodies;
  std::vector<AxisState> levers;
  std::vector<CollisionBody> all = m.bodies;
  CollisionShape ball;
  ball.kind = CollisionShape::Kind::kSphere;
  ball.a = cell.T_T_B.translation();
  ball.radius = r_ball;
  all.push_back({std::string(kBallBodyName), CollisionFrame::kT, {ball}});
  for (const CollisionBody& b : all) {
    FclBody fb;
    fb.frame = static_cast<int>(b.frame);
    AxisState lever{};
    double extent = 0, table = 0;
    for (const CollisionShape& s : b.shapes) {
      fb.shapes.push_back(ToFcl(s));
      extent = std::max(extent, Extent(s));
      table = std::max(table, TableLever(s));
    }
    if (fb.frame == kTableFrame) {
      lever[6] = table;
    } else {
      // Joint j+1's axis passes through link frame j's origin.
      for (int j = 0; j < fb.frame; ++j) {
        double reach = extent;
        for (int k = j + 1; k <= fb.frame; ++k) reach += link[k];
        lever[j] = reach;
      }
    }
    names.push_back(b.name);
    bodies.push_back(std::move(fb));
    levers.push_back(lever);
  }
  auto allowed = [&](const std::string& a, const std::string& b) {
    return std::any_of(m.allowed.begin(), m.allowed.end(), [&](const auto& p) {
      return (p.first == a && p.second == b) || (p.first == b && p.second == a);
    });
  };
  std::vector<BodyPair> pairs;
  for (int a = 0; a < static_cast<int>(bodies.size()); ++a) {
    for (int b = a + 1; b < static_cast<int>(bodies.size()); ++b) {
      const int fa = bodies[a].frame, fb = bodies[b].frame;
      if (fa == fb) continue;
      if (fa != kTableFrame && fb != kTableFrame && std::abs(fa - fb) == 1) continue;
      if (allowed(names[a], names[b])) continue;
      pairs.push_back({a, b});
    }
  }
  return std::unique_ptr<CollisionChecker>(new FclCollisionChecker(
      cell, std::move(names), std::move(bodies), std::move(pairs), std::move(levers)));
}

}  // namespace inkcell::motion
