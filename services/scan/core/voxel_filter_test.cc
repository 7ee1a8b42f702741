#include "services/scan/core/voxel_filter.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <random>
#include <tuple>

#include "gtest/gtest.h"

namespace inkcell::scan {
namespace {

TEST(VoxelFilter, OneCentroidPerVoxel) {
  std::vector<Eigen::Vector3f> pts = {
      {0.1f, 0.1f, 0.1f}, {0.5f, 0.5f, 0.5f}, {1.6f, 0.1f, 0.1f}, {-0.1f, 0.1f, 0.1f}};
  VoxelOptions o;  // 1.5 mm
  auto out = VoxelDownsample(pts, o);
  ASSERT_EQ(out.size(), 3u);
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.x() < b.x(); });
  EXPECT_NEAR(out[0].x(), -0.1f, 1e-6);  // negative side is its own voxel
  EXPECT_NEAR(out[1].x(), 0.3f, 1e-6);   // the first two points share voxel (0,0,0)
  EXPECT_NEAR(out[2].x(), 1.6f, 1e-6);
}

TEST(VoxelFilter, LargeCoordinatesKeepPrecision) {
  std::vector<Eigen::Vector3f> pts;
  for (int i = 0; i < 100; ++i) pts.push_back({1000.2f, -2000.7f, 500.1f});
  auto out = VoxelDownsample(pts, {});
  ASSERT_EQ(out.size(), 1u);
  EXPECT_FLOAT_EQ(out[0].x(), 1000.2f);
}

TEST(VoxelFilter, FarFlungPointsTakeTheHashedPathWithTheSameResult) {
  std::vector<Eigen::Vector3f> near = {{0.1f, 0.1f, 0.1f}, {0.5f, 0.5f, 0.5f}, {3.2f, 0.1f, 0.1f}};
  std::vector<Eigen::Vector3f> far = near;
  far.push_back({90000.f, 90000.f, 90000.f});  // box of 6e4^3 cells: hashed
  auto a = VoxelDownsample(near, {});
  auto b = VoxelDownsample(far, {});
  ASSERT_EQ(b.size(), a.size() + 1);
  for (const auto& p : a) {
    EXPECT_NE(std::find(b.begin(), b.end(), p), b.end());
  }
}

// The documented result, bit for bit: one centroid per occupied voxel, the voxels in (z, y, x)
// order of their cell in the cloud's box, each the mean of its points summed in double in the
// points' order. A seeded ball-sized cloud in random order, at leaves giving boxes of 2^16 to
// 2^23 cells (one to two digits of the cell index).
TEST(VoxelFilter, CentroidsAreThoseOfEveryVoxelsPointsInOrder) {
  std::mt19937 rng(5);
  std::normal_distribution<float> g(0, 1);
  std::vector<Eigen::Vector3f> pts;
  for (int i = 0; i < 60000; ++i) {
    Eigen::Vector3f u(g(rng), g(rng), g(rng));
    pts.push_back(Eigen::Vector3f(30, -40, 400) + 110 * u.normalized());
  }
  for (double leaf : {1.5, 4.0, 12.0}) {
    VoxelOptions o;
    o.leaf_mm = leaf;
    const double inv = 1.0 / leaf;
    Eigen::Vector3f lo = pts[0];
    for (const auto& p : pts) lo = lo.cwiseMin(p);
    const double fx = std::floor(lo.x() * inv), fy = std::floor(lo.y() * inv),
                 fz = std::floor(lo.z() * inv);
    struct Sum {
      double x = 0, y = 0, z = 0;
      int n = 0;
    };
    std::map<std::tuple<std::int64_t, std::int64_t, std::int64_t>, Sum> cells;  // (z, y, x)
    for (const auto& p : pts) {
      Sum& c = cells[{static_cast<std::int64_t>(p.z() * inv - fz),
                      static_cast<std::int64_t>(p.y() * inv - fy),
                      static_cast<std::int64_t>(p.x() * inv - fx)}];
      c.x += p.x(), c.y += p.y(), c.z += p.z(), ++c.n;
    }
    std::vector<Eigen::Vector3f> want;
    for (const auto& [cell, c] : cells) {
      want.emplace_back(static_cast<float>(c.x / c.n), static_cast<float>(c.y / c.n),
                        static_cast<float>(c.z / c.n));
    }
    EXPECT_EQ(VoxelDownsample(pts, o), want) << "leaf " << leaf;
  }
}

TEST(VoxelFilter, RejectsBadLeaf) {
  VoxelOptions o;
  o.leaf_mm = 0;
  EXPECT_EQ(o.Validate().code(), absl::StatusCode::kInvalidArgument);
  o.leaf_mm = std::nan("");
  EXPECT_EQ(o.Validate().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace inkcell::scan
