#include "services/planning/core/bspline.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "Eigen/Sparse"
#include "absl/strings/str_cat.h"

namespace inkcell::planning {
namespace {

constexpr int kDegree = 3;
constexpr int kOrder = kDegree + 1;  // basis functions per span
// Sub-intervals per knot span for arc-length tables and closest-point seeds.
constexpr int kSubSteps = 8;
// Relative weight of the always-present tiny bending term (smoothing length 0.01·h).
constexpr double kRegularization = 1e-8;
constexpr std::size_t kMaxSamples = 100'000'000;

// Derivatives 0…3 of the kOrder non-zero basis functions on knot span `span` at u
// (The NURBS Book, algorithm A2.3). ders[k][i] is the k-th derivative of basis function
// span − 3 + i.
void BasisDerivatives(const std::vector<double>& U, int span, double u, int n_ders,
                      double ders[kOrder][kOrder]) {
  constexpr int p = kDegree;
  double ndu[kOrder][kOrder];
  double left[kOrder], right[kOrder];
  ndu[0][0] = 1.0;
  for (int j = 1; j <= p; ++j) {
    left[j] = u - U[span + 1 - j];
    right[j] = U[span + j] - u;
    double saved = 0.0;
    for (int r = 0; r < j; ++r) {
      ndu[j][r] = right[r + 1] + left[j - r];
      const double temp = ndu[r][j - 1] / ndu[j][r];
      ndu[r][j] = saved + right[r + 1] * temp;
      saved = left[j - r] * temp;
    }
    ndu[j][j] = saved;
  }
  for (int j = 0; j <= p; ++j) ders[0][j] = ndu[j][p];
  for (int k = 1; k < kOrder; ++k) {
    for (int j = 0; j <= p; ++j) ders[k][j] = 0.0;
  }
  const int n = std::min(n_ders, p);
  double a[2][kOrder];
  for (int r = 0; r <= p; ++r) {
    int s1 = 0, s2 = 1;
    a[0][0] = 1.0;
    for (int k = 1; k <= n; ++k) {
      double d = 0.0;
      const int rk = r - k, pk = p - k;
      if (r >= k) {
        a[s2][0] = a[s1][0] / ndu[pk + 1][rk];
        d = a[s2][0] * ndu[rk][pk];
      }
      const int j1 = rk >= -1 ? 1 : -rk;
      const int j2 = (r - 1 <= pk) ? k - 1 : p - r;
      for (int j = j1; j <= j2; ++j) {
        a[s2][j] = (a[s1][j] - a[s1][j - 1]) / ndu[pk + 1][rk + j];
        d += a[s2][j] * ndu[rk + j][pk];
      }
      if (r <= pk) {
        a[s2][k] = -a[s1][k - 1] / ndu[pk + 1][r];
        d += a[s2][k] * ndu[r][pk];
      }
      ders[k][r] = d;
      std::swap(s1, s2);
    }
  }
  double factor = p;
  for (int k = 1; k <= n; ++k) {
    for (int j = 0; j <= p; ++j) ders[k][j] *= factor;
    factor *= (p - k);
  }
}

// 5-point Gauss–Legendre nodes and weights on [-1, 1].
constexpr double kGaussX[5] = {-0.9061798459386640, -0.5384693101056831, 0.0, 0.5384693101056831,
                               0.9061798459386640};
constexpr double kGaussW[5] = {0.2369268850561891, 0.4786286704993665, 0.5688888888888889,
                               0.4786286704993665, 0.2369268850561891};

std::string FormatPoint(const Eigen::Vector3d& p) {
  return absl::StrCat("(", p.x(), ", ", p.y(), ", ", p.z(), ")");
}

}  // namespace

absl::Status BSplineOptions::Validate() const {
  if (!std::isfinite(knot_spacing_mm) || knot_spacing_mm <= 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("BSplineOptions.knot_spacing_mm must be > 0, got ", knot_spacing_mm));
  }
  if (!std::isfinite(smoothing) || smoothing < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("BSplineOptions.smoothing must be finite and >= 0, got ", smoothing));
  }
  if (penalty_order < 2 || penalty_order > 4) {
    return absl::InvalidArgumentError(
        absl::StrCat("BSplineOptions.penalty_order must be 2, 3 or 4, got ", penalty_order));
  }
  if (min_segments < 1 || min_segments > 100000) {
    return absl::InvalidArgumentError(
        absl::StrCat("BSplineOptions.min_segments must be in [1, 100000], got ", min_segments));
  }
  return absl::OkStatus();
}

