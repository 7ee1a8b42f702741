#include "common/spd_solve.h"

#include <cmath>

namespace inkcell {
namespace {

template <int N>
std::optional<Eigen::Matrix<double, N, 1>> Solve(const Eigen::Matrix<double, N, N>& A,
                                                 const Eigen::Matrix<double, N, 1>& b) {
  double L[N][N] = {};
  for (int j = 0; j < N; ++j) {
    double d = A(j, j);
    for (int k = 0; k < j; ++k) d -= L[j][k] * L[j][k];
    if (!(d > 1e-12 * std::abs(A(j, j)))) return std::nullopt;
    L[j][j] = std::sqrt(d);
    for (int i = j + 1; i < N; ++i) {
      double v = A(i, j);
      for (int k = 0; k < j; ++k) v -= L[i][k] * L[j][k];
      L[i][j] = v / L[j][j];
    }
  }
  double y[N];
  for (int i = 0; i < N; ++i) {
    double v = b[i];
    for (int k = 0; k < i; ++k) v -= L[i][k] * y[k];
    y[i] = v / L[i][i];
  }
  Eigen::Matrix<double, N, 1> x;
  for (int i = N - 1; i >= 0; --i) {
    double v = y[i];
    for (int k = i + 1; k < N; ++k) v -= L[k][i] * x[k];
    x[i] = v / L[i][i];
  }
  if (!x.allFinite()) return std::nullopt;
  return x;
}

}  // namespace

std::optional<Eigen::Vector3d> SolveSpd(const Eigen::Matrix3d& A, const Eigen::Vector3d& b) {
  return Solve<3>(A, b);
}
std::optional<Eigen::Vector4d> SolveSpd(const Eigen::Matrix4d& A, const Eigen::Vector4d& b) {
  return Solve<4>(A, b);
}
std::optional<Eigen::Matrix<double, 6, 1>> SolveSpd(const Eigen::Matrix<double, 6, 6>& A,
                                                    const Eigen::Matrix<double, 6, 1>& b) {
  return Solve<6>(A, b);
}

}  // namespace inkcell
