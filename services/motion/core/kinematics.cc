#include "services/motion/core/kinematics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

namespace inkcell::motion {
namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;
// acos arguments this far outside [−1, 1] are clamped and tried: near the shoulder and elbow
// singularities rounding (amplified ~1/|sin q5| near the wrist singularity) pushes them just
// outside. A clamped result is kept only if it passes the forward-kinematics check below, so a
// pose beyond reach still yields nothing.
constexpr double kDomainSlack = 1e-6;
// Below this |sin q5| the wrist is treated as singular and q6 is set to 0.
constexpr double kWristSingular = 1e-9;
// Verification of every solution by forward kinematics.
constexpr double kVerifyPositionMm = 1e-6;
constexpr double kVerifyRotation = 1e-9;

constexpr std::array<double, 6> kAlpha = {std::numbers::pi / 2,  0.0, 0.0, std::numbers::pi / 2,
                                          -std::numbers::pi / 2, 0.0};

// One standard DH link: Rz(theta) Tz(d) Tx(a) Rx(alpha).
Eigen::Isometry3d DhLink(double theta, double d, double a, double alpha) {
  const double ct = std::cos(theta), st = std::sin(theta);
  const double ca = std::cos(alpha), sa = std::sin(alpha);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  Eigen::Matrix4d& m = T.matrix();
  m << ct, -st * ca, st * sa, a * ct,  //
      st, ct * ca, -ct * sa, a * st,   //
      0.0, sa, ca, d,                  //
      0.0, 0.0, 0.0, 1.0;
  return T;
}

// Inverse of a rigid transform without the general matrix inverse.
Eigen::Isometry3d RigidInverse(const Eigen::Isometry3d& T) {
  Eigen::Isometry3d inv = Eigen::Isometry3d::Identity();
  inv.linear() = T.linear().transpose();
  inv.translation() = -(T.linear().transpose() * T.translation());
  return inv;
}

// Clamps x into [−1, 1] when it is within rounding of it; nullopt when clearly outside.
std::optional<double> UnitDomain(double x) {
  if (!(std::abs(x) <= 1.0 + kDomainSlack)) return std::nullopt;  // also rejects NaN
  return std::clamp(x, -1.0, 1.0);
}

// T_1_4 = T_0_1⁻¹ · T_W_F · T_4_6⁻¹: the target of the planar 3R chain q2, q3, q4 about z1.
Eigen::Isometry3d PlanarTarget(const RobotGeometry& g, const Eigen::Isometry3d& T_W_F, double q1,
                               double q5, double q6) {
  const Eigen::Isometry3d T01 = DhLink(q1, g.d1, 0.0, kAlpha[0]);
  const Eigen::Isometry3d T46 = DhLink(q5, g.d5, 0.0, kAlpha[4]) * DhLink(q6, g.d6, 0.0, kAlpha[5]);
  return RigidInverse(T01) * T_W_F * RigidInverse(T46);
}

// At a wrist singularity q6 is free (a one-parameter family of solutions). Returns 0 when the
// planar chain reaches its target for q6 = 0, else the q6 nearest 0 for which it does (the
// target then sits on the reach boundary), nullopt when no q6 works.
std::optional<double> SingularWristQ6(const RobotGeometry& g, const Eigen::Isometry3d& T_W_F,
                                      double q1, double q5) {
  auto reach2 = [&](double q6) {
    return PlanarTarget(g, T_W_F, q1, q5, q6).translation().head<2>().squaredNorm();
  };
  const double lo = (std::abs(g.a2) - std::abs(g.a3)) * (std::abs(g.a2) - std::abs(g.a3));
  const double hi = (std::abs(g.a2) + std::abs(g.a3)) * (std::abs(g.a2) + std::abs(g.a3));
  const double f0 = reach2(0.0);
  if (f0 >= lo && f0 <= hi) return 0.0;
  // The chain's target moves on a circle as q6 turns, so reach2(q6) = A + B cos q6 + C sin q6.
  const double fpi = reach2(std::numbers::pi);
  const double A = 0.5 * (f0 + fpi), B = 0.5 * (f0 - fpi), C = reach2(std::numbers::pi / 2) - A;
  const double M = std::hypot(B, C);
  if (!(M > 0.0)) return std::nullopt;
  const double gamma = std::atan2(C, B);
  std::optional<double> best;
  for (double bound : {lo, hi}) {
    const double c = (bound - A) / M;
    if (std::abs(c) > 1.0) continue;
    for (double sign : {1.0, -1.0}) {
      const double q6 = WrapAngle(gamma + sign * std::acos(c));
      if (!best || std::abs(q6) < std::abs(*best)) best = q6;
    }
  }
  return best;
}

bool PoseMatches(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  if ((a.translation() - b.translation()).cwiseAbs().maxCoeff() > kVerifyPositionMm) return false;
  return (a.linear() - b.linear()).cwiseAbs().maxCoeff() <= kVerifyRotation;
}

}  // namespace

