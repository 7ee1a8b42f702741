// SpatialGrid against a brute-force search on seeded clouds, through both of its ways to sort the
// points by cell: a ball's surface at a cell about the query radius (few cells in the box: the
// counting sort and an indexed box) and at a finer cell, and points scattered far apart (the
// general sort and hashed cells), with radii from a fraction of a cell to several cells. Every
// point within the radius is found once with its squared distance, none beyond it, and in the
// documented order (cells x major, then y, then z; the points of one cell by index), which the
// planner's sums rely on to be the same whichever layout the grid took.
#include "common/spatial_grid.h"

#include <algorithm>
#include <random>
#include <tuple>
#include <vector>

#include "gtest/gtest.h"

namespace inkcell {
namespace {

std::vector<Eigen::Vector3f> BallSurface(int n, float radius, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> g(0, 1);
  std::vector<Eigen::Vector3f> pts;
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3f p(g(rng), g(rng), g(rng));
    pts.push_back(p.normalized() * radius);
  }
  return pts;
}

std::vector<Eigen::Vector3f> Scattered(int n, float extent, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-extent, extent);
  std::vector<Eigen::Vector3f> pts;
  for (int i = 0; i < n; ++i) pts.emplace_back(u(rng), u(rng), u(rng));
  // Clusters, so that queries find neighbours at all.
  for (int i = 0; i < n; ++i) pts.push_back(pts[i] + Eigen::Vector3f(0.3f, -0.2f, 0.1f));
  return pts;
}

// floor(v / cell) as the grid computes it.
int CellOf(float v, float cell) {
  const float f = v * (1.0f / cell);
  const int t = static_cast<int>(f);
  return t - (static_cast<float>(t) > f ? 1 : 0);
}

void ExpectSameAsBruteForce(const std::vector<Eigen::Vector3f>& pts, float cell,
                            const std::vector<Eigen::Vector3f>& queries, float radius) {
  const SpatialGrid grid(pts, cell);
  EXPECT_EQ(grid.cell_size(), cell);
  int found_any = 0;
  for (const Eigen::Vector3f& q : queries) {
    std::vector<std::tuple<int, int, int, std::uint32_t>> expected, got;
    std::vector<float> got_d2;
    for (std::uint32_t i = 0; i < pts.size(); ++i) {
      if ((pts[i] - q).squaredNorm() <= radius * radius) {
        expected.emplace_back(CellOf(pts[i].x(), cell), CellOf(pts[i].y(), cell),
                              CellOf(pts[i].z(), cell), i);
      }
    }
    std::sort(expected.begin(), expected.end());  // the documented order
    grid.ForEachWithin(q, radius, [&](std::uint32_t i, float d2) {
      got.emplace_back(CellOf(pts[i].x(), cell), CellOf(pts[i].y(), cell), CellOf(pts[i].z(), cell),
                       i);
      got_d2.push_back(d2);
    });
    ASSERT_EQ(got, expected);
    for (std::size_t k = 0; k < got.size(); ++k) {
      const Eigen::Vector3f d = pts[std::get<3>(got[k])] - q;
      EXPECT_EQ(got_d2[k], d.x() * d.x() + d.y() * d.y() + d.z() * d.z());
    }
    found_any += !got.empty();
    EXPECT_EQ(grid.AnyWithin(q, radius), !expected.empty());
  }
  // The test looked at something (most queries sit on a point).
  EXPECT_GT(found_any, static_cast<int>(queries.size()) / 4);
}

TEST(SpatialGridTest, ABallSurfaceFindsWhatBruteForceFindsInOrder) {
  const std::vector<Eigen::Vector3f> pts = BallSurface(60000, 120, 1);
  std::vector<Eigen::Vector3f> queries(pts.begin(), pts.begin() + 200);
  // And as many off the points, 1 mm above the surface.
  for (const Eigen::Vector3f& p : BallSurface(200, 121, 2)) queries.push_back(p);
  // 5 mm cells: 110 k cells in the box for 60 k points, counting sort; 2 mm: 1.7 M, sort.
  ExpectSameAsBruteForce(pts, 5.0f, queries, 5.0f);
  ExpectSameAsBruteForce(pts, 2.0f, queries, 1.5f);
  // A radius of several cells (the query visits the cells its box touches) and one far below
  // the cell, in either layout.
  ExpectSameAsBruteForce(pts, 4.5f, queries, 9.0f);
  ExpectSameAsBruteForce(pts, 2.0f, queries, 5.0f);
  ExpectSameAsBruteForce(pts, 8.0f, queries, 0.7f);
  // Queries outside the cells' box, beyond it by less and more than a cell.
  ExpectSameAsBruteForce(
      pts, 5.0f,
      {Eigen::Vector3f(122, 0, 0), Eigen::Vector3f(0, -124, 0), Eigen::Vector3f(0, 0, 500),
       Eigen::Vector3f(-119.5f, 0, 0), pts[0], pts[1]},
      5.0f);
}

TEST(SpatialGridTest, ScatteredPointsFindWhatBruteForceFindsInOrder) {
  // 2000 points over a 20 km box at 1 mm cells: far more cells than points.
  const std::vector<Eigen::Vector3f> pts = Scattered(1000, 1e4f, 3);
  std::vector<Eigen::Vector3f> queries(pts.begin(), pts.begin() + 300);
  ExpectSameAsBruteForce(pts, 1.0f, queries, 1.0f);
  ExpectSameAsBruteForce(pts, 0.25f, queries, 0.8f);
}

TEST(SpatialGridTest, NoPointsAndOnePoint) {
  const SpatialGrid empty({}, 1.0f);
  int calls = 0;
  empty.ForEachWithin(Eigen::Vector3f(0, 0, 0), 1.0f, [&](std::uint32_t, float) { ++calls; });
  EXPECT_EQ(calls, 0);
  const SpatialGrid one({Eigen::Vector3f(-0.5f, 0.5f, 2.0f)}, 1.0f);
  one.ForEachWithin(Eigen::Vector3f(-0.5f, 0.5f, 2.0f), 1.0f, [&](std::uint32_t i, float d2) {
    EXPECT_EQ(i, 0u);
    EXPECT_EQ(d2, 0.0f);
    ++calls;
  });
  one.ForEachWithin(Eigen::Vector3f(1.0f, 0.5f, 2.0f), 1.0f,
                    [&](std::uint32_t, float) { ++calls; });
  EXPECT_EQ(calls, 1);
  EXPECT_FALSE(empty.AnyWithin(Eigen::Vector3f(0, 0, 0), 5.0f));
  EXPECT_TRUE(one.AnyWithin(Eigen::Vector3f(-0.5f, 0.5f, 2.5f), 0.5f));  // exactly at the radius
  EXPECT_FALSE(one.AnyWithin(Eigen::Vector3f(-0.5f, 0.5f, 2.5f), 0.49f));
}

}  // namespace
}  // namespace inkcell
