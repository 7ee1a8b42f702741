#include "services/scan/core/voxel_filter.h"

#include "gtest/gtest.h"

namespace inkcell::scan {
namespace {

TEST(VoxelFilter, OneCentroidPerVoxel) {
  std::vector<Eigen::Vector3f> pts = {{0.1f, 0.1f, 0.1f}, {0.5f, 0.5f, 0.5f}, {1.6f, 0.1f, 0.1f},
                                      {-0.1f, 0.1f, 0.1f}};
  VoxelOptions o;  // 1.5 mm
  auto out = VoxelDownsample(pts, o);
  ASSERT_EQ(out.size(), 3u);
  EXPECT_NEAR(out[0].x(), 0.3f, 1e-6);  // first two share voxel (0,0,0)
  EXPECT_NEAR(out[1].x(), 1.6f, 1e-6);
  EXPECT_NEAR(out[2].x(), -0.1f, 1e-6);  // negative side is its own voxel
}

TEST(VoxelFilter, LargeCoordinatesKeepPrecision) {
  std::vector<Eigen::Vector3f> pts;
  for (int i = 0; i < 100; ++i) pts.push_back({1000.2f, -2000.7f, 500.1f});
  auto out = VoxelDownsample(pts, {});
  ASSERT_EQ(out.size(), 1u);
  EXPECT_FLOAT_EQ(out[0].x(), 1000.2f);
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
