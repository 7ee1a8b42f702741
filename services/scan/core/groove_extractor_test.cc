#include "services/scan/core/groove_extractor.h"

#include <cmath>
#include <numbers>

#include "common/euclidean_clusters.h"
#include "gtest/gtest.h"

namespace inkcell::scan {
namespace {

TEST(EuclideanClusters, LabelsBySize) {
  std::vector<Eigen::Vector3f> pts;
  for (int i = 0; i < 5; ++i) pts.push_back({float(i), 0, 0});   // 5 in a line
  for (int i = 0; i < 8; ++i) pts.push_back({100.f + i, 0, 0});  // 8 in a line
  pts.push_back({50, 50, 50});                                   // alone
  std::vector<std::size_t> sizes;
  auto label = EuclideanClusters(pts, 1.5, &sizes);
  ASSERT_EQ(sizes.size(), 3u);
  EXPECT_EQ(sizes[0], 8u);
  EXPECT_EQ(sizes[1], 5u);
  EXPECT_EQ(label[0], 1);
  EXPECT_EQ(label[5], 0);
  EXPECT_EQ(label[13], 2);
}

TEST(GrooveExtractor, KeepsTheRingAndDropsIsolatedDeepPoints) {
  const double R = 110.0;
  std::vector<Eigen::Vector3f> pts;
  for (int i = 0; i < 3600; ++i) {  // a groove ring 1 mm deep in the XY plane
    const double t = 2 * std::numbers::pi * i / 3600.0;
    pts.push_back(((R - 1.0) * Eigen::Vector3d(std::cos(t), std::sin(t), 0)).cast<float>());
  }
  pts.push_back({0, 0, float(R - 1.0)});  // a lone deep point (noise)
  pts.push_back({0, 0, float(-R)});       // on the surface: not a candidate
  GrooveResult g = ExtractGrooves(pts, R, {});
  EXPECT_EQ(g.candidates, 3601u);
  EXPECT_EQ(g.points.size(), 3600u);
  EXPECT_EQ(g.clusters_kept, 1u);
}

}  // namespace
}  // namespace inkcell::scan
