// EuclideanClusters against a brute-force flood fill (every pair's distance): the same labels,
// in the same order, on seeded clouds of curves, blobs and strays at several tolerances, near the
// origin and kilometres out.
#include "common/euclidean_clusters.h"

#include <cmath>
#include <random>

#include "gtest/gtest.h"

namespace inkcell {
namespace {

std::vector<int> BruteForce(const std::vector<Eigen::Vector3f>& pts, float tol,
                            std::vector<std::size_t>* sizes) {
  const float r2 = tol * tol;
  std::vector<int> raw(pts.size(), -1);
  std::vector<std::size_t> raw_sizes;
  for (std::size_t s = 0; s < pts.size(); ++s) {
    if (raw[s] >= 0) continue;
    const int id = static_cast<int>(raw_sizes.size());
    std::vector<std::size_t> stack = {s};
    raw[s] = id;
    std::size_t size = 0;
    while (!stack.empty()) {
      const std::size_t i = stack.back();
      stack.pop_back();
      ++size;
      for (std::size_t j = 0; j < pts.size(); ++j) {
        if (raw[j] < 0 && (pts[j] - pts[i]).squaredNorm() <= r2) {
          raw[j] = id;
          stack.push_back(j);
        }
      }
    }
    raw_sizes.push_back(size);
  }
  std::vector<int> order(raw_sizes.size());
  for (std::size_t k = 0; k < order.size(); ++k) order[k] = static_cast<int>(k);
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return raw_sizes[a] > raw_sizes[b]; });
  std::vector<int> rank(order.size());
  for (std::size_t k = 0; k < order.size(); ++k) rank[order[k]] = static_cast<int>(k);
  for (int& l : raw) l = rank[l];
  sizes->clear();
  for (int o : order) sizes->push_back(raw_sizes[o]);
  return raw;
}

// Points along a few arcs (spacing about the tolerance, so some gaps split them), a dense
// blob, and strays.
std::vector<Eigen::Vector3f> Cloud(std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0, 1);
  std::normal_distribution<float> jitter(0, 0.4f);
  std::vector<Eigen::Vector3f> pts;
  for (int arc = 0; arc < 4; ++arc) {
    const float r = 40 + 10 * arc, phase = u(rng) * 6.28f;
    for (int k = 0; k < 300; ++k) {
      const float a = phase + k * (0.8f + 1.6f * u(rng)) / r;
      pts.emplace_back(r * std::cos(a) + jitter(rng), r * std::sin(a) + jitter(rng),
                       5 * arc + jitter(rng));
    }
  }
  for (int k = 0; k < 400; ++k) pts.emplace_back(jitter(rng), jitter(rng), 30 + jitter(rng));
  for (int k = 0; k < 100; ++k)
    pts.emplace_back(200 * u(rng) - 100, 200 * u(rng) - 100, 60 * u(rng));
  std::shuffle(pts.begin(), pts.end(), rng);
  return pts;
}

TEST(EuclideanClusters, SameLabelsAsEveryPairsFloodFill) {
  for (std::uint32_t seed : {1u, 2u, 3u}) {
    const std::vector<Eigen::Vector3f> pts = Cloud(seed);
    for (double tol : {0.5, 1.5, 3.0, 12.0}) {
      std::vector<std::size_t> sizes, want_sizes;
      const std::vector<int> got = EuclideanClusters(pts, tol, &sizes);
      const std::vector<int> want = BruteForce(pts, static_cast<float>(tol), &want_sizes);
      EXPECT_EQ(got, want) << "seed " << seed << " tolerance " << tol;
      EXPECT_EQ(sizes, want_sizes) << "seed " << seed << " tolerance " << tol;
      EXPECT_GT(want_sizes.size(), 1u);  // the cloud does split at every tolerance
    }
  }
  // Far out (cells beyond the ±2^20 a packed cell key holds: the other sort, the same sweep).
  for (std::uint32_t seed : {4u, 5u}) {
    std::vector<Eigen::Vector3f> pts = Cloud(seed);
    for (std::size_t i = 0; i < pts.size(); i += 3) pts[i] += Eigen::Vector3f(4e6f, -3e6f, 0);
    std::vector<std::size_t> sizes, want_sizes;
    const std::vector<int> got = EuclideanClusters(pts, 0.5, &sizes);
    EXPECT_EQ(got, BruteForce(pts, 0.5f, &want_sizes)) << "seed " << seed;
    EXPECT_EQ(sizes, want_sizes) << "seed " << seed;
  }
  std::vector<std::size_t> sizes = {7};
  EXPECT_TRUE(EuclideanClusters({}, 1.0, &sizes).empty());
  EXPECT_TRUE(sizes.empty());
}

// Two points exactly the tolerance apart are one cluster (distance ≤ tolerance), a hair more
// two; also across the grid's cell boundaries, in every direction.
TEST(EuclideanClusters, ThePairAtTheToleranceIsJoined) {
  const float tol = 3.0f;
  for (const Eigen::Vector3f& dir : {Eigen::Vector3f(1, 0, 0), Eigen::Vector3f(0, 0, -1),
                                     Eigen::Vector3f(1, 1, 1).normalized()}) {
    for (float offset : {0.0f, 0.77f, -5.3f}) {
      const Eigen::Vector3f a(offset, 2 * offset, -offset);
      std::vector<std::size_t> sizes;
      EuclideanClusters({a, a + 2.0f * dir}, tol, &sizes);
      EXPECT_EQ(sizes.size(), 1u);
      EuclideanClusters({a, a + 3.01f * dir}, tol, &sizes);
      EXPECT_EQ(sizes.size(), 2u);
    }
  }
}

}  // namespace
}  // namespace inkcell
