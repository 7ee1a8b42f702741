// Small symmetric positive definite solves by an unrolled Cholesky: the fast path of the normal
// equations in the per-cell and per-cross-section fits (a panel's 6×6, a profile's 4×4, a
// parabola's 3×3), where Eigen's pivoting LDLT cost more than the sums it solved. A matrix that is
// not numerically positive definite (a pivot below 1e-12 of its diagonal entry) gives nullopt, and
// the caller takes a pivoting solver, so a degenerate fit behaves as before.
//
//   Eigen::Matrix4d A = ...;  Eigen::Vector4d b = ...;
//   std::optional<Eigen::Vector4d> x = inkcell::SolveSpd(A, b);
//   if (!x) x = A.ldlt().solve(b);
//
// Reads the lower triangle of A only.
#pragma once

#include <optional>

#include "Eigen/Core"

namespace inkcell {

std::optional<Eigen::Vector3d> SolveSpd(const Eigen::Matrix3d& A, const Eigen::Vector3d& b);
std::optional<Eigen::Vector4d> SolveSpd(const Eigen::Matrix4d& A, const Eigen::Vector4d& b);
std::optional<Eigen::Matrix<double, 6, 1>> SolveSpd(const Eigen::Matrix<double, 6, 6>& A,
                                                    const Eigen::Matrix<double, 6, 1>& b);

}  // namespace inkcell
