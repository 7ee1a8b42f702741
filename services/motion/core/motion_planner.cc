#include "services/motion/core/motion_planner.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/time/clock.h"
#include "common/status_macros.h"
#include "services/motion/core/cubic_spline.h"
#include "services/motion/core/fcl_collision_checker.h"
#include "services/motion/core/jerk_profile.h"
#include "services/motion/core/joint_move.h"

namespace inkcell::motion {
namespace {

constexpr double kPi = std::numbers::pi;

// A path sample before IK: pen tip in B, outward normal, desired speed, valve, label.
struct Raw {
  Eigen::Vector3d p, n;
  double v = 0;
  bool ink = false;
  int curve = -1;  // index of the curve it belongs to (-1: transition, approach, retract)
};

// The polyline's neighbours of a segment, for a smooth subdivision: the point before its start
// and the one after its end (null: none, or a corner there).
struct Neighbours {
  const Eigen::Vector3d* before = nullptr;
  const Eigen::Vector3d* after = nullptr;
};

// Appends the segment from the last point to `p`, subdivided to ≤ step mm. The inserted points
// lie on the uniform Catmull–Rom cubic through the neighbours (the 4-point interpolatory scheme
// at a midpoint), not on the chord: on the chord every input vertex is a kink between two
// straight pieces, which the joints' C² splines turn into a third derivative — and a jerk —
// that alternates sample by sample (a tight transition of 0.5 mm points turning 10–18° each
// needed the pen to crawl). A neighbour across a turn sharper than `corner_cos` is not used, so
// a corner stays a corner.
void AppendTo(std::vector<Raw>& out, const Eigen::Vector3d& p, const Eigen::Vector3d& n, double v,
              bool ink, int curve, double step, Neighbours nb = {}, double corner_cos = 1.0) {
  if (out.empty()) {
    out.push_back({p, n.normalized(), v, ink, curve});
    return;
  }
  const Raw last = out.back();
  const double d = (p - last.p).norm();
  if (d < 0.3 * step) {
    // The same point (within 0.3 of a sample step, e.g. two curves meeting at a groove
    // crossing): keep the stricter of the two speeds and the new labels (a curve start).
    out.back().v = std::min(out.back().v, v);
    out.back().ink = ink;
    out.back().curve = curve;
    return;
  }
  auto smooth = [&](const Eigen::Vector3d* q, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
    // q beyond a, seen from b: usable when the turn at a is gentler than a corner.
    if (q == nullptr) return false;
    const Eigen::Vector3d u = a - *q, w = b - a;
    return u.norm() > 1e-9 && w.norm() > 1e-9 && u.normalized().dot(w.normalized()) >= corner_cos;
  };
  const Eigen::Vector3d p0 = smooth(nb.before, last.p, p) ? *nb.before : 2 * last.p - p;
  const Eigen::Vector3d p3 = smooth(nb.after, p, last.p) ? *nb.after : 2 * p - last.p;
  const int k = std::max(1, static_cast<int>(std::ceil(d / step)));
  for (int i = 1; i <= k; ++i) {
    const double f = static_cast<double>(i) / k;
    const Eigen::Vector3d c =
        i == k ? p
               : 0.5 * (2 * last.p + (p - p0) * f + (2 * p0 - 5 * last.p + 4 * p - p3) * f * f +
                        (-p0 + 3 * last.p - 3 * p + p3) * f * f * f);
    out.push_back({c, ((1 - f) * last.n + f * n).normalized(), v, ink, curve});
  }
}

// The IK solution on `branch` (if it exists within the limits), else the one nearest `ref`;
// every joint is unwrapped to the 2π-equivalent nearest `ref` within the position limits.
std::optional<IkSolution> SolveOnBranch(const Kinematics& kin, const Eigen::Isometry3d& T_W_F,
                                        const Joints& ref, int branch, const AxisLimits& lim) {
  std::optional<IkSolution> same, nearest;
  double nearest_d = std::numeric_limits<double>::infinity();
  for (IkSolution sol : kin.Inverse(T_W_F)) {
    bool ok = true;
    double d = 0;
    for (int j = 0; j < 6 && ok; ++j) {
      double v = sol.q[j] + 2 * kPi * std::round((ref[j] - sol.q[j]) / (2 * kPi));
      if (v < lim.pos_min[j]) v += 2 * kPi;
      if (v > lim.pos_max[j]) v -= 2 * kPi;
      ok = v >= lim.pos_min[j] && v <= lim.pos_max[j];
      sol.q[j] = v;
      d = std::max(d, std::abs(v - ref[j]));
    }
    if (!ok) continue;
    if (sol.branch == branch) same = sol;
    if (d < nearest_d) {
      nearest_d = d;
      nearest = sol;
    }
  }
  return same ? same : nearest;
}

// Step 1: approach → curves and transitions in ink order → retract, as pen-tip samples in B
// at most `o.sample_mm` apart; adds the inked and transition lengths to the report.
std::vector<Raw> BuildPath(const MotionInput& in, const MotionOptions& o, MotionReport* rep) {
  const double v_ink = o.ink_speed_mm_s;
  const double corner_cos = std::cos(o.corner_angle_deg * kPi / 180.0);
  std::vector<Raw> raw;
  const auto& c0 = in.curves.front();
  raw.push_back({c0.points.front() + o.approach_mm * c0.normals.front().normalized(),
                 c0.normals.front().normalized(), o.approach_speed_factor * v_ink, false, -1});
  for (std::size_t k = 0; k < in.curves.size(); ++k) {
    const auto& c = in.curves[k];
    const int ci = static_cast<int>(k);
    AppendTo(raw, c.points.front(), c.normals.front(), o.approach_speed_factor * v_ink, false, -1,
             o.sample_mm);
    raw.back().curve = ci;
    raw.back().ink = true;
    raw.back().v = v_ink;
    const std::size_t m = c.points.size();
    for (std::size_t i = 1; i < m; ++i) {
      Neighbours nb;
      if (i >= 2 || c.closed) nb.before = &c.points[i >= 2 ? i - 2 : m - 1];
      if (i + 1 < m || c.closed) nb.after = &c.points[i + 1 < m ? i + 1 : 0];
      AppendTo(raw, c.points[i], c.normals[i], v_ink, true, ci, o.sample_mm, nb, corner_cos);
    }
    if (c.closed) {
      const Neighbours nb{m >= 2 ? &c.points[m - 2] : nullptr, m >= 2 ? &c.points[1] : nullptr};
      AppendTo(raw, c.points.front(), c.normals.front(), v_ink, true, ci, o.sample_mm, nb,
               corner_cos);
    }
    rep->inked_length_mm += c.length_mm;
    if (k < in.transitions.size()) {
      const auto& t = in.transitions[k];
      for (std::size_t i = 0; i < t.points.size(); ++i) {
        const double f = i < t.speed_factor.size() ? t.speed_factor[i] : 0.5;
        Neighbours nb;
        if (i >= 2) nb.before = &t.points[i - 2];
        if (i + 1 < t.points.size()) nb.after = &t.points[i + 1];
        AppendTo(raw, t.points[i], t.normals[i], f * v_ink, false, -1, o.sample_mm, nb, corner_cos);
      }
      rep->transition_length_mm += t.length_mm;
    }
  }
  const Raw end = raw.back();
  AppendTo(raw, end.p + o.approach_mm * end.n, end.n, o.approach_speed_factor * v_ink, false, -1,
           o.sample_mm);
  return raw;
}

// The path's length bounds its sample count: refuse a plan whose path would need more than
// kMaxPathSamples samples before any of them is made.
absl::Status CheckPathSize(const MotionInput& in, const MotionOptions& o) {
  double length = 2 * o.approach_mm;
  Eigen::Vector3d last = in.curves.front().points.front();
  auto add = [&](const Eigen::Vector3d& p) {
    length += (p - last).norm();
    last = p;
  };
  for (std::size_t k = 0; k < in.curves.size(); ++k) {
    for (const Eigen::Vector3d& p : in.curves[k].points) add(p);
    if (in.curves[k].closed) add(in.curves[k].points.front());
    if (k < in.transitions.size()) {
      for (const Eigen::Vector3d& p : in.transitions[k].points) add(p);
    }
  }
  // Each segment adds at most one sample more than its length needs.
  const double samples = length / o.sample_mm + 2.0 * static_cast<double>(in.curves.size()) +
                         static_cast<double>(in.transitions.size());
  if (!(samples <= static_cast<double>(kMaxPathSamples))) {
    return absl::ResourceExhaustedError(
        absl::StrFormat("path: %.4g mm at %.2g mm spacing would be %.4g samples; the limit is "
                        "%zu (is the plan in mm?)",
                        length, o.sample_mm, samples, kMaxPathSamples));
  }
  return absl::OkStatus();
}

// A trajectory of `duration_s` sampled every `cycle_s` must fit options.max_samples.
absl::Status CheckDuration(double duration_s, double cycle_s, const MotionOptions& o) {
  const double samples = std::ceil(duration_s / cycle_s) + 1;
  if (!(samples <= static_cast<double>(o.max_samples))) {
    return absl::ResourceExhaustedError(absl::StrFormat(
        "trajectory: %.4g s at a %.3g ms bus cycle would be %.4g samples; the limit is %zu "
        "(%.0f s): raise ink_speed_mm_s (now %g mm/s) or split the plan",
        duration_s, 1000 * cycle_s, samples, o.max_samples,
        static_cast<double>(o.max_samples - 1) * cycle_s, o.ink_speed_mm_s));
  }
  return absl::OkStatus();
}

// Step 2: the turntable angle along the path — the contact point kept at the preferred azimuth,
// smoothed along the path and weighted by sin² of its angle from the table axis.
std::vector<double> TableAngles(const Cell& cell, const Eigen::Matrix3d& R_T_B,
                                const std::vector<Raw>& raw, const std::vector<double>& s,
                                const MotionOptions& o, const std::vector<double>& az_offset) {
  const std::size_t n = raw.size();
  const Eigen::Vector3d c_T = cell.T_T_B.translation();
  std::vector<double> target(n), weight(n);
  double prev = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d p_T = c_T + R_T_B * raw[i].p;
    const double rho2 = p_T.x() * p_T.x() + p_T.y() * p_T.y();
    weight[i] = rho2 / std::max(1e-9, (p_T - c_T).squaredNorm());
    double a = o.preferred_azimuth_rad + az_offset[i] - std::atan2(p_T.y(), p_T.x());
    a = i == 0 ? WrapAngle(a) : prev + WrapAngle(a - prev);  // unwrap: continuous table angle
    target[i] = a;
    prev = a;
  }
  std::vector<double> q7(n);
  {
    const double sigma = o.table_smoothing_mm;
    std::size_t lo = 0, hi = 0;
    for (std::size_t i = 0; i < n; ++i) {
      while (s[i] - s[lo] > 3 * sigma) ++lo;
      while (hi + 1 < n && s[hi + 1] - s[i] <= 3 * sigma) ++hi;
      double num = 0, den = 0;
      for (std::size_t j = lo; j <= hi; ++j) {
        // A Gaussian tapered to zero at ±3σ with three vanishing derivatives: samples entering
        // and leaving the window do not step the angle's derivatives (a plain cut Gaussian
        // does, by up to e^-4.5 of the target's swing, which at the poles is a jerk of the
        // table far over its limit).
        const double d = (s[j] - s[i]) / sigma, u = d / 3.0;
        const double taper = (1 - u * u) * (1 - u * u) * (1 - u * u) * (1 - u * u);
        const double w = std::exp(-0.5 * d * d) * taper * (weight[j] + 1e-3);
        num += w * target[j];
        den += w;
      }
      q7[i] = num / den;
    }
  }

