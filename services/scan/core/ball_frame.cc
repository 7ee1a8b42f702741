#include "services/scan/core/ball_frame.h"

#include <cmath>
#include <limits>
#include <numbers>

#include "Eigen/Eigenvalues"
#include "Eigen/Geometry"
#include "absl/strings/str_cat.h"
#include "common/random.h"

namespace inkcell::scan {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

Eigen::Vector3d SignFixed(Eigen::Vector3d v) {
  int k = 0;
  v.cwiseAbs().maxCoeff(&k);
  return v[k] < 0 ? Eigen::Vector3d(-v) : v;
}

// Great-circle plane through the origin best supported by the unit directions `u`, excluding
// those already used (`used`), with half-band `tau` (radians, on the unit sphere). When
// `avoid` is non-zero, candidate normals closer than `min_angle` to ±avoid's plane are refused.
bool FitRing(const std::vector<Eigen::Vector3d>& u, const std::vector<char>& used, double tau,
             const Eigen::Vector3d& avoid, double min_sin, int iterations, Rng& rng,
             Eigen::Vector3d* normal) {
  const std::size_t n = u.size();
  if (n < 10) return false;
  std::size_t best = 0;
  Eigen::Vector3d best_n = Eigen::Vector3d::Zero();
  for (int it = 0; it < iterations; ++it) {
    const std::size_t a = rng.Index(n), b = rng.Index(n);
    if (used[a] || used[b]) continue;
    Eigen::Vector3d c = u[a].cross(u[b]);
    const double s = c.norm();
    if (s < 0.3) continue;  // too close (or antipodal) to define a plane
    c /= s;
    if (avoid.squaredNorm() > 0 && c.cross(avoid).norm() < min_sin) continue;
    std::size_t count = 0;
    for (std::size_t i = 0; i < n; ++i) {
      if (!used[i] && std::abs(u[i].dot(c)) < tau) ++count;
    }
    if (count > best) {
      best = count;
      best_n = c;
    }
  }
  if (best < 10) return false;
  // Least-squares plane through the origin on the band, shrinking the band as the fit improves.
  Eigen::Vector3d nrm = best_n;
  for (int round = 0; round < 4; ++round) {
    Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
    std::size_t m = 0;
    for (std::size_t i = 0; i < n; ++i) {
      if (!used[i] && std::abs(u[i].dot(nrm)) < tau) {
        S.noalias() += u[i] * u[i].transpose();
        ++m;
      }
    }
    if (m < 10) break;
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(S);
    nrm = es.eigenvectors().col(0).normalized();
  }
  *normal = nrm;
  return true;
}

// Scores a frame: for the ring planes (normals Z and Y of the frame) the RMS distance in mm of
// the groove points within the band. A frame whose planes hold few groove points is invalid.
void Score(const std::vector<Eigen::Vector3d>& u, double radius, double tau,
           std::size_t expected_min, FrameCandidate* f) {
  const Eigen::Vector3d normals[2] = {f->R_S_B.col(2), f->R_S_B.col(1)};
  double ss = 0;
  std::size_t m = 0;
  for (int k = 0; k < 2; ++k) {
    std::size_t c = 0;
    for (const Eigen::Vector3d& d : u) {
      const double e = d.dot(normals[k]);
      if (std::abs(e) < tau) {
        ss += e * e;
        ++c;
      }
    }
    f->ring_points[k] = c;
    m += c;
  }
  f->valid = f->ring_points[0] >= expected_min && f->ring_points[1] >= expected_min;
  f->residual_mm = f->valid ? radius * std::sqrt(ss / static_cast<double>(m)) : kInf;
}

}  // namespace

const char* FrameMethodName(FrameMethod m) { return m == FrameMethod::kPca ? "pca" : "rings"; }

