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

// A ring cut by two 4 mm gaps (points an outlier test removed) leaves a 5.7 mm piece below the
// size floor (1 % of the rest): alone it is dropped with its stretch of groove; the removed points
// as link points join it to the ring again, and are not returned.
TEST(GrooveExtractor, LinkPointsKeepAPieceCutOffByGaps) {
  const double R = 110.0;
  std::vector<Eigen::Vector3f> kept, removed;
  for (int i = 0; i < 3600; ++i) {
    const double t = 2 * std::numbers::pi * i / 3600.0;
    const Eigen::Vector3f p =
        ((R - 1.0) * Eigen::Vector3d(std::cos(t), std::sin(t), 0)).cast<float>();
    const bool in_gap = (i >= 1000 && i < 1021) || (i >= 1051 && i < 1072);
    (in_gap ? removed : kept).push_back(p);
  }
  removed.push_back({0, 0, float(R)});  // on the surface: links nothing
  for (int i = 0; i < 50; ++i) {        // deep, far from the ring: a cluster of link points only
    removed.push_back({0.1f * i, 0, float(-(R - 1.0))});
  }
  const GrooveResult alone = ExtractGrooves(kept, R, {});
  EXPECT_EQ(alone.points.size(), 3600u - 42u - 30u);
  EXPECT_EQ(alone.clusters_found, 2u);
  EXPECT_EQ(alone.clusters_kept, 1u);

  const GrooveResult linked = ExtractGrooves(kept, R, {}, nullptr, &removed);
  EXPECT_EQ(linked.candidates, kept.size());
  EXPECT_EQ(linked.link_candidates, 42u + 50u);
  EXPECT_EQ(linked.points, kept);  // every candidate, in order, and no link point
  EXPECT_EQ(linked.clusters_found, 1u);
  EXPECT_EQ(linked.clusters_kept, 1u);
  EXPECT_EQ(linked.largest_cluster, kept.size());
}

}  // namespace
}  // namespace inkcell::scan
