#include "services/motion/core/kinematics.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <set>

#include "common/random.h"
#include "gtest/gtest.h"

namespace inkcell::motion {
namespace {

Joints RandomJoints(Rng& rng) {
  Joints q;
  for (double& v : q) v = rng.Uniform(-std::numbers::pi, std::numbers::pi);
  return q;
}

double MaxAbsAngleDiff(const Joints& a, const Joints& b) {
  double d = 0.0;
  for (int j = 0; j < 6; ++j) d = std::max(d, std::abs(WrapAngle(a[j] - b[j])));
  return d;
}

double MaxAbsDiff(const Joints& a, const Joints& b) {
  double d = 0.0;
  for (int j = 0; j < 6; ++j) d = std::max(d, std::abs(a[j] - b[j]));
  return d;
}

// Position (mm) and rotation-matrix element-wise errors between two poses.
void ExpectPoseNear(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b, double tol) {
  EXPECT_LE((a.translation() - b.translation()).cwiseAbs().maxCoeff(), tol);
  EXPECT_LE((a.linear() - b.linear()).cwiseAbs().maxCoeff(), tol);
}

AxisLimits WideLimits() {
  AxisLimits l;
  for (int j = 0; j < 7; ++j) {
    l.pos_min[j] = -2 * std::numbers::pi;
    l.pos_max[j] = 2 * std::numbers::pi;
    l.vel[j] = l.acc[j] = l.jerk[j] = 1.0;
  }
  return l;
}

TEST(WrapAngleTest, IntoHalfOpenInterval) {
  EXPECT_DOUBLE_EQ(WrapAngle(0.0), 0.0);
  EXPECT_DOUBLE_EQ(WrapAngle(std::numbers::pi), std::numbers::pi);
  EXPECT_DOUBLE_EQ(WrapAngle(-std::numbers::pi), std::numbers::pi);
  EXPECT_NEAR(WrapAngle(3 * std::numbers::pi), std::numbers::pi, 1e-12);
  EXPECT_NEAR(WrapAngle(2 * std::numbers::pi + 0.25), 0.25, 1e-12);
  EXPECT_NEAR(WrapAngle(-2 * std::numbers::pi - 0.25), -0.25, 1e-12);
  Rng rng(7);
  for (int i = 0; i < 1000; ++i) {
    const double a = rng.Uniform(-100.0, 100.0);
    const double w = WrapAngle(a);
    EXPECT_GT(w, -std::numbers::pi);
    EXPECT_LE(w, std::numbers::pi);
    EXPECT_NEAR(std::remainder(a - w, 2 * std::numbers::pi), 0.0, 1e-12);
  }
}

TEST(KinematicsTest, ZeroPoseIsUrConvention) {
  const RobotGeometry g;
  const Kinematics k(g);
  const Eigen::Isometry3d T = k.Forward({0, 0, 0, 0, 0, 0});
  // UR zero pose: arm stretched along x, flange offset by −(d4 + d6) in y, tool z along −y.
  EXPECT_NEAR(T.translation().x(), g.a2 + g.a3, 1e-12);
  EXPECT_NEAR(T.translation().y(), -(g.d4 + g.d6), 1e-12);
  EXPECT_NEAR(T.translation().z(), g.d1 - g.d5, 1e-12);
  EXPECT_NEAR((T.linear().col(2) - Eigen::Vector3d(0, -1, 0)).norm(), 0.0, 1e-12);
}

TEST(KinematicsTest, RandomRoundTripAllSolutionsVerified) {
  const RobotGeometry g;
  const Kinematics k(g);
  Rng rng(20240611);
  constexpr int kSamples = 2000;
  std::set<int> branches_seen;
  int with_eight = 0, own_found = 0, skipped_singular = 0;
  for (int i = 0; i < kSamples; ++i) {
    const Joints q = RandomJoints(rng);
    const Eigen::Isometry3d T = k.Forward(q);
    const std::vector<IkSolution> sols = k.Inverse(T);
    ASSERT_FALSE(sols.empty()) << "sample " << i;
    ASSERT_LE(sols.size(), 8u);
    if (sols.size() == 8) ++with_eight;
    std::set<int> branches_here;
    for (const IkSolution& s : sols) {
      SCOPED_TRACE(testing::Message() << "sample " << i << " branch " << s.branch);
      ExpectPoseNear(k.Forward(s.q), T, 1e-9);
      for (double v : s.q) {
        EXPECT_GT(v, -std::numbers::pi);
        EXPECT_LE(v, std::numbers::pi);
      }
      EXPECT_TRUE(branches_here.insert(s.branch).second) << "duplicate branch";
      branches_seen.insert(s.branch);
      EXPECT_EQ(k.BranchOf(s.q), s.branch);
    }
    const bool singular = k.WristSingularity(q) < 1e-6 || k.ShoulderSingularity(q) < 1e-3 ||
                          k.ElbowSingularity(q) < 1e-6;
    if (singular) {
      ++skipped_singular;
      continue;
    }
    const auto it = std::find_if(sols.begin(), sols.end(), [&](const IkSolution& s) {
      return MaxAbsAngleDiff(s.q, q) < 1e-8;
    });
    ASSERT_NE(it, sols.end()) << "sample " << i << ": the original q is not among the solutions";
    EXPECT_EQ(it->branch, k.BranchOf(q));
    ++own_found;
  }
  EXPECT_EQ(branches_seen.size(), 8u);
  EXPECT_EQ(own_found + skipped_singular, kSamples);
  EXPECT_GT(with_eight, kSamples / 4);
  std::printf(
      "IK round trip: %d samples, %d with 8 solutions, original found in %d, %d skipped "
      "as singular\n",
      kSamples, with_eight, own_found, skipped_singular);
}

TEST(KinematicsTest, GenericPoseHasEightDistinctBranches) {
  const Kinematics k{RobotGeometry{}};
  const Joints q = {0.3, -1.0, 1.5, -1.4, 1.2, 0.7};
  const Eigen::Isometry3d T = k.Forward(q);
  const std::vector<IkSolution> sols = k.Inverse(T);
  ASSERT_EQ(sols.size(), 8u);
  EXPECT_LT(MaxAbsAngleDiff(sols[k.BranchOf(q)].q, q), 1e-9);
  for (int b = 0; b < 8; ++b) {
    EXPECT_EQ(sols[b].branch, b);
    ExpectPoseNear(k.Forward(sols[b].q), T, 1e-9);
    for (int c = 0; c < b; ++c) EXPECT_GT(MaxAbsAngleDiff(sols[b].q, sols[c].q), 1e-3);
  }
}

TEST(KinematicsTest, WristSingularSetsQ6ToZero) {
  const Kinematics k{RobotGeometry{}};
  const Joints q = {0.4, -1.0, 1.3, -0.8, 0.0, 0.9};
  EXPECT_EQ(k.WristSingularity(q), 0.0);
  const Eigen::Isometry3d T = k.Forward(q);
  const std::vector<IkSolution> sols = k.Inverse(T);
  ASSERT_FALSE(sols.empty());
  int singular = 0;
  for (const IkSolution& s : sols) {
    ExpectPoseNear(k.Forward(s.q), T, 1e-9);
    // With q5 = 0 the q2, q3, q4 and q6 axes are parallel: a one-parameter family of solutions,
    // of which Inverse returns the member with q6 = 0 (q2..q4 then differ from the original q).
    if (std::abs(WrapAngle(s.q[0] - q[0])) < 1e-9) {
      ++singular;
      EXPECT_LT(k.WristSingularity(s.q), 1e-7);
      EXPECT_EQ(s.q[5], 0.0);
    }
  }
  EXPECT_EQ(singular, 4);
}

TEST(KinematicsTest, WristSingularFallsBackToReachableQ6) {
  // Here the q6 = 0 member of the singular family is out of the arm's reach: Inverse takes the
  // q6 nearest 0 that is reachable (the arm then stretched, q3 = 0).
  const Kinematics k{RobotGeometry{}};
  const Joints q = {
      1.0402456518547609, -0.55853179943159015, 0.057467489551361162, -0.67512914957201264, 0.0,
      -2.6092298065029684};
  const Eigen::Isometry3d T = k.Forward(q);
  const std::vector<IkSolution> sols = k.Inverse(T);
  ASSERT_FALSE(sols.empty());
  for (const IkSolution& s : sols) {
    ExpectPoseNear(k.Forward(s.q), T, 1e-6);
    EXPECT_NE(s.q[5], 0.0);
    EXPECT_LT(k.ElbowSingularity(s.q), 1e-6);
  }
}

TEST(KinematicsTest, NearSingularPosesStillSolve) {
  const Kinematics k{RobotGeometry{}};
  Rng rng(99);
  for (double eps : {1e-3, 1e-6, 1e-8, 1e-9, 1e-10, 1e-12, 0.0}) {
    for (int i = 0; i < 100; ++i) {
      SCOPED_TRACE(testing::Message() << "eps " << eps << " sample " << i);
      const Joints q = RandomJoints(rng);
      // Wrist (q5 → 0 or π), elbow (q3 → 0 or π) and, where double precision still allows it,
      // both at once. (With both within ~1e-8 of singular, rounding amplified by 1/|sin q5|
      // moves the wrist more than the stretched arm can follow and solutions may be lost.)
      std::vector<Joints> cases;
      Joints qw = q, qe = q, qb = q;
      qw[4] = (i % 2 == 0 ? 0.0 : std::numbers::pi) + eps;
      qe[2] = (i % 3 == 0 ? std::numbers::pi : 0.0) - eps;
      cases = {qw, qe};
      if (eps >= 1e-6 || eps == 0.0) {
        qb[4] = eps;
        qb[2] = -eps;
        cases.push_back(qb);
      }
      for (const Joints& c : cases) {
        const Eigen::Isometry3d T = k.Forward(c);
        const std::vector<IkSolution> sols = k.Inverse(T);
        ASSERT_FALSE(sols.empty());
        for (const IkSolution& s : sols) ExpectPoseNear(k.Forward(s.q), T, 1e-6);
      }
    }
  }
}

TEST(KinematicsTest, SingularityMeasures) {
  const RobotGeometry g;
  const Kinematics k(g);
  Rng rng(3);
  for (int i = 0; i < 200; ++i) {
    const Joints q = RandomJoints(rng);
    const Eigen::Vector3d p5 = k.WristCentre(q);
    const double expected = std::sqrt(std::max(0.0, p5.head<2>().squaredNorm() - g.d4 * g.d4));
    EXPECT_NEAR(k.ShoulderSingularity(q), expected, 1e-6);
    EXPECT_NEAR(k.WristSingularity(q), std::abs(std::sin(q[4])), 1e-15);
  }
  // Upper arm and forearm vertical (q2 = −π/2, q3 = 0) and the q5 axis vertical (q4 = −π/2):
  // the wrist centre sits over the q1 axis up to the d4 offset and the shoulder branches meet.
  Joints q = {0.2, -std::numbers::pi / 2, 0.0, -std::numbers::pi / 2, 0.8, 0.1};
  EXPECT_LT(k.ShoulderSingularity(q), 1e-9);
  const std::vector<IkSolution> sols = k.Inverse(k.Forward(q));
  ASSERT_FALSE(sols.empty());
  for (const IkSolution& s : sols) ExpectPoseNear(k.Forward(s.q), k.Forward(q), 1e-9);
}

TEST(KinematicsTest, UnreachablePoseIsEmpty) {
  const Kinematics k{RobotGeometry{}};
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(3000.0, 0.0, 0.0);
  EXPECT_TRUE(k.Inverse(T).empty());
  EXPECT_FALSE(k.InverseNearest(T, Joints{}, WideLimits()).has_value());
  // Inside the d4 cylinder around the base axis there is no solution either.
  T.translation() = Eigen::Vector3d(0.0, 0.0, 500.0);
  T.linear() = Eigen::Matrix3d::Identity();
  EXPECT_TRUE(k.Inverse(T).empty());
  // Not finite.
  T.translation() = Eigen::Vector3d(std::nan(""), 0.0, 0.0);
  EXPECT_TRUE(k.Inverse(T).empty());
}

TEST(KinematicsTest, InverseNearestPicksClosestAndUnwraps) {
  const Kinematics k{RobotGeometry{}};
  const AxisLimits limits = WideLimits();
  Rng rng(11);
  for (int i = 0; i < 500; ++i) {
    const Joints q = RandomJoints(rng);
    if (k.WristSingularity(q) < 1e-3 || k.ShoulderSingularity(q) < 1.0 ||
        k.ElbowSingularity(q) < 1e-3) {
      continue;
    }
    // The reference: q moved by 1e-4 rad and, per joint at random, by a full turn (staying
    // inside ±2π), so the answer must unwrap toward it.
    Joints ref = q;
    for (int j = 0; j < 6; ++j) {
      if (rng.Uniform() < 0.5) ref[j] += q[j] < 0 ? 2 * std::numbers::pi : -2 * std::numbers::pi;
      ref[j] += 1e-4;
    }
    const std::optional<IkSolution> s = k.InverseNearestSolution(k.Forward(q), ref, limits);
    ASSERT_TRUE(s.has_value());
    EXPECT_NEAR(MaxAbsDiff(s->q, ref), 1e-4, 1e-8) << "sample " << i;
    EXPECT_EQ(s->branch, k.BranchOf(q));
    ExpectPoseNear(k.Forward(s->q), k.Forward(q), 1e-9);
  }
}

TEST(KinematicsTest, InverseNearestRespectsLimits) {
  const Kinematics k{RobotGeometry{}};
  Rng rng(5);
  AxisLimits limits = WideLimits();
  limits.pos_min = {-1.0, -std::numbers::pi, 0.0, -2 * std::numbers::pi, 0.2, -0.5, -1.0};
  limits.pos_max = {3.0, 0.0, std::numbers::pi, 0.0, 3.0, 5.0, 1.0};
  int found = 0, none = 0;
  for (int i = 0; i < 1000; ++i) {
    const Joints q = RandomJoints(rng);
    const Eigen::Isometry3d T = k.Forward(q);
    const Joints ref = RandomJoints(rng);
    const std::optional<Joints> s = k.InverseNearest(T, ref, limits);
    // Brute force over every solution and its 2π-equivalents k ∈ [−3, 3].
    double best = std::numeric_limits<double>::infinity();
    for (const IkSolution& sol : k.Inverse(T)) {
      double dist = 0.0;
      for (int j = 0; j < 6; ++j) {
        double dj = std::numeric_limits<double>::infinity();
        for (int m = -3; m <= 3; ++m) {
          const double v = sol.q[j] + 2 * std::numbers::pi * m;
          if (v >= limits.pos_min[j] && v <= limits.pos_max[j]) {
            dj = std::min(dj, std::abs(v - ref[j]));
          }
        }
        dist = std::max(dist, dj);
      }
      best = std::min(best, dist);
    }
    if (!s) {
      EXPECT_TRUE(std::isinf(best)) << "sample " << i;
      ++none;
      continue;
    }
    ++found;
    for (int j = 0; j < 6; ++j) {
      EXPECT_GE((*s)[j], limits.pos_min[j]);
      EXPECT_LE((*s)[j], limits.pos_max[j]);
    }
    EXPECT_NEAR(MaxAbsDiff(*s, ref), best, 1e-12);
    ExpectPoseNear(k.Forward(*s), T, 1e-9);
  }
  EXPECT_GT(found, 0);
  EXPECT_GT(none, 0);
}

TEST(KinematicsTest, InverseNearestIsContinuousAlongAPath) {
  const Kinematics k{RobotGeometry{}};
  const AxisLimits limits = WideLimits();
  // A circle of radius 100 mm, the tool tilting as it goes, 0.1 mm steps.
  const Eigen::Vector3d centre(450.0, -100.0, 250.0);
  const Joints start_ref = {0.0, -1.6, 1.6, -1.6, -1.6, 0.0};
  auto pose_at = [&](double t) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.translation() = centre + 100.0 * Eigen::Vector3d(std::cos(t), std::sin(t), 0.2 * t);
    T.linear() = (Eigen::AngleAxisd(t, Eigen::Vector3d::UnitZ()) *
                  Eigen::AngleAxisd(std::numbers::pi - 0.4 * std::sin(t), Eigen::Vector3d::UnitX()))
                     .toRotationMatrix();
    return T;
  };
  std::optional<IkSolution> prev = k.InverseNearestSolution(pose_at(0.0), start_ref, limits);
  ASSERT_TRUE(prev.has_value());
  const int steps = static_cast<int>(2 * std::numbers::pi * 100.0 / 0.1);
  double max_step = 0.0;
  for (int i = 1; i <= steps; ++i) {
    const Eigen::Isometry3d T = pose_at(2 * std::numbers::pi * i / steps);
    const std::optional<IkSolution> cur = k.InverseNearestSolution(T, prev->q, limits);
    ASSERT_TRUE(cur.has_value()) << "step " << i;
    EXPECT_EQ(cur->branch, prev->branch) << "step " << i;
    max_step = std::max(max_step, MaxAbsDiff(cur->q, prev->q));
    ExpectPoseNear(k.Forward(cur->q), T, 1e-9);
    prev = cur;
  }
  EXPECT_LT(max_step, 5e-3);
  std::printf("continuity: %d steps of 0.1 mm, largest joint step %.3g rad\n", steps, max_step);
}

}  // namespace
}  // namespace inkcell::motion
