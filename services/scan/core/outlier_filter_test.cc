#include "services/scan/core/outlier_filter.h"

#include "common/random.h"
#include "gtest/gtest.h"

namespace inkcell::scan {
namespace {

TEST(OutlierFilter, RemovesIsolatedAndOffSurfacePoints) {
  // A 1 mm grid on a plane plus an isolated point and points 2 mm above the plane.
  std::vector<Eigen::Vector3f> pts;
  for (int x = 0; x < 60; ++x) {
    for (int y = 0; y < 60; ++y) pts.push_back({float(x), float(y), 0.f});
  }
  const std::size_t plane = pts.size();
  pts.push_back({30.f, 30.f, 50.f});    // isolated
  pts.push_back({30.5f, 30.5f, 3.0f});  // hovering above the plane
  OutlierOptions o;
  OutlierResult r = RemoveOutliers(pts, o);
  EXPECT_EQ(r.removed_sparse, 1u);
  bool hover_kept = false;
  for (const auto& p : r.kept) hover_kept |= p.z() > 1.0f;
  EXPECT_FALSE(hover_kept);
  EXPECT_GT(r.kept.size(), plane / 2);
  EXPECT_GT(r.mean_distance_mm, 0.0);
  // What the statistic removed is handed back, the hovering point among it; the sparse one not.
  ASSERT_EQ(r.statistic_outliers.size(), r.removed_statistic);
  EXPECT_EQ(r.kept.size() + r.removed_statistic + r.removed_sparse, pts.size());
  bool hover_returned = false, isolated_returned = false;
  for (const auto& p : r.statistic_outliers) {
    hover_returned |= p.z() > 1.0f && p.z() < 10.0f;
    isolated_returned |= p.z() > 10.0f;
  }
  EXPECT_TRUE(hover_returned);
  EXPECT_FALSE(isolated_returned);
}

TEST(OutlierFilter, EmptyInput) {
  OutlierResult r = RemoveOutliers({}, {});
  EXPECT_TRUE(r.kept.empty());
}

TEST(OutlierFilter, RejectsBadOptions) {
  OutlierOptions o;
  o.radius_mm = -1;
  EXPECT_EQ(o.Validate().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace inkcell::scan