absl::StatusOr<CubicBSpline> CubicBSpline::Fit(const std::vector<Eigen::Vector3d>& input,
                                               bool closed, const BSplineOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  const char* kind = closed ? "closed" : "open";
  for (std::size_t i = 0; i < input.size(); ++i) {
    if (!input[i].allFinite()) {
      return absl::InvalidArgumentError(
          absl::StrCat("B-spline fit: point ", i, " is not finite: ", FormatPoint(input[i])));
    }
  }
  const std::size_t min_points = closed ? 5 : 4;
  if (input.size() < min_points) {
    return absl::InvalidArgumentError(absl::StrCat("B-spline fit: a ", kind,
                                                   " curve needs at least ", min_points,
                                                   " points, got ", input.size()));
  }
  double extent = 0;
  for (const Eigen::Vector3d& p : input) extent = std::max(extent, (p - input.front()).norm());
  if (extent <= 1e-9) {
    return absl::InvalidArgumentError(absl::StrCat(
        "B-spline fit: all ", input.size(), " points coincide at ", FormatPoint(input.front())));
  }
  std::size_t m = input.size();
  if (closed && (input.back() - input.front()).norm() <= 1e-9 * extent) {
    --m;  // the first point repeated at the end: drop the repeat
    if (m < min_points) {
      return absl::InvalidArgumentError(
          absl::StrCat("B-spline fit: a closed curve needs at least ", min_points,
                       " distinct points (the repeated first point does not count), got ", m));
    }
  }
  const std::vector<Eigen::Vector3d> points(input.begin(), input.begin() + m);

  // Chord-length parameterisation.
  std::vector<double> u(m, 0.0);
  for (std::size_t i = 1; i < m; ++i) u[i] = u[i - 1] + (points[i] - points[i - 1]).norm();
  const double length = closed ? u.back() + (points.front() - points.back()).norm() : u.back();

  // Number of segments.
  const double target = std::min(length / options.knot_spacing_mm, 1e9);
  const long long rounded = std::llround(target);
  const long long cap = closed ? static_cast<long long>(m) : static_cast<long long>(m) - 3;
  long long n_segments = std::max<long long>(options.min_segments, std::min(rounded, cap));
  if (closed) n_segments = std::max<long long>(n_segments, 4);
  n_segments = std::max<long long>(n_segments, 1);

  CubicBSpline curve;
  curve.closed_ = closed;
  curve.length_ = length;
  curve.segments_ = static_cast<int>(n_segments);
  const int n = curve.segments_;
  const double h = length / n;
  curve.knots_.resize(n + 2 * kDegree + 1);
  for (int j = 0; j < static_cast<int>(curve.knots_.size()); ++j) {
    if (closed) {
      curve.knots_[j] = (j - kDegree) * h;
    } else {
      const int k = std::clamp(j - kDegree, 0, n);
      curve.knots_[j] = k == n ? length : length * k / n;
    }
  }
  if (closed) curve.knots_[kDegree + n] = length;
  const int n_control = closed ? n : n + kDegree;

  // Normal equations (AᵀA/m + penalty) P = Aᵀp/m. Every term couples control points whose
  // (unwrapped) indices differ by at most 4, so the matrix is accumulated as a band.
  constexpr int kBand = 4;
  std::vector<std::array<double, 2 * kBand + 1>> band(n_control);
  for (auto& row : band) row.fill(0.0);
  const auto add = [&](int ja, int jb, double v) {
    band[curve.ControlIndex(ja)][jb - ja + kBand] += v;
  };
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(n_control, 3);
  const double data_weight = 1.0 / static_cast<double>(m);
  double ders[kOrder][kOrder];
  for (std::size_t i = 0; i < m; ++i) {
    const int span = curve.Span(u[i]);
    BasisDerivatives(curve.knots_, span, u[i], 0, ders);
    for (int a = 0; a < kOrder; ++a) {
      const int ja = span - kDegree + a;
      rhs.row(curve.ControlIndex(ja)) += data_weight * ders[0][a] * points[i].transpose();
      for (int b = 0; b < kOrder; ++b)
        add(ja, span - kDegree + b, data_weight * ders[0][a] * ders[0][b]);
    }
  }
  // Roughness penalty (ℓ^(2k) / L)·∫‖C^(k)‖² du with the smoothing length ℓ = 10·h·smoothing^¼,
  // plus a tiny bending term that keeps the system definite when the data do not pin down the
  // penalty's null space (e.g. repeated points).
  const double ell = 10.0 * h * std::pow(options.smoothing, 0.25);
  const int order = options.penalty_order;
  const double main_weight = std::pow(ell, 2 * order) / length;
  const double bending_weight =
      (order == 2 ? main_weight : 0.0) + kRegularization * std::pow(h, 4) / length;
  const double jerk_weight = order == 3 ? main_weight : 0.0;
  // ∫ over each span by 3-point Gauss–Legendre: exact, N'' is linear and N''' constant there.
  constexpr double kG3x[3] = {-0.7745966692414834, 0.0, 0.7745966692414834};
  constexpr double kG3w[3] = {0.5555555555555556, 0.8888888888888889, 0.5555555555555556};
  for (int k = 0; k < n; ++k) {
    const int span = kDegree + k;
    const double a0 = curve.knots_[span], a1 = curve.knots_[span + 1];
    const double half = 0.5 * (a1 - a0), mid = 0.5 * (a0 + a1);
    for (int g = 0; g < 3; ++g) {
      BasisDerivatives(curve.knots_, span, mid + half * kG3x[g], 3, ders);
      const double wq = half * kG3w[g];
      for (int a = 0; a < kOrder; ++a) {
        for (int b = 0; b < kOrder; ++b) {
          add(k + a, k + b,
              wq * (bending_weight * ders[2][a] * ders[2][b] +
                    jerk_weight * ders[3][a] * ders[3][b]));
        }
      }
    }
  }
  if (order == 4) {
    // C'''' of a cubic spline is a train of impulses at the knots: penalise the jumps J of C'''
    // across each interior knot (and across the seam of a closed curve), Σ‖J‖²/h ≈ ∫‖C''''‖².
    const double jump_weight = main_weight / h;
    for (int k = closed ? 0 : 1; k < n; ++k) {
      // Left span k − 1 (the last span for the seam), right span k; unwrapped control indices
      // jl + a and jr + a (at the seam the right ones are shifted by n to stay adjacent).
      const int left = kDegree + (k == 0 ? n - 1 : k - 1), right = kDegree + k;
      const int jl = left - kDegree, jr = k == 0 ? n : k;
      double dl[kOrder][kOrder], dr[kOrder][kOrder];
      BasisDerivatives(curve.knots_, left, curve.knots_[left + 1], 3, dl);
      BasisDerivatives(curve.knots_, right, curve.knots_[right], 3, dr);
      int index[2 * kOrder];
      double coef[2 * kOrder];
      for (int a = 0; a < kOrder; ++a) {
        index[a] = jl + a;
        coef[a] = -dl[3][a];
        index[kOrder + a] = jr + a;
        coef[kOrder + a] = dr[3][a];
      }
      for (int a = 0; a < 2 * kOrder; ++a) {
        for (int b = 0; b < 2 * kOrder; ++b)
          add(index[a], index[b], jump_weight * coef[a] * coef[b]);
      }
    }
  }
  std::vector<Eigen::Triplet<double>> triplets;
  triplets.reserve(static_cast<std::size_t>(n_control) * (2 * kBand + 1));
  for (int c = 0; c < n_control; ++c) {
    for (int d = -kBand; d <= kBand; ++d) {
      const double v = band[c][d + kBand];
      if (v == 0.0) continue;
      triplets.emplace_back(c, curve.ControlIndex(c + d), v);
    }
  }
  Eigen::SparseMatrix<double> normal(n_control, n_control);
  normal.setFromTriplets(triplets.begin(), triplets.end());
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(normal);
  if (solver.info() != Eigen::Success) {
    return absl::InternalError(absl::StrCat("B-spline fit: normal equations of the ", kind,
                                            " fit (", n_control,
                                            " control points) could not be factorised"));
  }
  const Eigen::MatrixXd solution = solver.solve(rhs);
  if (solver.info() != Eigen::Success || !solution.allFinite()) {
    return absl::InternalError(
        absl::StrCat("B-spline fit: solving the normal equations of the ", kind, " fit failed"));
  }
  curve.control_.resize(n_control);
  for (int c = 0; c < n_control; ++c) curve.control_[c] = solution.row(c).transpose();
  return curve;
}