Kinematics::Kinematics(const RobotGeometry& g) : g_(g) {}

Eigen::Isometry3d Kinematics::Forward(const Joints& q) const {
  const std::array<double, 6> a = {0.0, g_.a2, g_.a3, 0.0, 0.0, 0.0};
  const std::array<double, 6> d = {g_.d1, 0.0, 0.0, g_.d4, g_.d5, g_.d6};
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int i = 0; i < 6; ++i) T = T * DhLink(q[i], d[i], a[i], kAlpha[i]);
  return T;
}

std::array<Eigen::Isometry3d, 7> Kinematics::LinkFrames(const Joints& q) const {
  const std::array<double, 6> a = {0.0, g_.a2, g_.a3, 0.0, 0.0, 0.0};
  const std::array<double, 6> d = {g_.d1, 0.0, 0.0, g_.d4, g_.d5, g_.d6};
  std::array<Eigen::Isometry3d, 7> T;
  T[0] = Eigen::Isometry3d::Identity();
  for (int i = 0; i < 6; ++i) T[i + 1] = T[i] * DhLink(q[i], d[i], a[i], kAlpha[i]);
  return T;
}

std::vector<IkSolution> Kinematics::Inverse(const Eigen::Isometry3d& T_W_F) const {
  std::vector<IkSolution> out;
  if (!T_W_F.matrix().allFinite()) return out;
  const Eigen::Matrix3d& R = T_W_F.linear();
  const Eigen::Vector3d p = T_W_F.translation();
  const Eigen::Vector3d p5 = p - g_.d6 * R.col(2);

  // Shoulder: the wrist centre lies at distance d4 from the arm plane along z1 = (s1, −c1, 0):
  // p5x·s1 − p5y·c1 = d4.
  const double r = std::hypot(p5.x(), p5.y());
  if (!(r > 0.0)) return out;
  const std::optional<double> shoulder_cos = UnitDomain(g_.d4 / r);
  if (!shoulder_cos) return out;
  const double phi = std::atan2(p5.y(), p5.x());
  const double shoulder = std::acos(*shoulder_cos);

  for (int bs = 0; bs < 2; ++bs) {
    const double q1 = phi + std::numbers::pi / 2 + (bs == 0 ? shoulder : -shoulder);
    const double s1 = std::sin(q1), c1 = std::cos(q1);

    // Wrists 2 and 3: z1 = (s1, −c1, 0) seen from the flange frame is (s5·c6, −s5·s6, c5).
    // (c5 equals (p·z1 − d4)/d6, the textbook formula, since q1 puts p5 at d4 along z1; the
    // atan2 form stays well conditioned near q5 = 0 and π where acos does not.)
    const double wx = R(0, 0) * s1 - R(1, 0) * c1;
    const double wy = R(0, 1) * s1 - R(1, 1) * c1;
    const double wz = R(0, 2) * s1 - R(1, 2) * c1;
    const double q5_abs = std::atan2(std::hypot(wx, wy), wz);  // [0, π]

    for (int bw = 0; bw < 2; ++bw) {
      const double q5 = bw == 0 ? q5_abs : -q5_abs;
      const double s5 = std::sin(q5);
      double q6 = 0.0;
      if (std::abs(s5) >= kWristSingular) {
        const double sign = s5 > 0 ? 1.0 : -1.0;
        q6 = std::atan2(-wy * sign, wx * sign);
      } else {
        const std::optional<double> free_q6 = SingularWristQ6(g_, T_W_F, q1, q5);
        if (!free_q6) continue;
        q6 = *free_q6;
      }

      // The planar 3R chain q2, q3, q4 about z1.
      const Eigen::Isometry3d T14 = PlanarTarget(g_, T_W_F, q1, q5, q6);
      const double px = T14.translation().x(), py = T14.translation().y();
      const std::optional<double> c3 =
          UnitDomain((px * px + py * py - g_.a2 * g_.a2 - g_.a3 * g_.a3) / (2.0 * g_.a2 * g_.a3));
      if (!c3) continue;
      const double q3_abs = std::acos(*c3);
      const double q234 = std::atan2(T14.linear()(1, 0), T14.linear()(0, 0));

      for (int be = 0; be < 2; ++be) {
        const double q3 = be == 0 ? q3_abs : -q3_abs;
        const double q2 =
            std::atan2(py, px) - std::atan2(g_.a3 * std::sin(q3), g_.a2 + g_.a3 * std::cos(q3));
        const double q4 = q234 - q2 - q3;
        IkSolution s;
        s.q = {WrapAngle(q1), WrapAngle(q2), WrapAngle(q3),
               WrapAngle(q4), WrapAngle(q5), WrapAngle(q6)};
        s.branch = 4 * bs + 2 * bw + be;
        if (PoseMatches(Forward(s.q), T_W_F)) out.push_back(s);
      }
    }
  }
  return out;
}

