// Eigen::Isometry3d ⇄ v1::Transform (proto/inkcell/v1/common.proto: 16 numbers, row-major, mm):
// the ball poses the services hand each other (the motion service's ball at the photos, the
// inspection request's).
//
//   TransformToProto(T_W_B, resp->mutable_t_w_b_photos());
//   absl::StatusOr<Eigen::Isometry3d> T = TransformFromProto(req.t_w_b(), "t_w_b");
#pragma once

#include <cmath>

#include "Eigen/Geometry"
#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/string_view.h"
#include "common/rotation.h"
#include "inkcell/v1/common.pb.h"

namespace inkcell::rpc {

inline void TransformToProto(const Eigen::Isometry3d& T, v1::Transform* out) {
  out->clear_m();
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) out->add_m(T.matrix()(r, c));
  }
}

/// INVALID_ARGUMENT naming `field` unless it holds 16 finite numbers, the last row 0 0 0 1 and
/// a rotation orthonormal to 1e-6 with determinant +1.
inline absl::StatusOr<Eigen::Isometry3d> TransformFromProto(const v1::Transform& p,
                                                            absl::string_view field) {
  if (p.m_size() != 16) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, ": ", p.m_size(), " numbers, a transform has 16 (row-major)"));
  }
  Eigen::Matrix4d M;
  for (int i = 0; i < 16; ++i) {
    if (!std::isfinite(p.m(i))) {
      return absl::InvalidArgumentError(absl::StrCat(field, ": m[", i, "] is not finite"));
    }
    M(i / 4, i % 4) = p.m(i);
  }
  if ((M.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).norm() > 1e-9 ||
      !IsProperRotation(M.topLeftCorner<3, 3>())) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, ": not a rigid transform (rotation orthonormal, last row 0 0 0 1)"));
  }
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.matrix() = M;
  return T;
}

}  // namespace inkcell::rpc