  return q7;
}

// One choice of the planner's freedom (step 3b): a pen roll and a table azimuth offset per curve
// (index into MotionOptions::roll_offsets_rad / azimuth_offsets_rad), one IK branch for the
// whole path.
struct Choice {
  std::vector<std::size_t> roll, azimuth;  // per curve
  int branch = 0;
  bool branch_required = false;  // not the home branch: refuse the choice when it is not there
};

// Where each path sample stands between the curves, for values chosen per curve: on curve k
// the value of k; on the transition from k to k+1 a smoothstep from k's to k+1's over its path
// length (so the table and the pen's roll change while the pen is off the ball); the approach
// takes the first curve's, the retract the last's. owner[i] is the curve whose choice a
// collision at sample i is blamed on: its own, or the next one for a transition (the one it
// leads to), the last for the retract.
struct CurveBlend {
  std::vector<int> prev, next;  // curve before/after (−1: none), equal on a curve
  std::vector<double> f;        // weight of `next` (0 on a curve)
  std::vector<int> owner;
};

CurveBlend BlendAlongPath(const std::vector<Raw>& raw, const std::vector<double>& s) {
  const std::size_t n = raw.size();
  CurveBlend b;
  b.prev.assign(n, -1);
  b.next.assign(n, -1);
  b.f.assign(n, 0.0);
  b.owner.assign(n, 0);
  std::vector<double> s_prev_end(n, 0.0), s_next_start(n, 0.0);
  int last = -1;
  double last_s = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (raw[i].curve >= 0) {
      last = raw[i].curve;
      last_s = s[i];
    }
    b.prev[i] = last;
    s_prev_end[i] = last_s;
  }
  int next = -1;
  double next_s = 0;
  for (std::size_t i = n; i-- > 0;) {
    if (raw[i].curve >= 0) {
      next = raw[i].curve;
      next_s = s[i];
    }
    b.next[i] = next;
    s_next_start[i] = next_s;
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (raw[i].curve >= 0) {
      b.prev[i] = b.next[i] = raw[i].curve;
    } else if (b.prev[i] < 0) {
      b.prev[i] = b.next[i];  // the approach
    } else if (b.next[i] < 0) {
      b.next[i] = b.prev[i];  // the retract
    } else {
      const double len = s_next_start[i] - s_prev_end[i];
      const double u = len > 0 ? std::clamp((s[i] - s_prev_end[i]) / len, 0.0, 1.0) : 1.0;
      b.f[i] = u * u * (3 - 2 * u);
    }
    b.owner[i] = b.next[i];
  }
  return b;
}

// The per-sample value of a per-curve choice.
std::vector<double> Blended(const CurveBlend& b, const std::vector<double>& options,
                            const std::vector<std::size_t>& per_curve) {
  std::vector<double> v(b.f.size());
  for (std::size_t i = 0; i < v.size(); ++i) {
    const double a = options[per_curve[b.prev[i]]], c = options[per_curve[b.next[i]]];
    v[i] = a + b.f[i] * (c - a);
  }
  return v;
}

// Whether the pen's roll about its axis can move any collision body. With the pen on the
// flange's z axis the roll turns only q6, so only the bodies carried by the flange, and those
// only when not symmetric about that axis (the default pen's cylinders and capsules lie on it).
// Otherwise the rolls are not searched: every one would give the same distances.
bool RollMovesABody(const Cell& cell) {
  auto on_axis = [](const Eigen::Vector3d& p) { return std::hypot(p.x(), p.y()) < 1e-9; };
  // A pen off the q6 axis or tilted to it: its roll moves the whole wrist.
  if (!on_axis(cell.T_F_P.translation()) || !on_axis(cell.T_F_P.linear().col(2))) return true;
  for (const CollisionBody& b : cell.collision.bodies) {
    if (b.frame != CollisionFrame::kF) continue;
    for (const CollisionShape& sh : b.shapes) {
      const bool axial =
          sh.kind == CollisionShape::Kind::kBox
              ? false
              : on_axis(sh.a) && (sh.kind == CollisionShape::Kind::kSphere || on_axis(sh.b));
      if (!axial) return true;
    }
  }
  return false;
}

