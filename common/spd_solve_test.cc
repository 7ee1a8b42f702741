// SolveSpd against Eigen's pivoting LDLT on seeded symmetric positive definite matrices of each
// size (normal equations of random fits, some badly conditioned), and its refusals: a singular
// matrix, an indefinite one, NaN.
#include "common/spd_solve.h"

#include <random>

#include "Eigen/Dense"
#include "gtest/gtest.h"

namespace inkcell {
namespace {

template <int N>
void ExpectSameAsLdlt(std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0, 1);
  for (int trial = 0; trial < 200; ++trial) {
    // Normal equations XᵀX of 3N random rows, columns scaled over four decades.
    Eigen::Matrix<double, 3 * N, N> X;
    for (int r = 0; r < 3 * N; ++r) {
      for (int c = 0; c < N; ++c) X(r, c) = g(rng) * std::pow(10.0, c % 4);
    }
    const Eigen::Matrix<double, N, N> A = X.transpose() * X;
    Eigen::Matrix<double, N, 1> b;
    for (int i = 0; i < N; ++i) b[i] = g(rng);
    const std::optional<Eigen::Matrix<double, N, 1>> x = SolveSpd(A, b);
    ASSERT_TRUE(x.has_value()) << "size " << N << " trial " << trial;
    const Eigen::Matrix<double, N, 1> want = A.ldlt().solve(b);
    EXPECT_LE((*x - want).norm(), 1e-9 * (1 + want.norm())) << "size " << N << " trial " << trial;
    EXPECT_LE((A * *x - b).norm(), 1e-9 * (1 + b.norm()));
  }
}

TEST(SolveSpd, AgreesWithPivotingLdlt) {
  ExpectSameAsLdlt<3>(1);
  ExpectSameAsLdlt<4>(2);
  ExpectSameAsLdlt<6>(3);
}

TEST(SolveSpd, RefusesWhatIsNotPositiveDefinite) {
  Eigen::Matrix3d singular;
  singular << 1, 2, 3, 2, 4, 6, 3, 6, 10;  // rows 1 and 2 dependent
  EXPECT_FALSE(SolveSpd(singular, Eigen::Vector3d(1, 2, 3)).has_value());
  Eigen::Matrix4d indefinite = Eigen::Matrix4d::Identity();
  indefinite(2, 2) = -1;
  EXPECT_FALSE(SolveSpd(indefinite, Eigen::Vector4d(1, 1, 1, 1)).has_value());
  Eigen::Matrix<double, 6, 6> nan = Eigen::Matrix<double, 6, 6>::Identity();
  nan(4, 4) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(SolveSpd(nan, Eigen::Matrix<double, 6, 1>::Ones()).has_value());
  Eigen::Matrix3d zero = Eigen::Matrix3d::Zero();
  EXPECT_FALSE(SolveSpd(zero, Eigen::Vector3d(1, 0, 0)).has_value());
}

}  // namespace
}  // namespace inkcell
