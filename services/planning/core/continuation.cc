#include "services/planning/core/continuation.h"

#include <cmath>

#include "Eigen/Dense"

namespace inkcell::planning {
namespace {

// y = c0 + c1·x + c2·x² by least squares (c2 = 0 with fewer than 3 points).
Eigen::Vector3d FitQuadratic(const std::vector<Eigen::Vector2d>& pts) {
  const int k = pts.size() >= 3 ? 3 : 2;
  Eigen::MatrixXd A(pts.size(), k);
  Eigen::VectorXd y(pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i) {
    A(i, 0) = 1;
    A(i, 1) = pts[i].x();
    if (k == 3) A(i, 2) = pts[i].x() * pts[i].x();
    y(i) = pts[i].y();
  }
  const Eigen::VectorXd c = A.colPivHouseholderQr().solve(y);
  return {c(0), c(1), k == 3 ? c(2) : 0.0};
}

double Eval(const Eigen::Vector3d& c, double x) { return c[0] + c[1] * x + c[2] * x * x; }

}  // namespace

GnomonicChart GnomonicChart::Between(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  GnomonicChart ch;
  ch.m = (a.normalized() + b.normalized()).normalized();
  Eigen::Vector3d d = b - a;
  d -= d.dot(ch.m) * ch.m;
  ch.ex = d.norm() > 1e-12 ? d.normalized() : ch.m.unitOrthogonal();
  ch.ey = ch.m.cross(ch.ex);
  return ch;
}

Eigen::Vector2d GnomonicChart::To(const Eigen::Vector3d& p) const {
  const Eigen::Vector3d q = p / p.dot(m);
  return {q.dot(ex), q.dot(ey)};
}

Eigen::Vector3d GnomonicChart::Direction(const Eigen::Vector2d& c) const {
  return (m + c.x() * ex + c.y() * ey).normalized();
}

EndFit FitEnds(const std::vector<Eigen::Vector3d>& end_a,
               const std::vector<Eigen::Vector3d>& end_b) {
  EndFit f;
  if (end_a.size() < 2 || end_b.size() < 2) return f;
  f.chart = GnomonicChart::Between(end_a[0], end_b[0]);
  std::vector<Eigen::Vector2d> pa, pb;
  for (const auto& p : end_a) {
    if (p.dot(f.chart.m) <= 0) return f;
    pa.push_back(f.chart.To(p));
  }
  for (const auto& p : end_b) {
    if (p.dot(f.chart.m) <= 0) return f;
    pb.push_back(f.chart.To(p));
  }
  f.a = FitQuadratic(pa);
  f.b = FitQuadratic(pb);
  f.xa = pa[0].x();
  f.xb = pb[0].x();
  if (!f.a.allFinite() || !f.b.allFinite() || !(f.xb > f.xa)) return f;
  // Disagreement over the gap and a little beyond each end (where each fit has data).
  const double r = 0.5 * (end_a[0].norm() + end_b[0].norm());
  const double lo = f.xa - 0.25 * (f.xb - f.xa), hi = f.xb + 0.25 * (f.xb - f.xa);
  double ss = 0;
  constexpr int kSamples = 16;
  for (int i = 0; i <= kSamples; ++i) {
    const double x = lo + (hi - lo) * i / kSamples;
    const double d = r * (Eval(f.a, x) - Eval(f.b, x));
    ss += d * d;
  }
  f.mismatch_mm = std::sqrt(ss / (kSamples + 1));
  f.ok = std::isfinite(f.mismatch_mm);
  return f;
}

}  // namespace inkcell::planning