// Steps 2–3 for one choice: the turntable angle and the robot joints at every path sample
// (out[i][6] the table). OUT_OF_RANGE naming the point when a pose is unreachable or a joint
// would jump, *fail_at that path sample.
absl::Status SolveJoints(const Cell& cell, const MotionInput& in, const std::vector<Raw>& raw,
                         const std::vector<double>& s, const MotionOptions& o,
                         const Kinematics& kin, const CurveBlend& blend, const Choice& c,
                         std::vector<std::array<double, 7>>* out, double* min_wrist,
                         int* branch_out, std::optional<std::size_t>* fail_at) {
  const std::size_t n = raw.size();
  const std::vector<double> q7 =
      TableAngles(cell, in.R_T_B, raw, s, o, Blended(blend, o.azimuth_offsets_rad, c.azimuth));
  const std::vector<double> rolls = Blended(blend, o.roll_offsets_rad, c.roll);
  const Eigen::Isometry3d T_P_F = cell.T_F_P.inverse();
  std::vector<std::array<double, 7>>& q = *out;
  q.assign(n, {});
  Joints ref = cell.home;
  int branch = c.branch;
  // Solve with open position limits; each joint's whole range is then shifted by the multiple of
  // 2π that fits it inside the real limits (a wrist may need most of its ±2π, not from where the
  // first sample happens to unwrap).
  AxisLimits open = cell.limits;
  for (int j = 0; j < 6; ++j) {
    open.pos_min[j] = -1e3;
    open.pos_max[j] = 1e3;
  }
  Eigen::Vector3d last_x = Eigen::Vector3d::UnitY();
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Isometry3d T_W_B = BallInWorld(cell, in.R_T_B, q7[i]);
    const Eigen::Vector3d z = -(T_W_B.linear() * raw[i].n).normalized();
    Eigen::Vector3d x = Eigen::Vector3d::UnitY() - Eigen::Vector3d::UnitY().dot(z) * z;
    x = x.norm() > 0.2 ? x.normalized() : (last_x - last_x.dot(z) * z).normalized();
    last_x = x;
    Eigen::Isometry3d T_W_P = Eigen::Isometry3d::Identity();
    T_W_P.linear().col(0) = x;
    T_W_P.linear().col(1) = z.cross(x);
    T_W_P.linear().col(2) = z;
    // The pen's roll about its own axis.
    T_W_P.linear() = T_W_P.linear() * Eigen::AngleAxisd(rolls[i], Eigen::Vector3d::UnitZ());
    T_W_P.translation() = T_W_B * raw[i].p;
    const std::optional<IkSolution> ik = SolveOnBranch(kin, T_W_P * T_P_F, ref, branch, open);
    std::optional<Joints> sol;
    if (ik) {
      sol = ik->q;
      if (i == 0) {
        // Another branch asked for but not there at the start: the same as one tried already.
        if (ik->branch != branch && c.branch_required) {
          return absl::OutOfRangeError(
              absl::StrCat("IK branch ", c.branch, " does not exist at the start"));
        }
        branch = ik->branch;
        *branch_out = branch;
      }
    }
    const std::string where = raw[i].curve >= 0
                                  ? absl::StrFormat("curve '%s' at %.1f mm of the path",
                                                    in.curves[raw[i].curve].name, s[i])
                                  : absl::StrFormat("a transition at %.1f mm of the path", s[i]);
    if (!sol) {
      *fail_at = i;
      const Eigen::Vector3d pw = T_W_P.translation();
      return absl::OutOfRangeError(absl::StrFormat(
          "%s (pen tip (%.1f, %.1f, %.1f) mm in W) is not reachable within the joint limits", where,
          pw.x(), pw.y(), pw.z()));
    }
    if (i > 0) {
      double step = 0;
      int worst = 0;
      for (int j = 0; j < 6; ++j) {
        if (std::abs((*sol)[j] - ref[j]) > step) {
          step = std::abs((*sol)[j] - ref[j]);
          worst = j;
        }
      }
      if (step > o.max_joint_step_rad) {
        *fail_at = i;
        return absl::OutOfRangeError(absl::StrFormat(
            "%s needs joint q%d to jump from %.3f to %.3f rad between neighbouring samples (a "
            "branch switch, a singularity or the end of its range)",
            where, worst + 1, ref[worst], (*sol)[worst]));
      }
    }
    ref = *sol;
    for (int j = 0; j < 6; ++j) q[i][j] = (*sol)[j];
    q[i][6] = q7[i];
    *min_wrist = std::min(*min_wrist, kin.WristSingularity(*sol));
  }
  for (int j = 0; j < 7; ++j) {
    double lo = q[0][j], hi = q[0][j];
    for (const auto& qi : q) {
      lo = std::min(lo, qi[j]);
      hi = std::max(hi, qi[j]);
    }
    const double lim_lo = cell.limits.pos_min[j], lim_hi = cell.limits.pos_max[j];
    // Candidate shifts k·2π that fit [lo, hi] inside the limits; prefer the one that starts
    // nearest the home configuration (the table: nearest 0).
    const double start_ref = j < 6 ? cell.home[j] : 0.0;
    const double k_min = std::ceil((lim_lo - lo) / (2 * kPi) - 1e-12);
    const double k_max = std::floor((lim_hi - hi) / (2 * kPi) + 1e-12);
    if (k_min > k_max) {
      return absl::OutOfRangeError(absl::StrFormat(
          "the path needs joint q%d over %.3f rad (from %.3f to %.3f), more than its limits "
          "[%.3f, %.3f] allow",
          j + 1, hi - lo, lo, hi, lim_lo, lim_hi));
    }
    const double k_best = std::clamp(std::round((start_ref - q[0][j]) / (2 * kPi)), k_min, k_max);
    for (auto& qi : q) qi[j] += 2 * kPi * k_best;
  }

  return absl::OkStatus();
}

// Where path position `sk` (mm) is, for people: "curve 3 'ring-1' at 41.5 mm of 216.0 mm (path
// 812.0 mm)", "the transition after curve 2, 3.1 mm into it (path ...)", "the approach ...".
std::string DescribePathPosition(const std::vector<Raw>& raw, const std::vector<double>& s,
                                 const MotionInput& in, double sk) {
  const std::size_t n = raw.size();
  std::size_t i = static_cast<std::size_t>(std::upper_bound(s.begin(), s.end(), sk) - s.begin());
  i = i == 0 ? 0 : std::min(n - 1, i - 1);
  if (raw[i].curve >= 0 && raw[i].ink) {
    const int c = raw[i].curve;
    std::size_t j = i;
    while (j > 0 && raw[j - 1].curve == c && raw[j - 1].ink) --j;
    return absl::StrFormat("curve %d '%s' at %.1f mm of %.1f mm (path %.1f mm)", c,
                           in.curves[c].name, sk - s[j], in.curves[c].length_mm, sk);
  }
  std::size_t j = i;
  while (j > 0 && !(raw[j].curve >= 0 && raw[j].ink)) --j;
  if (!(raw[j].curve >= 0 && raw[j].ink)) {
    return absl::StrFormat("the approach to curve 0, %.1f mm into it (path %.1f mm)", sk, sk);
  }
  const int c = raw[j].curve;
  const bool last = static_cast<std::size_t>(c) + 1 >= in.curves.size();
  return absl::StrFormat("the %s after curve %d '%s', %.1f mm into it (path %.1f mm)",
                         last ? "retract" : "transition", c, in.curves[c].name, sk - s[j], sk);
}

// A checker with no bodies: the preferred choice is taken as it is.
class NoCollisions final : public CollisionChecker {
 public:
  const std::vector<std::string>& body_names() const override { return names_; }
  const std::vector<BodyPair>& pairs() const override { return pairs_; }
  void Distances(const AxisState&, std::span<const std::size_t>, std::span<double>) const override {
  }
  const AxisState& Levers(int) const override { return levers_; }

 private:
  std::vector<std::string> names_;
  std::vector<BodyPair> pairs_;
  AxisState levers_{};
};

// A park move, rest to rest: along the joints' straight line; where that comes closer than the
// clearance (the arm folding through itself or past the ball between two poses that are clear),
// the same move in two legs through a via pose, the first of these that is clear: the cell's
// home pose (the pen high above the ball), the arm's joints (q1..q3) moved first and the wrist's
// (q4..q6) after, the wrist's first, the home pose's arm with the target's or the start's wrist;
// the table half way. *clear (may be null: step 6 checks every sample anyway) says whether the
// move returned keeps the clearance (always true without a checker); *via_count counts the
// moves made in two legs.
Trajectory ParkMove(const Cell& cell, const CollisionChecker* checker, const AxisState& from,
                    const AxisState& to, const MotionOptions& o, double cycle_s, int* via_count,
                    bool* clear) {
  Trajectory direct = JerkLimitedJointMove(from, to, cell.limits, o.park_limit_fraction, cycle_s);
  bool ignored = true;
  if (clear == nullptr) clear = &ignored;
  *clear = true;
  if (checker == nullptr) return direct;
  auto is_clear = [&](const Trajectory& m) {
    return !CheckClearance(
                *checker, m.samples.size(),
                [&](std::size_t k) -> const AxisState& { return m.samples[k].q; },
                cell.collision.clearance_mm, /*stop_at_first=*/true)
                .first;
  };
  if (is_clear(direct)) return direct;
  // Arm joints from / wrist joints from: 0 home, 1 the move's start, 2 its target.
  constexpr int kArm[5] = {0, 2, 1, 0, 0}, kWrist[5] = {0, 1, 2, 2, 1};
  for (int kind = 0; kind < 5; ++kind) {
    AxisState via = from;
    for (int j = 0; j < kRobotJoints; ++j) {
      const int src = j < 3 ? kArm[kind] : kWrist[kind];
      via[j] = src == 0 ? cell.home[j] : src == 1 ? from[j] : to[j];
    }
    via[kTurntableAxis] = 0.5 * (from[kTurntableAxis] + to[kTurntableAxis]);
    Trajectory legs = JerkLimitedJointMove(from, via, cell.limits, o.park_limit_fraction, cycle_s);
    const Trajectory second =
        JerkLimitedJointMove(via, to, cell.limits, o.park_limit_fraction, cycle_s);
    legs.samples.insert(legs.samples.end(), second.samples.begin() + 1, second.samples.end());
    for (std::size_t k = 0; k < legs.samples.size(); ++k) legs.samples[k].t = k * cycle_s;
    if (is_clear(legs)) {
      ++*via_count;
      return legs;
    }
  }
  *clear = false;
  return direct;
}

// The park moves of a chosen path (ParkMove both ways) and how many of them go through a via.
struct ParkMoves {
  Trajectory in, out;
  int vias = 0;
};

