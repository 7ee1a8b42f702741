// LocalSurface on a seeded ball with a groove ring: the relief is the groove's depth on its floor
// and about zero on the panels, NaN far from every point; and the same through either index of
// the fits (the box of cells, or hashed when a far cluster makes the box huge).
#include "services/scan/core/local_surface.h"

#include <cmath>
#include <random>

#include "gtest/gtest.h"

namespace inkcell::scan {
namespace {

constexpr double kR = 110.0;

// A ball's visible side (centred) with a 6 mm wide ring groove 1 mm deep about z = 0.
std::vector<Eigen::Vector3f> Ball(std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> g(0, 1), noise(0, 0.02f);
  std::vector<Eigen::Vector3f> pts;
  while (pts.size() < 60000) {
    Eigen::Vector3f u(g(rng), g(rng), g(rng));
    u.normalize();
    if (u.x() < -0.2f) continue;
    const float depth = std::abs(u.z()) * kR < 3.0 ? 1.0f : 0.0f;
    pts.push_back(u * static_cast<float>(kR - depth + noise(rng)));
  }
  return pts;
}

TEST(LocalSurface, ReliefIsTheGroovesDepthAndZeroOnThePanels) {
  const std::vector<Eigen::Vector3f> pts = Ball(1);
  const LocalSurface surface(pts, kR, {});
  EXPECT_GT(surface.cells(), 1000u);
  const Eigen::Vector3f floor(static_cast<float>(kR - 1.0), 0, 0);  // on the groove's floor
  EXPECT_NEAR(surface.Relief(floor), 1.0, 0.1);
  const Eigen::Vector3f panel =
      (Eigen::Vector3f(1, 0.3f, 0.5f).normalized() * static_cast<float>(kR)).eval();
  EXPECT_NEAR(surface.Relief(panel), 0.0, 0.1);
  EXPECT_TRUE(std::isnan(surface.Relief(Eigen::Vector3f(-kR, 0, 0))));  // the unseen side
  EXPECT_TRUE(std::isnan(surface.Relief(Eigen::Vector3f(0, 0, 900))));
}

TEST(LocalSurface, HashedFitsGiveTheSameRelief) {
  const std::vector<Eigen::Vector3f> pts = Ball(2);
  std::vector<Eigen::Vector3f> far = pts;
  std::mt19937 rng(3);
  std::normal_distribution<float> g(0, 1.0f);
  for (int i = 0; i < 200; ++i) far.emplace_back(2000 + g(rng), 2000 + g(rng), 2000 + g(rng));
  const LocalSurface a(pts, kR, {}), b(far, kR, {});
  EXPECT_GT(b.cells(), a.cells());  // the far cluster has fits of its own
  std::mt19937 q_rng(4);
  std::uniform_real_distribution<float> u(-1, 1);
  int finite = 0;
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Vector3f dir(std::abs(u(q_rng)), u(q_rng), u(q_rng));
    const Eigen::Vector3f q = dir.normalized() * static_cast<float>(kR - 0.5 * (1 + u(q_rng)));
    const double ra = a.Relief(q), rb = b.Relief(q);
    if (std::isnan(ra)) {
      EXPECT_TRUE(std::isnan(rb));
      continue;
    }
    ++finite;
    EXPECT_EQ(ra, rb);
  }
  EXPECT_GT(finite, 1500);
}

}  // namespace
}  // namespace inkcell::scan
