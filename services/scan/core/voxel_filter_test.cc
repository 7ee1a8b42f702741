#include "services/scan/core/voxel_filter.h"

#include <algorithm>
#include <cmath>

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

TEST(VoxelFilter, RejectsBadLeaf) {
  VoxelOptions o;
  o.leaf_mm = 0;
  EXPECT_EQ(o.Validate().code(), absl::StatusCode::kInvalidArgument);
  o.leaf_mm = std::nan("");
  EXPECT_EQ(o.Validate().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace inkcell::scan