// Step 3b: the planner's freedom, searched per curve. For each IK branch (the home branch,
// then its wrist and elbow flips) every curve starts at the preferred roll and azimuth offset;
// the path samples are checked in order and the curve a collision is blamed on (CurveBlend::owner)
// moves to its next choice (azimuths outermost, rolls innermost), until the whole path keeps the
// clearance — each curve's choice only ever advances, so at most the sum of the curves' choices
// are solved per branch — or a curve has no choice left, which ends the branch. The first clear
// path gives *q. When none is, the preferred reachable one (the bus-cycle check then names its
// first collision) and *path_clear = false; when none is reachable, the preferred choice's error.
// With `park` (and MotionOptions::park_moves) a path counts as clear only with its park moves
// clear too, and the accepted path's moves are left in *park for step 5b.
absl::Status ChooseJoints(const Cell& cell, const MotionInput& in, const std::vector<Raw>& raw,
                          const std::vector<double>& s, const MotionOptions& o,
                          const Kinematics& kin, const CollisionChecker& checker,
                          std::vector<std::array<double, 7>>* q, bool* path_clear,
                          MotionReport* rep, std::optional<ParkMoves>* park) {
  const int home = kin.BranchOf(cell.home);
  std::vector<int> branches = {home};
  if (o.try_other_branches) branches.insert(branches.end(), {home ^ 2, home ^ 1});
  const CurveBlend blend = BlendAlongPath(raw, s);
  const std::size_t curves = in.curves.size();
  const std::size_t n_roll = RollMovesABody(cell) ? o.roll_offsets_rad.size() : 1;
  const std::size_t n_choices = o.azimuth_offsets_rad.size() * n_roll;
  absl::Status first_error;
  std::optional<std::vector<std::array<double, 7>>> fallback;
  Choice fallback_choice;
  double fallback_wrist = 1;
  int fallback_branch = home;
  std::size_t tried = 0;
  auto accept = [&](std::vector<std::array<double, 7>>&& joints, const Choice& c, double wrist,
                    int branch) {
    *q = std::move(joints);
    rep->curve_roll_offsets_rad.resize(curves);
    rep->curve_azimuth_offsets_rad.resize(curves);
    for (std::size_t k = 0; k < curves; ++k) {
      rep->curve_roll_offsets_rad[k] = o.roll_offsets_rad[c.roll[k]];
      rep->curve_azimuth_offsets_rad[k] = o.azimuth_offsets_rad[c.azimuth[k]];
    }
    rep->roll_offset_rad = rep->curve_roll_offsets_rad.front();
    rep->azimuth_offset_rad = rep->curve_azimuth_offsets_rad.front();
    rep->ik_branch = branch;
    rep->min_wrist_singularity = wrist;
    rep->avoidance_candidates = tried;
  };
  for (std::size_t bi = 0; bi < branches.size(); ++bi) {
    Choice c{std::vector<std::size_t>(curves, 0), std::vector<std::size_t>(curves, 0), branches[bi],
             bi > 0};
    std::vector<std::size_t> index(curves, 0);  // per curve: azimuth · n_roll + roll
    std::size_t changed = 0;                    // the curve whose choice changed last
    for (;;) {
      std::vector<std::array<double, 7>> joints;
      double wrist = 1;
      int branch = c.branch;
      ++tried;
      std::optional<std::size_t> fail_at;  // the path sample a failed choice failed at
      const absl::Status st =
          SolveJoints(cell, in, raw, s, o, kin, blend, c, &joints, &wrist, &branch, &fail_at);
      std::optional<std::size_t> hit;  // the first colliding path sample
      if (st.ok()) {
        const absl::Time t0 = absl::Now();
        const ClearanceResult r = CheckClearance(
            checker, joints.size(), [&](std::size_t k) -> const AxisState& { return joints[k]; },
            cell.collision.clearance_mm, /*stop_at_first=*/true);
        rep->collision_check_ms += absl::ToDoubleMilliseconds(absl::Now() - t0);
        rep->collision_queries += r.queries;
        // The park moves to the path's start and from its end must be clear too: where one is
        // not, the first or the last curve's choice moves on.
        std::optional<std::size_t> park_hit;
        ParkMoves moves;
        if (!r.first && o.park_moves && park != nullptr) {
          bool in_clear = true, out_clear = true;
          moves.in = ParkMove(cell, &checker, cell.park, joints.front(), o, cell.bus_cycle_s,
                              &moves.vias, &in_clear);
          if (in_clear) {
            moves.out = ParkMove(cell, &checker, joints.back(),
                                 EndParkPose(cell.park, cell.limits, joints.back()), o,
                                 cell.bus_cycle_s, &moves.vias, &out_clear);
          }
          if (!in_clear) park_hit = 0;
          if (!out_clear) park_hit = joints.size() - 1;
        }
        if (!r.first && !park_hit) {
          accept(std::move(joints), c, wrist, branch);
          if (park != nullptr && o.park_moves) *park = std::move(moves);
          *path_clear = true;
          return absl::OkStatus();
        }
        hit = r.first ? r.first->sample : *park_hit;
        if (!fallback) {
          fallback = std::move(joints);
          fallback_choice = c;
          fallback_wrist = wrist;
          fallback_branch = branch;
        }
      } else {
        if (first_error.ok()) first_error = st;
        // Unreachable or through a wrist singularity at a path sample: that sample's curve moves
        // on to its next choice, as for a collision (another table angle turns the pen's
        // orientation relative to the arm).
        hit = fail_at;
      }
      // An unreachable choice: the branch ends when it is its first (preferred) one, else the
      // curve changed last (which made it unreachable) moves on.
      if (!hit && std::all_of(index.begin(), index.end(), [](std::size_t v) { return v == 0; })) {
        break;
      }
      const std::size_t k = hit ? static_cast<std::size_t>(blend.owner[*hit]) : changed;
      if (++index[k] >= n_choices) break;  // the curve has no choice left: the branch fails
      changed = k;
      c.azimuth[k] = index[k] / n_roll;
      c.roll[k] = index[k] % n_roll;
    }
  }
  if (!fallback) return first_error;
  accept(std::move(*fallback), fallback_choice, fallback_wrist, fallback_branch);
  *path_clear = false;
  return absl::OkStatus();
}

}  // namespace

AxisState EndParkPose(const AxisState& park, const AxisLimits& limits, const AxisState& end) {
  AxisState end_park = park;
  const double turns = std::round((end[kTurntableAxis] - park[kTurntableAxis]) / (2 * kPi));
  const double table = park[kTurntableAxis] + turns * 2 * kPi;
  if (table >= limits.pos_min[kTurntableAxis] && table <= limits.pos_max[kTurntableAxis]) {
    end_park[kTurntableAxis] = table;
  }
  return end_park;
}

absl::Status MotionOptions::Validate() const {
  auto positive = [](const char* name, double v) -> absl::Status {
    if (!(v > 0) || !std::isfinite(v)) {
      return absl::InvalidArgumentError(absl::StrCat(name, ": ", v, " is not a finite number > 0"));
    }
    return absl::OkStatus();
  };
  INKCELL_RETURN_IF_ERROR(positive("ink_speed_mm_s", ink_speed_mm_s));
  INKCELL_RETURN_IF_ERROR(positive("path_accel_mm_s2", path_accel_mm_s2));
  INKCELL_RETURN_IF_ERROR(positive("path_jerk_mm_s3", path_jerk_mm_s3));
  if (!(jerk_window_s == 0 || (jerk_window_s >= 1e-4 && jerk_window_s <= 1))) {
    return absl::InvalidArgumentError(absl::StrCat(
        "jerk_window_s: ", jerk_window_s, " is neither 0 (from the limits) nor in [0.0001, 1] s"));
  }
  INKCELL_RETURN_IF_ERROR(positive("approach_mm", approach_mm));
  INKCELL_RETURN_IF_ERROR(positive("table_smoothing_mm", table_smoothing_mm));
  INKCELL_RETURN_IF_ERROR(positive("sample_mm", sample_mm));
  INKCELL_RETURN_IF_ERROR(positive("max_joint_step_rad", max_joint_step_rad));
  if (ink_speed_mm_s < kMinInkSpeedMmS || ink_speed_mm_s > kMaxInkSpeedMmS) {
    return absl::InvalidArgumentError(absl::StrCat("ink_speed_mm_s: ", ink_speed_mm_s,
                                                   " mm/s is outside ", kMinInkSpeedMmS, "–",
                                                   kMaxInkSpeedMmS, " mm/s"));
  }
  if (sample_mm < 0.05) {
    return absl::InvalidArgumentError(absl::StrCat("sample_mm: ", sample_mm, " is below 0.05 mm"));
  }
  if (max_samples == 0) return absl::InvalidArgumentError("max_samples: 0");
  if (!(park_limit_fraction > 0 && park_limit_fraction <= 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("park_limit_fraction: ", park_limit_fraction, " is not in (0, 1]"));
  }
  for (const auto& [name, values] :
       {std::pair<const char*, const std::vector<double>*>{"roll_offsets_rad", &roll_offsets_rad},
        {"azimuth_offsets_rad", &azimuth_offsets_rad}}) {
    if (values->empty() || values->size() > 16) {
      return absl::InvalidArgumentError(
          absl::StrCat(name, ": ", values->size(), " values, need 1..16"));
    }
    for (double v : *values) {
      if (!std::isfinite(v) || std::abs(v) > 2 * kPi) {
        return absl::InvalidArgumentError(absl::StrCat(name, ": ", v, " is not finite within ±2π"));
      }
    }
  }
  if (!(approach_speed_factor > 0 && approach_speed_factor <= 1) ||
      !(limit_margin > 0 && limit_margin <= 1) || sample_mm > 2) {
    return absl::InvalidArgumentError(
        "motion options: need 0 < approach_speed_factor ≤ 1, 0 < limit_margin ≤ 1, "
        "sample_mm ≤ 2");
  }
  if (!std::isfinite(preferred_azimuth_rad) || !std::isfinite(corner_angle_deg) ||
      !std::isfinite(approach_speed_factor) || !std::isfinite(limit_margin)) {
    return absl::InvalidArgumentError(
        "motion options: preferred_azimuth_rad, corner_angle_deg, approach_speed_factor and "
        "limit_margin must be finite");
  }
  return absl::OkStatus();
}