absl::Status BallFrameOptions::Validate() const {
  if (!(groove_width_mm > 0) || !std::isfinite(groove_width_mm)) {
    return absl::InvalidArgumentError(
        absl::StrCat("frame groove_width_mm must be > 0, got ", groove_width_mm));
  }
  if (ransac_iterations < 1) {
    return absl::InvalidArgumentError("frame ransac_iterations must be ≥ 1");
  }
  if (!(min_ring_angle_deg >= 0 && min_ring_angle_deg <= 90)) {
    return absl::InvalidArgumentError("frame min_ring_angle_deg must be in [0, 90]");
  }
  return absl::OkStatus();
}

absl::StatusOr<BallFrameResult> EstimateBallFrame(const std::vector<Eigen::Vector3f>& centred,
                                                  const std::vector<Eigen::Vector3f>& groove,
                                                  double radius_mm,
                                                  const BallFrameOptions& options) {
  BallFrameResult result;
  std::vector<Eigen::Vector3d> u;
  u.reserve(groove.size());
  for (const Eigen::Vector3f& p : groove) {
    const double n = p.norm();
    if (n > 1e-6) u.push_back(p.cast<double>() / n);
  }
  const double tau = 0.5 * options.groove_width_mm / radius_mm;
  // A ring visible over at least a sixth of its length.
  const std::size_t expected_min = std::max<std::size_t>(10, u.size() / 40);

  // The seed paper's PCA frame.
  if (centred.size() >= 3) {
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const auto& p : centred) mean += p.cast<double>();
    mean /= static_cast<double>(centred.size());
    Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
    for (const auto& p : centred) {
      const Eigen::Vector3d d = p.cast<double>() - mean;
      C.noalias() += d * d.transpose();
    }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(C);
    const Eigen::Vector3d X = SignFixed(es.eigenvectors().col(2));
    Eigen::Vector3d Y = SignFixed(es.eigenvectors().col(1));
    Y = (Y - Y.dot(X) * X).normalized();
    result.pca.method = FrameMethod::kPca;
    result.pca.R_S_B.col(0) = X;
    result.pca.R_S_B.col(1) = Y;
    result.pca.R_S_B.col(2) = X.cross(Y);
    Score(u, radius_mm, tau, expected_min, &result.pca);
  } else {
    result.pca.residual_mm = kInf;
  }

  // Rings.
  Rng rng(options.seed);
  std::vector<char> used(u.size(), 0);
  Eigen::Vector3d n1, n2;
  result.rings.method = FrameMethod::kRings;
  result.rings.residual_mm = kInf;
  if (FitRing(u, used, tau, Eigen::Vector3d::Zero(), 0, options.ransac_iterations, rng, &n1)) {
    for (std::size_t i = 0; i < u.size(); ++i) used[i] = std::abs(u[i].dot(n1)) < tau;
    const double min_sin = std::sin(options.min_ring_angle_deg * std::numbers::pi / 180.0);
    if (FitRing(u, used, tau, n1, min_sin, options.ransac_iterations, rng, &n2)) {
      n1 = SignFixed(n1);
      n2 = SignFixed(n2);
      const Eigen::Vector3d X = SignFixed(n1.cross(n2).normalized());
      const Eigen::Vector3d Z = (n1 - n1.dot(X) * X).normalized();
      result.rings.R_S_B.col(0) = X;
      result.rings.R_S_B.col(1) = Z.cross(X);
      result.rings.R_S_B.col(2) = Z;
      result.ring_angle_deg =
          std::acos(std::min(1.0, std::abs(n1.dot(n2)))) * 180.0 / std::numbers::pi;
      Score(u, radius_mm, tau, expected_min, &result.rings);
    }
  }
  if (!result.pca.valid && !result.rings.valid) {
    return absl::FailedPreconditionError(
        absl::StrCat("no ball frame: neither PCA nor the ring fit explains the groove network (",
                     groove.size(), " groove points)"));
  }
  result.chosen = result.rings.residual_mm <= result.pca.residual_mm ? result.rings : result.pca;
  return result;
}

}  // namespace inkcell::scan