double CubicBSpline::Normalize(double u) const {
  if (std::isnan(u)) return 0.0;
  if (!closed_) return std::clamp(u, 0.0, length_);
  if (!std::isfinite(u)) return 0.0;
  double w = std::fmod(u, length_);
  if (w < 0) w += length_;
  if (w >= length_) w = 0.0;
  return w;
}

int CubicBSpline::Span(double u) const {
  const int n = segments_;
  const double h = length_ / n;
  int s = kDegree + std::clamp(static_cast<int>(std::floor(u / h)), 0, n - 1);
  while (s > kDegree && u < knots_[s]) --s;
  while (s < kDegree + n - 1 && u >= knots_[s + 1]) ++s;
  return s;
}

Eigen::Vector3d CubicBSpline::Evaluate(double u) const { return Derivative(u, 0); }

Eigen::Vector3d CubicBSpline::Derivative(double u, int order) const {
  if (order > kDegree) return Eigen::Vector3d::Zero();
  order = std::max(order, 0);
  u = Normalize(u);
  const int span = Span(u);
  double ders[kOrder][kOrder];
  BasisDerivatives(knots_, span, u, order, ders);
  Eigen::Vector3d out = Eigen::Vector3d::Zero();
  for (int a = 0; a < kOrder; ++a) {
    out += ders[order][a] * control_[ControlIndex(span - kDegree + a)];
  }
  return out;
}

