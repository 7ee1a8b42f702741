// Least-squares plane through a set of points (principal axes of their covariance).
//
//   inkcell::PlaneFit f = inkcell::FitPlane(points);   // f.normal (unit), f.rms_mm
#pragma once

#include <algorithm>
#include <cmath>
#include <vector>

#include "Eigen/Core"
#include "Eigen/Eigenvalues"

namespace inkcell {

struct PlaneFit {
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  ///< unit; sign arbitrary
  double rms_mm = 0;                                  ///< RMS distance of the points to the plane
};

/// `points` in any frame (mm); at least 3 for a meaningful plane.
inline PlaneFit FitPlane(const std::vector<Eigen::Vector3d>& points) {
  PlaneFit f;
  if (points.empty()) return f;
  for (const auto& p : points) f.centroid += p;
  f.centroid /= static_cast<double>(points.size());
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  for (const auto& p : points) C.noalias() += (p - f.centroid) * (p - f.centroid).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(C);
  f.normal = es.eigenvectors().col(0);
  f.rms_mm = std::sqrt(std::max(0.0, es.eigenvalues()[0]) / static_cast<double>(points.size()));
  return f;
}

}  // namespace inkcell
