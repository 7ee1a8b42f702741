// Whether a 3 × 3 matrix is a rotation, to the one tolerance every reader of transforms uses
// (cell files, JSON transforms, transforms in gRPC messages, camera models).
//
//   if (!IsProperRotation(T.linear())) return absl::InvalidArgumentError("not a rotation");
#pragma once

#include "Eigen/Core"
#include "Eigen/LU"

namespace inkcell {

/// R·Rᵀ within 1e-6 of the identity (Frobenius norm) and det R > 0: a rotation, no reflection.
inline bool IsProperRotation(const Eigen::Matrix3d& R) {
  return R.allFinite() && (R * R.transpose() - Eigen::Matrix3d::Identity()).norm() <= 1e-6 &&
         R.determinant() > 0;
}

}  // namespace inkcell