std::optional<IkSolution> Kinematics::InverseNearestSolution(const Eigen::Isometry3d& T_W_F,
                                                             const Joints& reference,
                                                             const AxisLimits& limits) const {
  for (double v : reference) {
    if (!std::isfinite(v)) return std::nullopt;
  }
  std::optional<IkSolution> best;
  double best_dist = std::numeric_limits<double>::infinity();
  for (const IkSolution& s : Inverse(T_W_F)) {
    IkSolution cand = s;
    double dist = 0.0;
    bool ok = true;
    for (int j = 0; j < 6 && ok; ++j) {
      // Admissible 2π-equivalents q + 2πk, k in [k_lo, k_hi]; |q + 2πk − ref| is convex in k,
      // so the best admissible k is the unconstrained one clamped into the range.
      const double lo = limits.pos_min[j], hi = limits.pos_max[j];
      if (!(lo <= hi)) {
        ok = false;
        break;
      }
      const double k_lo = std::ceil((lo - s.q[j]) / kTwoPi);
      const double k_hi = std::floor((hi - s.q[j]) / kTwoPi);
      if (k_lo > k_hi) {
        ok = false;
        break;
      }
      const double k = std::clamp(std::round((reference[j] - s.q[j]) / kTwoPi), k_lo, k_hi);
      cand.q[j] = s.q[j] + kTwoPi * k;
      // Rounding in the products above must not push a value just outside the limits.
      cand.q[j] = std::clamp(cand.q[j], lo, hi);
      dist = std::max(dist, std::abs(cand.q[j] - reference[j]));
    }
    if (ok && dist < best_dist) {
      best_dist = dist;
      best = cand;
    }
  }
  return best;
}

std::optional<Joints> Kinematics::InverseNearest(const Eigen::Isometry3d& T_W_F,
                                                 const Joints& reference,
                                                 const AxisLimits& limits) const {
  std::optional<IkSolution> s = InverseNearestSolution(T_W_F, reference, limits);
  if (!s) return std::nullopt;
  return s->q;
}

Eigen::Vector3d Kinematics::WristCentre(const Joints& q) const {
  const Eigen::Isometry3d T = Forward(q);
  return T.translation() - g_.d6 * T.linear().col(2);
}

double Kinematics::WristSingularity(const Joints& q) const { return std::abs(std::sin(q[4])); }

double Kinematics::ShoulderSingularity(const Joints& q) const {
  const Eigen::Vector3d p5 = WristCentre(q);
  return std::abs(p5.x() * std::cos(q[0]) + p5.y() * std::sin(q[0]));
}

double Kinematics::ElbowSingularity(const Joints& q) const { return std::abs(std::sin(q[2])); }

int Kinematics::BranchOf(const Joints& q) const {
  const Eigen::Vector3d p5 = WristCentre(q);
  const double along_x1 = p5.x() * std::cos(q[0]) + p5.y() * std::sin(q[0]);
  const int shoulder = along_x1 > 0.0 ? 1 : 0;
  const int wrist = std::sin(q[4]) < 0.0 ? 1 : 0;
  const int elbow = std::sin(q[2]) < 0.0 ? 1 : 0;
  return 4 * shoulder + 2 * wrist + elbow;
}

Eigen::Isometry3d BallInWorld(const Cell& cell, const Eigen::Matrix3d& R_T_B, double q7) {
  Eigen::Isometry3d T_T_B = Eigen::Isometry3d::Identity();
  T_T_B.linear() = R_T_B;
  T_T_B.translation() = cell.T_T_B.translation();
  return cell.T_W_T * Eigen::AngleAxisd(q7, Eigen::Vector3d::UnitZ()) * T_T_B;
}

Eigen::Vector3d PenTipW(const Cell& cell, const Kinematics& k, const std::array<double, kAxes>& q) {
  const Joints j = {q[0], q[1], q[2], q[3], q[4], q[5]};
  return (k.Forward(j) * cell.T_F_P).translation();
}

}  // namespace inkcell::motion