double CubicBSpline::SpeedIntegral(double a, double b) const {
  const double half = 0.5 * (b - a), mid = 0.5 * (a + b);
  double sum = 0;
  for (int g = 0; g < 5; ++g) sum += kGaussW[g] * Derivative(mid + half * kGaussX[g], 1).norm();
  return sum * half;
}

void CubicBSpline::ArcLengthTable(std::vector<double>* u, std::vector<double>* s) const {
  const int steps = segments_ * kSubSteps;
  u->resize(steps + 1);
  s->resize(steps + 1);
  (*u)[0] = 0.0;
  (*s)[0] = 0.0;
  for (int k = 1; k <= steps; ++k) {
    const int span = kDegree + (k - 1) / kSubSteps;
    const double a0 = knots_[span], a1 = knots_[span + 1];
    const int sub = (k - 1) % kSubSteps + 1;
    (*u)[k] = sub == kSubSteps ? a1 : a0 + (a1 - a0) * sub / kSubSteps;
    (*s)[k] = (*s)[k - 1] + SpeedIntegral((*u)[k - 1], (*u)[k]);
  }
}

double CubicBSpline::ArcLength() const {
  std::vector<double> u, s;
  ArcLengthTable(&u, &s);
  return s.back();
}

std::vector<CurveSample> CubicBSpline::Resample(double max_spacing_mm) const {
  std::vector<CurveSample> out;
  if (!std::isfinite(max_spacing_mm) || max_spacing_mm <= 0) return out;
  std::vector<double> ut, st;
  ArcLengthTable(&ut, &st);
  const double total = st.back();
  // A hair fewer millimetres per interval than allowed, so rounding never exceeds the maximum.
  const double intervals_real = total / (max_spacing_mm * (1.0 - 1e-9));
  if (!(intervals_real < static_cast<double>(kMaxSamples))) return out;
  std::size_t intervals =
      std::max<std::size_t>(1, static_cast<std::size_t>(std::ceil(intervals_real)));
  if (closed_) intervals = std::max<std::size_t>(intervals, 3);
  const std::size_t count = closed_ ? intervals : intervals + 1;
  out.reserve(count);
  for (std::size_t j = 0; j < count; ++j) {
    double u;
    if (j == 0) {
      u = 0.0;
    } else if (!closed_ && j == intervals) {
      u = length_;
    } else {
      const double target = total * static_cast<double>(j) / static_cast<double>(intervals);
      std::size_t a = std::upper_bound(st.begin(), st.end(), target) - st.begin();
      a = std::clamp<std::size_t>(a, 1, st.size() - 1) - 1;
      const double lo = ut[a], hi = ut[a + 1];
      const double ds = st[a + 1] - st[a];
      u = ds > 0 ? lo + (hi - lo) * (target - st[a]) / ds : lo;
      for (int iter = 0; iter < 8; ++iter) {
        const double f = st[a] + SpeedIntegral(lo, u) - target;
        const double speed = Derivative(u, 1).norm();
        if (speed < 1e-12) break;
        const double next = std::clamp(u - f / speed, lo, hi);
        const bool done = std::abs(next - u) < 1e-12 * (1.0 + length_);
        u = next;
        if (done) break;
      }
    }
    CurveSample sample;
    sample.u = u;
    sample.point = Evaluate(u);
    Eigen::Vector3d d = Derivative(u, 1);
    if (d.norm() < 1e-12) {
      const double eps = 1e-6 * length_;
      d = Evaluate(closed_ ? u + eps : std::min(u + eps, length_)) -
          Evaluate(closed_ ? u - eps : std::max(u - eps, 0.0));
    }
    sample.tangent = d.norm() > 0 ? Eigen::Vector3d(d.normalized()) : Eigen::Vector3d::UnitX();
    out.push_back(sample);
  }
  return out;
}