absl::StatusOr<MotionInput> MotionInputFromScanFrame(const Cell& cell,
                                                     std::vector<planning::InkCurve> curves,
                                                     std::vector<planning::Transition> transitions,
                                                     const Eigen::Isometry3d& T_S_B,
                                                     const Eigen::Isometry3d& T_W_S,
                                                     double holder_tolerance_mm) {
  planning::TransformPlan(T_S_B.inverse(), &curves, &transitions);
  return MotionInputFromBallFrame(cell, std::move(curves), std::move(transitions), T_S_B, T_W_S,
                                  holder_tolerance_mm);
}

absl::StatusOr<MotionInput> MotionInputFromBallFrame(const Cell& cell,
                                                     std::vector<planning::InkCurve> curves,
                                                     std::vector<planning::Transition> transitions,
                                                     const Eigen::Isometry3d& T_S_B,
                                                     const Eigen::Isometry3d& T_W_S,
                                                     double holder_tolerance_mm) {
  const Eigen::Vector3d centre_W = T_W_S * T_S_B.translation();
  const Eigen::Vector3d holder_W = cell.T_W_T * cell.T_T_B.translation();
  const double off = (centre_W - holder_W).norm();
  if (off > holder_tolerance_mm) {
    return absl::FailedPreconditionError(absl::StrFormat(
        "the scanned ball centre (%.1f, %.1f, %.1f) mm in W is %.1f mm from the cell's ball "
        "holder (%.1f, %.1f, %.1f): the scan was not made in this cell or T_W_S is wrong "
        "(tolerance %.1f mm)",
        centre_W.x(), centre_W.y(), centre_W.z(), off, holder_W.x(), holder_W.y(), holder_W.z(),
        holder_tolerance_mm));
  }
  MotionInput in;
  in.curves = std::move(curves);
  in.transitions = std::move(transitions);
  in.R_T_B = cell.T_W_T.linear().transpose() * T_W_S.linear() * T_S_B.linear();
  return in;
}

absl::StatusOr<MotionResult> PlanMotion(const Cell& cell, const MotionInput& in,
                                        const MotionOptions& o) {
  INKCELL_RETURN_IF_ERROR(o.Validate());
  INKCELL_RETURN_IF_ERROR(cell.Validate());
  if (in.curves.empty()) return absl::InvalidArgumentError("the plan has no curves");
  if (!in.transitions.empty() && in.transitions.size() + 1 != in.curves.size()) {
    return absl::InvalidArgumentError(absl::StrCat("the plan has ", in.curves.size(),
                                                   " curves but ", in.transitions.size(),
                                                   " transitions (need curves − 1)"));
  }
  for (const auto& c : in.curves) {
    if (c.points.size() < 2 || c.normals.size() != c.points.size()) {
      return absl::InvalidArgumentError(
          absl::StrCat("curve '", c.name, "' needs ≥ 2 points and one normal each"));
    }
    for (std::size_t i = 0; i < c.points.size(); ++i) {
      if (!c.points[i].allFinite() || !c.normals[i].allFinite() || c.normals[i].norm() < 0.5) {
        return absl::InvalidArgumentError(
            absl::StrCat("curve '", c.name, "' point ", i, " is not finite or has no normal"));
      }
    }
  }
  for (std::size_t k = 0; k < in.transitions.size(); ++k) {
    const auto& t = in.transitions[k];
    if (t.normals.size() != t.points.size()) {
      return absl::InvalidArgumentError(
          absl::StrCat("transition ", k, " needs one normal per point"));
    }
    for (std::size_t i = 0; i < t.points.size(); ++i) {
      const double f = i < t.speed_factor.size() ? t.speed_factor[i] : 0.5;
      if (!t.points[i].allFinite() || !t.normals[i].allFinite() || !(f > 0 && f <= 1)) {
        return absl::InvalidArgumentError(absl::StrCat(
            "transition ", k, " point ", i, " is not finite or its speed factor is not in (0, 1]"));
      }
    }
  }
  if (!std::isfinite(in.ball_radius_mm) || in.ball_radius_mm < 0) {
    return absl::InvalidArgumentError(absl::StrCat(
        "ball_radius_mm: ", in.ball_radius_mm, " is not a finite radius ≥ 0 (0: from the curves)"));
  }
  INKCELL_RETURN_IF_ERROR(CheckPathSize(in, o));
  const double v_ink = o.ink_speed_mm_s;
  MotionResult result;
  MotionReport& rep = result.report;

  // 1. The path; 2. the turntable along it.
  std::vector<Raw> raw = BuildPath(in, o, &rep);
  const std::size_t n = raw.size();
  std::vector<double> s(n, 0.0);
  for (std::size_t i = 1; i < n; ++i) s[i] = s[i - 1] + (raw[i].p - raw[i - 1].p).norm();
  {
    // No time law is faster than the desired speeds: refuse a trajectory too long to sample
    // before the expensive steps (the exact count is checked again before sampling).
    double t_min = 0;
    for (std::size_t i = 0; i + 1 < n; ++i) {
      t_min += (s[i + 1] - s[i]) / std::max(raw[i].v, raw[i + 1].v);
    }
    INKCELL_RETURN_IF_ERROR(CheckDuration(t_min, cell.bus_cycle_s, o));
  }

  const Kinematics kin(cell.robot);
  // 3b. The collision bodies; the ball is the scan's fitted sphere (or the curves' outermost
  // point) minus the model's margin.
  rep.ball_radius_mm = in.ball_radius_mm;
  rep.ball_radius_source = "scan";
  if (in.ball_radius_mm == 0) {
    rep.ball_radius_source = "curves";
    for (const auto& c : in.curves) {
      for (const Eigen::Vector3d& p : c.points) {
        rep.ball_radius_mm = std::max(rep.ball_radius_mm, p.norm());
      }
    }
  }
  rep.clearance_mm = cell.collision.clearance_mm;
  std::unique_ptr<CollisionChecker> checker;
  if (o.collisions != CollisionPolicy::kOff) {
    INKCELL_ASSIGN_OR_RETURN(checker, MakeFclCollisionChecker(cell, rep.ball_radius_mm));
  }
  std::vector<std::array<double, 7>> q;
  std::vector<double> q7;
  bool path_clear = false;
  std::optional<ParkMoves> chosen_park;  // the park moves the search checked (kRefuse)
  if (o.collisions == CollisionPolicy::kRefuse) {
    INKCELL_RETURN_IF_ERROR(
        ChooseJoints(cell, in, raw, s, o, kin, *checker, &q, &path_clear, &rep, &chosen_park));
  } else {
    // The preferred choice only.
    MotionOptions one = o;
    one.roll_offsets_rad = {o.roll_offsets_rad.front()};
    one.azimuth_offsets_rad = {o.azimuth_offsets_rad.front()};
    one.try_other_branches = false;
    const NoCollisions none;
    INKCELL_RETURN_IF_ERROR(
        ChooseJoints(cell, in, raw, s, one, kin, none, &q, &path_clear, &rep, nullptr));
  }
  q7.resize(n);
  for (std::size_t i = 0; i < n; ++i) q7[i] = q[i][6];

  // 4. Time law over the squared path speed x = ṡ².
  std::vector<std::array<double, 7>> d1(n), d2(n);
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t a = i == 0 ? 0 : i - 1, b = i + 1 == n ? n - 1 : i + 1;
    for (int j = 0; j < 7; ++j) {
      d1[i][j] = (s[b] > s[a]) ? (q[b][j] - q[a][j]) / (s[b] - s[a]) : 0.0;
      if (i == 0 || i + 1 == n) {
        d2[i][j] = 0;
      } else {
        const double h1 = s[i] - s[i - 1], h2 = s[i + 1] - s[i];
        d2[i][j] = 2.0 * ((q[i + 1][j] - q[i][j]) / h2 - (q[i][j] - q[i - 1][j]) / h1) / (h1 + h2);
      }
    }
  }
  const double m = o.limit_margin;
  std::vector<double> xmax(n), xdes(n);
  std::vector<int> tight_axis(n, -1);
  std::vector<char> tight_acc(n, 0);
  for (std::size_t i = 0; i < n; ++i) {
    xdes[i] = raw[i].v * raw[i].v;
    double x = xdes[i];
    for (int j = 0; j < 7; ++j) {
      const double vl = m * cell.limits.vel[j], al = m * cell.limits.acc[j];
      if (std::abs(d1[i][j]) > 1e-12) {
        const double xv = (vl / d1[i][j]) * (vl / d1[i][j]);
        if (xv < x) {
          x = xv;
          tight_axis[i] = j;
          tight_acc[i] = 0;
        }
      }
      if (std::abs(d2[i][j]) > 1e-12) {
        const double xa = al / std::abs(d2[i][j]);
        if (xa < x) {
          x = xa;
          tight_axis[i] = j;
          tight_acc[i] = 1;
        }
      }
    }
    xmax[i] = x;
  }
  xmax.front() = xmax.back() = 0;
  // Corners of the pen path (the approach meeting a curve, two curves meeting at a point, the
  // corners of a retract): no finite speed turns a corner, so the pen stops there.
  std::size_t corners = 0;
  for (std::size_t i = 1; i + 1 < n; ++i) {
    const Eigen::Vector3d a = raw[i].p - raw[i - 1].p, b = raw[i + 1].p - raw[i].p;
    if (a.norm() > 1e-9 && b.norm() > 1e-9 &&
        a.normalized().dot(b.normalized()) < std::cos(o.corner_angle_deg * kPi / 180.0)) {
      xmax[i] = 0;
      ++corners;
    }
  }
  rep.corner_stops = corners;
  // One-sided joint slopes at the corners: the end slopes of the joint splines on either side, so
  // the interpolation does not round the corner into its neighbouring stretches (the pen is at
  // rest there, so the joint velocity is continuous all the same).
  std::vector<std::array<double, 7>> tan_in = d1, tan_out = d1;
  for (std::size_t i = 1; i + 1 < n; ++i) {
    if (xmax[i] != 0) continue;
    const double h1 = s[i] - s[i - 1], h2 = s[i + 1] - s[i];
    for (int j = 0; j < 7; ++j) {
      tan_in[i][j] = h1 > 0 ? (q[i][j] - q[i - 1][j]) / h1 : 0.0;
      tan_out[i][j] = h2 > 0 ? (q[i + 1][j] - q[i][j]) / h2 : 0.0;
      // The time law at the stop must respect the steeper side, not the average of the two.
      d1[i][j] = std::abs(tan_in[i][j]) > std::abs(tan_out[i][j]) ? tan_in[i][j] : tan_out[i][j];
      d2[i][j] = 0;
    }
  }
  // The same profile with the path acceleration limit alone tells where joints bind.
  std::vector<double> xfree = xdes;
  xfree.front() = xfree.back() = 0;
  for (std::size_t i = 1; i + 1 < n; ++i) {
    if (xmax[i] == 0) xfree[i] = 0;  // the corner stops are not joint limits
  }
  for (std::size_t i = 0; i + 1 < n; ++i) {
    xfree[i + 1] = std::min(xfree[i + 1], xfree[i] + 2 * (s[i + 1] - s[i]) * o.path_accel_mm_s2);
  }
  for (std::size_t i = n - 1; i > 0; --i) {
    xfree[i - 1] = std::min(xfree[i - 1], xfree[i] + 2 * (s[i] - s[i - 1]) * o.path_accel_mm_s2);
  }
  // 4b–5. Profile, jerk smoothing, sampling, then a check of every bus-cycle sample by finite
  // differences: where the joints still exceed a limit (between path samples the interpolant can
  // curve more than the samples show; the smoothing averages speed over a window), the speed and
  // the path acceleration there are lowered and the whole profile is computed again.
  //
  // The acceleration-limited profile (pieces of constant s̈) is smoothed by a moving average of
  // width w in time (jerk_profile.h): s̈ continuous, s⃛ ≤ Δs̈ / w. A joint's jerk is
  // q'''·ṡ³ + 3·q''·ṡ·s̈ + q'·s⃛; the last term dominates where the pen starts and stops, and
  // |q'·Δs̈| ≤ 2·acc limit, so w ≥ 2·acc/jerk per joint (and the path's own 2·a/j) bounds it.
  double window_s = o.jerk_window_s;
  if (window_s == 0) {
    window_s = std::max(2 * cell.bus_cycle_s, 2 * o.path_accel_mm_s2 / o.path_jerk_mm_s3);
    for (int j = 0; j < 7; ++j) {
      window_s = std::max(window_s, 2 * cell.limits.acc[j] / cell.limits.jerk[j]);
    }
  }
  std::vector<double> x, t;
  std::vector<char> repaired(n, 0);
  std::vector<int> jerk_axis(n, -1);        // the axis whose jerk limit lowered the speed here
  std::vector<double> accel_scale(n, 1.0);  // path acceleration factor, lowered by the check
  Trajectory& traj = result.trajectory;
  traj.cycle_s = cell.bus_cycle_s;
  std::vector<double> sample_s;  // the smoothed path position of every bus-cycle sample
  std::optional<SmoothedPathProfile> profile;
  double T = 0;
  for (int attempt = 0;; ++attempt) {
    x = xmax;
    // Largest s̈ allowed at a sample with squared speed xv, in the direction `sign` (+1 speeding
    // up forwards, −1 for the backward pass).
    auto sdd_max = [&](std::size_t i, double xv, double sign) {
      double best = o.path_accel_mm_s2;
      for (int j = 0; j < 7; ++j) {
        const double qp = d1[i][j];
        if (std::abs(qp) < 1e-12) continue;
        const double al = m * cell.limits.acc[j];
        const double room = al - sign * (qp > 0 ? 1 : -1) * d2[i][j] * xv;
        best = std::min(best, std::max(0.0, room) / std::abs(qp));
      }
      return accel_scale[i] * best;
    };
    for (std::size_t i = 0; i + 1 < n; ++i) {
      const double h = s[i + 1] - s[i];
      x[i + 1] = std::min(x[i + 1], x[i] + 2 * h * sdd_max(i, x[i], +1));
    }
    for (std::size_t i = n - 1; i > 0; --i) {
      const double h = s[i] - s[i - 1];
      x[i - 1] = std::min(x[i - 1], x[i] + 2 * h * sdd_max(i, x[i], -1));
    }
    // The raw profile as pieces of constant s̈; a dwell of w at every stop inside the path so
    // the smoothed pen comes to rest there too. stops[k]: path sample of the k-th stop,
    // stop_t[k]: when the smoothed profile is at rest there.
    std::vector<AccelPiece> pieces;
    pieces.reserve(n + 16);
    std::vector<std::size_t> stops = {0};
    std::vector<double> stop_t = {0.0};
    double t_raw = 0;
    for (std::size_t i = 0; i + 1 < n; ++i) {
      if (i > 0 && x[i] == 0) {
        pieces.push_back({window_s, 0.0});
        t_raw += window_s;
        stops.push_back(i);
        stop_t.push_back(t_raw);
      }
      const double h = s[i + 1] - s[i];
      const double vsum = std::sqrt(x[i]) + std::sqrt(x[i + 1]);
      if (!(vsum > 1e-9)) {
        // Two stops in a row (the two sides of a corner a hair apart): creep across, speeding
        // up and slowing down at the path acceleration.
        if (h > 2.0) {
          return absl::OutOfRangeError(absl::StrFormat(
              "the speed profile stalls at %.1f mm of the path (a joint limit allows no motion)",
              s[i]));
        }
        const double a = std::max(1e-3, std::min(sdd_max(i, 0.0, +1), sdd_max(i + 1, 0.0, -1)));
        const double half = std::sqrt(h / a);
        pieces.push_back({half, a});
        pieces.push_back({half, -a});
        t_raw += 2 * half;
        continue;
      }
      const double dt = 2 * h / vsum;
      pieces.push_back({dt, (x[i + 1] - x[i]) / (2 * h)});
      t_raw += dt;
    }
    profile.emplace(std::move(pieces), SmoothingOptions{.window_s = window_s});
    stops.push_back(n - 1);
    stop_t.push_back(profile->duration_s());

    // 5. Sampling at the bus cycle: the smoothed path position, then per stretch between two
    // stops a C² cubic spline of each joint in path length (cubic_spline.h).
    T = profile->duration_s();
    INKCELL_RETURN_IF_ERROR(CheckDuration(T, traj.cycle_s, o));
    const std::size_t samples = static_cast<std::size_t>(std::ceil(T / traj.cycle_s)) + 1;
    traj.samples.assign(samples, TrajectorySample{});
    sample_s.assign(samples, 0.0);
    std::size_t stretch = 0;
    std::vector<CubicSpline> splines;
    std::array<std::size_t, 7> hints{};
    auto build_stretch = [&](std::size_t k) {
      const std::size_t a = stops[k], b = stops[k + 1];
      splines.clear();
      hints.fill(0);
      const std::vector<double> knots(s.begin() + a, s.begin() + b + 1);
      for (int j = 0; j < 7; ++j) {
        std::vector<double> y(b - a + 1);
        for (std::size_t i = a; i <= b; ++i) y[i - a] = q[i][j];
        splines.emplace_back(knots, std::move(y), tan_out[a][j], tan_in[b][j]);
      }
    };
    build_stretch(0);
    for (std::size_t k = 0; k < samples; ++k) {
      const double tk = std::min(T, k * traj.cycle_s);
      while (stretch + 2 < stops.size() && tk > stop_t[stretch + 1]) build_stretch(++stretch);
      const double sk = std::clamp(profile->At(tk).s_mm, s[stops[stretch]], s[stops[stretch + 1]]);
      sample_s[k] = sk;
      TrajectorySample& out = traj.samples[k];
      out.t = k * traj.cycle_s;
      for (int j = 0; j < 7; ++j) out.q[j] = splines[j].At(sk, &hints[j]);
    }

    // Check: finite differences of the samples against the real (not margined) limits; jerk as
    // the third difference over one cycle.
    std::vector<double> scale(n, 1.0), ascale(n, 1.0);
    std::vector<int> jerk_hit(n, -1);
    bool violated = false;
    std::string worst_where;
    double worst_ratio = 1.0;
    std::size_t si = 0;
    const double dtc = traj.cycle_s;
    // The maxima of the accepted (last) round are the report's.
    rep.max_vel.fill(0);
    rep.max_acc.fill(0);
    rep.max_jerk.fill(0);
    const auto& sm = traj.samples;
    for (std::size_t k = 0; k + 1 < samples; ++k) {
      while (si + 2 < n && s[si + 1] <= sample_s[k]) ++si;
      for (int j = 0; j < 7; ++j) {
        const double v = std::abs(sm[k + 1].q[j] - sm[k].q[j]) / dtc;
        const double acc_k =
            k == 0 ? 0.0 : std::abs(sm[k + 1].q[j] - 2 * sm[k].q[j] + sm[k - 1].q[j]) / (dtc * dtc);
        const double jerk_k =
            k == 0 || k + 2 >= samples
                ? 0.0
                : std::abs(sm[k + 2].q[j] - 3 * sm[k + 1].q[j] + 3 * sm[k].q[j] - sm[k - 1].q[j]) /
                      (dtc * dtc * dtc);
        rep.max_vel[j] = std::max(rep.max_vel[j], v);
        rep.max_acc[j] = std::max(rep.max_acc[j], acc_k);
        rep.max_jerk[j] = std::max(rep.max_jerk[j], jerk_k);
        const double vl = cell.limits.vel[j], al = cell.limits.acc[j], jl = cell.limits.jerk[j];
        double f = 1.0, g = 1.0;
        if (v > vl) f = std::min(f, std::pow(0.95 * m * vl / v, 2));
        if (acc_k > al) {
          // Both terms of q̈ = q''·ṡ² + q'·s̈ shrink: the speed and the path acceleration.
          f = std::min(f, 0.9 * m * al / acc_k);
          g = std::min(g, 0.9 * m * al / acc_k);
        }
        if (jerk_k > jl) {
          // q⃛ = q'''·ṡ³ + 3·q''·ṡ·s̈ + q'·s⃛: the speed as the cube root, s̈ (and with it s⃛)
          // in proportion.
          // Gently per round (ṡ² by at most 4×, s̈ by at most 0.7×) and repeated: a spike far over
          // the limit is often one the smoothing spreads, and lowering all around it at once
          // costs far more time than it needs (on a tight transition lowering s̈ mostly
          // lengthens the ramps into it).
          f = std::min(f, std::max(0.25, std::pow(0.9 * m * jl / jerk_k, 2.0 / 3.0)));
          g = std::min(g, std::max(0.7, 0.9 * m * jl / jerk_k));
        }
        if (f < 1.0 || g < 1.0) {
          violated = true;
          const double ratio = std::max({v / vl, acc_k / al, jerk_k / jl});
          if (ratio > worst_ratio) {
            worst_ratio = ratio;
            const char* what = ratio == v / vl       ? "velocity"
                               : ratio == acc_k / al ? "acceleration"
                                                     : "jerk";
            worst_where = absl::StrFormat("q%d at %.3f s (%.1f mm of the path, %.2f× its %s limit)",
                                          j + 1, sm[k].t, s[si], ratio, what);
          }
          // A neighbourhood of ±20 path samples (±10 mm at 0.5 mm): the interpolant's excess
          // spreads over several samples. Jerk alone: ±4 — wider (±20) slowed the tight
          // transitions of the classic-8-gap ball far more than they need.
          const std::size_t reach = v > vl || acc_k > al ? 20 : 4;
          for (std::size_t w = si > reach ? si - reach : 0; w <= std::min(n - 1, si + reach + 1);
               ++w) {
            scale[w] = std::min(scale[w], f);
            ascale[w] = std::min(ascale[w], g);
            if (jerk_k > jl) jerk_hit[w] = j;
          }
        }
      }
    }
    if (!violated) break;
    if (attempt >= 30) {
      return absl::OutOfRangeError(absl::StrCat(
          "the trajectory cannot be kept within the joint limits by slowing down (30 attempts); "
          "worst: ",
          worst_where));
    }
    for (std::size_t i = 0; i < n; ++i) {
      if (scale[i] < 1.0 || ascale[i] < 1.0) {
        if (x[i] > 0) xmax[i] = std::min(xmax[i], x[i]) * scale[i];
        accel_scale[i] *= ascale[i];
        repaired[i] = 1;
        if (jerk_hit[i] >= 0) jerk_axis[i] = jerk_hit[i];
      }
    }
  }
  // 5b. From the park pose to the path's start and from its end back to the park pose (the
  // table to the park angle's whole turn nearest the end), so that the next ball's trajectory
  // starts where this one ends. The moves' samples take the path position −1 (before) and
  // end + 1 (after), so the valve timing below never looks into them.
  std::size_t park_in = 0;
  const std::size_t path_samples = traj.samples.size();
  double t_in = 0;
  if (o.park_moves) {
    const AxisState end_park = EndParkPose(cell.park, cell.limits, traj.samples.back().q);
    // The search's own moves when they join the timed path exactly (its first and last sample are
    // the path's first and last pose); otherwise made again here.
    const bool reuse = chosen_park && chosen_park->in.cycle_s == traj.cycle_s &&
                       !chosen_park->in.samples.empty() && !chosen_park->out.samples.empty() &&
                       chosen_park->in.samples.back().q == traj.samples.front().q &&
                       chosen_park->out.samples.front().q == traj.samples.back().q &&
                       chosen_park->out.samples.back().q == end_park;
    if (reuse) rep.park_moves_via = chosen_park->vias;
    const Trajectory move_in =
        reuse ? std::move(chosen_park->in)
              : ParkMove(cell, checker.get(), cell.park, traj.samples.front().q, o, traj.cycle_s,
                         &rep.park_moves_via, nullptr);
    const Trajectory move_out = reuse
                                    ? std::move(chosen_park->out)
                                    : ParkMove(cell, checker.get(), traj.samples.back().q, end_park,
                                               o, traj.cycle_s, &rep.park_moves_via, nullptr);
    park_in = move_in.samples.size() - 1;  // its last sample is the path's first
    const std::size_t park_out = move_out.samples.size() - 1;
    std::vector<TrajectorySample> all(move_in.samples.begin(), move_in.samples.end() - 1);
    all.insert(all.end(), traj.samples.begin(), traj.samples.end());
    all.insert(all.end(), move_out.samples.begin() + 1, move_out.samples.end());
    for (std::size_t k = 0; k < all.size(); ++k) all[k].t = k * traj.cycle_s;
    traj.samples = std::move(all);
    std::vector<double> ss(park_in, -1.0);
    ss.insert(ss.end(), sample_s.begin(), sample_s.end());
    ss.insert(ss.end(), park_out, s.back() + 1.0);
    sample_s = std::move(ss);
    t_in = park_in * traj.cycle_s;
    rep.park_in_s = t_in;
    rep.park_out_s = park_out * traj.cycle_s;
    // The moves and their junctions with the path, by the same finite differences.
    const auto& sm = traj.samples;
    const double dtc = traj.cycle_s;
    // The path's interior was checked above.
    const std::size_t skip_from = park_in + 2, skip_to = park_in + path_samples - 3;
    for (std::size_t k = 1; k + 2 < sm.size(); ++k) {
      if (k > skip_from && k < skip_to) {
        k = skip_to - 1;
        continue;
      }
      for (int j = 0; j < 7; ++j) {
        rep.max_vel[j] = std::max(rep.max_vel[j], std::abs(sm[k + 1].q[j] - sm[k].q[j]) / dtc);
        rep.max_acc[j] =
            std::max(rep.max_acc[j],
                     std::abs(sm[k + 1].q[j] - 2 * sm[k].q[j] + sm[k - 1].q[j]) / (dtc * dtc));
        rep.max_jerk[j] = std::max(rep.max_jerk[j], std::abs(sm[k + 2].q[j] - 3 * sm[k + 1].q[j] +
                                                             3 * sm[k].q[j] - sm[k - 1].q[j]) /
                                                        (dtc * dtc * dtc));
      }
    }
  }
  auto where = [&](std::size_t k) {
    if (k < park_in) return std::string("the move from the park pose to the start");
    if (k >= park_in + path_samples) return std::string("the move from the end to the park pose");
    return DescribePathPosition(raw, s, in, sample_s[k]);
  };

  // 6. Every bus-cycle sample against the collision model.
  if (checker != nullptr) {
    const absl::Time t_check = absl::Now();
    const ClearanceResult cr = CheckClearance(
        *checker, traj.samples.size(),
        [&](std::size_t k) -> const AxisState& { return traj.samples[k].q; },
        cell.collision.clearance_mm, /*stop_at_first=*/false);
    rep.collision_check_ms += absl::ToDoubleMilliseconds(absl::Now() - t_check);
    rep.collision_queries += cr.queries;
    rep.clearances = cr.pairs;
    if (cr.closest) {
      const PairClearance& c = cr.pairs[*cr.closest];
      rep.min_clearance_mm = c.min_mm;
      rep.min_clearance_pair = absl::StrCat(c.a, " / ", c.b);
      rep.min_clearance_sample = c.sample;
      rep.min_clearance_t_s = traj.samples[c.sample].t;
      rep.min_clearance_where = where(c.sample);
    }
    if (cr.first) {
      // Refused because no choice kept the path clear: the path's own first collision is the
      // one to name (a park move may come under the clearance earlier, near the same body).
      ClearanceViolation first = *cr.first;
      if (o.collisions == CollisionPolicy::kRefuse && !path_clear) {
        const ClearanceResult on_path = CheckClearance(
            *checker, path_samples,
            [&](std::size_t k) -> const AxisState& { return traj.samples[park_in + k].q; },
            cell.collision.clearance_mm, /*stop_at_first=*/true);
        if (on_path.first) {
          first = *on_path.first;
          first.sample += park_in;
        }
      }
      const PairClearance& c = cr.pairs[first.pair];
      rep.collision = absl::StrFormat(
          "collision at trajectory sample %zu (t = %.3f s), %s: '%s' and '%s' %s, under the "
          "cell's clearance of %.1f mm; %s",
          first.sample, traj.samples[first.sample].t, where(first.sample), c.a, c.b,
          first.distance_mm < 0 ? std::string("overlap")
                                : absl::StrFormat("are %.3f mm apart", first.distance_mm),
          cell.collision.clearance_mm,
          o.collisions == CollisionPolicy::kReport
              ? std::string("reported only (CollisionPolicy::kReport: no other choice tried)")
          : path_clear ? "the path samples were clear, the motion between them is not"
                       : absl::StrFormat("none of the %zu choices tried (turntable azimuth "
                                         "offsets and pen rolls per curve, IK branches) keeps "
                                         "the path and its park moves clear",
                                         rep.avoidance_candidates));
      if (o.collisions == CollisionPolicy::kRefuse) {
        return absl::FailedPreconditionError(rep.collision);
      }
    }
  }
  // When the smoothed pen is at each path sample (linear between the bus-cycle samples), and the
  // valve: open before the curve start by the on-delay, close before its end by the off-delay, so
  // ink flows exactly over the curve.
  t.assign(n, 0.0);
  {
    std::size_t k = 0;
    for (std::size_t i = 0; i < n; ++i) {
      while (k + 2 < sample_s.size() && sample_s[k + 1] < s[i]) ++k;
      const double s0 = sample_s[k], s1 = sample_s[k + 1];
      const double f = s1 > s0 ? std::clamp((s[i] - s0) / (s1 - s0), 0.0, 1.0) : 0.0;
      t[i] = std::min(t_in + T, (k + f) * traj.cycle_s);
    }
    t.back() = t_in + T;
  }
  std::vector<std::pair<double, double>> windows;
  for (std::size_t i = 0; i < n;) {
    if (raw[i].curve < 0 || !raw[i].ink) {
      ++i;
      continue;
    }
    std::size_t j = i;
    while (j + 1 < n && raw[j + 1].curve == raw[i].curve && raw[j + 1].ink) ++j;
    windows.push_back({t[i] - cell.valve_on_delay_s, t[j] - cell.valve_off_delay_s});
    i = j + 1;
  }
  for (TrajectorySample& out : traj.samples) {
    for (const auto& [on, off] : windows) out.valve |= out.t >= on && out.t < off;
  }
  result.path.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    PathSample& ps = result.path[i];
    ps.p_B = raw[i].p;
    ps.n_B = raw[i].n;
    ps.s_mm = s[i];
    ps.t_s = t[i];
    ps.v_desired = raw[i].v;
    ps.v = profile->At(t[i] - t_in).v_mm_s;
    ps.ink = raw[i].ink;
    ps.limited = (x[i] < 0.98 * xfree[i] && tight_axis[i] >= 0) || repaired[i];
    ps.q = q[i];
  }
  // Bindings, grouped into stretches of one axis and kind.
  for (std::size_t i = 0; i < n; ++i) {
    if (!result.path[i].limited) continue;
    const bool jerk = jerk_axis[i] >= 0;
    const std::string kind = jerk ? "jerk" : tight_acc[i] ? "acc" : "vel";
    const int axis = jerk ? jerk_axis[i] : tight_axis[i];
    const double ratio = std::sqrt(x[i] / std::max(1e-12, xfree[i]));
    if (!rep.bindings.empty() && rep.bindings.back().axis == axis &&
        rep.bindings.back().kind == kind && t[i] - rep.bindings.back().t_end_s < 0.05) {
      rep.bindings.back().t_end_s = t[i];
      rep.bindings.back().speed_ratio = std::min(rep.bindings.back().speed_ratio, ratio);
      continue;
    }
    LimitBinding b;
    b.t_start_s = b.t_end_s = t[i];
    b.axis = axis;
    b.kind = kind;
    b.where = raw[i].curve >= 0
                  ? absl::StrFormat("%s at %.1f mm", in.curves[raw[i].curve].name, s[i])
                  : absl::StrFormat("transition at %.1f mm", s[i]);
    b.speed_ratio = ratio;
    rep.bindings.push_back(b);
  }

  // 6. Report, from the samples themselves.
  rep.cycle_time_s = static_cast<double>(traj.samples.size() - 1) * traj.cycle_s;
  rep.ink_speed_mm_s = v_ink;
  rep.path_samples = n;
  rep.vel_limits = cell.limits.vel;
  rep.acc_limits = cell.limits.acc;
  rep.jerk_limits = cell.limits.jerk;
  rep.jerk_window_s = window_s;
  rep.lower_bound_s = rep.inked_length_mm / v_ink;
  for (std::size_t i = 0; i + 1 < n; ++i) {
    if (raw[i + 1].ink && raw[i].ink) continue;  // inked length counted above
    rep.lower_bound_s += (s[i + 1] - s[i]) / std::max(1e-9, std::min(raw[i].v, raw[i + 1].v));
  }
  for (int j = 0; j < 7; ++j) {
    rep.max_vel_ratio = std::max(rep.max_vel_ratio, rep.max_vel[j] / cell.limits.vel[j]);
    rep.max_acc_ratio = std::max(rep.max_acc_ratio, rep.max_acc[j] / cell.limits.acc[j]);
    rep.max_jerk_ratio = std::max(rep.max_jerk_ratio, rep.max_jerk[j] / cell.limits.jerk[j]);
  }
  rep.table_travel_rad = 0;
  for (std::size_t i = 1; i < n; ++i) rep.table_travel_rad += std::abs(q7[i] - q7[i - 1]);
  return result;
}

}  // namespace inkcell::motion