std::vector<Eigen::Vector3d> CubicBSpline::SeedPoints() const {
  const int steps = segments_ * kSubSteps;
  const int count = closed_ ? steps : steps + 1;
  std::vector<Eigen::Vector3d> seeds(count);
  for (int k = 0; k < count; ++k) seeds[k] = Evaluate(k == steps ? length_ : length_ * k / steps);
  return seeds;
}

double CubicBSpline::ClosestParameter(const Eigen::Vector3d& q) const {
  return Closest(q, SeedPoints());
}

double CubicBSpline::Closest(const Eigen::Vector3d& q,
                             const std::vector<Eigen::Vector3d>& seeds) const {
  const int steps = segments_ * kSubSteps;
  const double step = length_ / steps;
  int best = 0;
  double best_d2 = std::numeric_limits<double>::infinity();
  for (int k = 0; k < static_cast<int>(seeds.size()); ++k) {
    const double d2 = (seeds[k] - q).squaredNorm();
    if (d2 < best_d2) {
      best_d2 = d2;
      best = k;
    }
  }
  const double best_u = best == steps ? length_ : length_ * best / steps;
  // Golden-section refinement over the neighbouring sub-intervals.
  double lo = best_u - step, hi = best_u + step;
  if (!closed_) {
    lo = std::max(lo, 0.0);
    hi = std::min(hi, length_);
  }
  const auto dist2 = [&](double u) { return (Evaluate(u) - q).squaredNorm(); };
  constexpr double kInvPhi = 0.6180339887498949;
  double x1 = hi - kInvPhi * (hi - lo), x2 = lo + kInvPhi * (hi - lo);
  double f1 = dist2(x1), f2 = dist2(x2);
  for (int iter = 0; iter < 80 && hi - lo > 1e-10 * (1.0 + length_); ++iter) {
    if (f1 <= f2) {
      hi = x2;
      x2 = x1;
      f2 = f1;
      x1 = hi - kInvPhi * (hi - lo);
      f1 = dist2(x1);
    } else {
      lo = x1;
      x1 = x2;
      f1 = f2;
      x2 = lo + kInvPhi * (hi - lo);
      f2 = dist2(x2);
    }
  }
  double u = 0.5 * (lo + hi);
  if (best_d2 < dist2(u)) u = best_u;
  return Normalize(u);
}

double CubicBSpline::MaxDeviation(const std::vector<Eigen::Vector3d>& points) const {
  if (points.empty()) return 0;
  const std::vector<Eigen::Vector3d> seeds = SeedPoints();
  double worst = 0;
  for (const Eigen::Vector3d& p : points) {
    worst = std::max(worst, (Evaluate(Closest(p, seeds)) - p).norm());
  }
  return worst;
}

double CubicBSpline::RmsDeviation(const std::vector<Eigen::Vector3d>& points) const {
  if (points.empty()) return 0;
  const std::vector<Eigen::Vector3d> seeds = SeedPoints();
  double sum = 0;
  for (const Eigen::Vector3d& p : points) sum += (Evaluate(Closest(p, seeds)) - p).squaredNorm();
  return std::sqrt(sum / static_cast<double>(points.size()));
}

}  // namespace inkcell::planning
