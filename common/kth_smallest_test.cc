// KthSmallest against std::nth_element on seeded arrays: every k of small arrays, sizes about the
// partition cut-off, heavy duplicates, sorted and reversed input.
#include "common/kth_smallest.h"

#include <algorithm>
#include <random>
#include <vector>

#include "gtest/gtest.h"

namespace inkcell {
namespace {

void ExpectAsNthElement(const std::vector<float>& v) {
  for (std::size_t k = 0; k < v.size(); ++k) {
    std::vector<float> a = v, b = v;
    std::nth_element(b.begin(), b.begin() + static_cast<std::ptrdiff_t>(k), b.end());
    ASSERT_EQ(KthSmallest(a.data(), a.size(), k), b[k]) << "n " << v.size() << " k " << k;
    std::sort(a.begin(), a.end());
    std::vector<float> sorted = v;
    std::sort(sorted.begin(), sorted.end());
    ASSERT_EQ(a, sorted);  // a permutation of the input
    std::vector<double> d(v.begin(), v.end()), e = d;
    std::nth_element(e.begin(), e.begin() + static_cast<std::ptrdiff_t>(k), e.end());
    ASSERT_EQ(KthSmallest(d.data(), d.size(), k), e[k]);
  }
}

TEST(KthSmallest, AgreesWithNthElement) {
  std::mt19937 rng(11);
  std::normal_distribution<float> g(0, 1);
  std::uniform_int_distribution<int> few(0, 3);
  for (std::size_t n : {1u, 2u, 15u, 16u, 17u, 33u, 130u, 257u}) {
    std::vector<float> v(n), dup(n), up(n);
    for (std::size_t i = 0; i < n; ++i) {
      v[i] = g(rng);
      dup[i] = static_cast<float>(few(rng));  // many equal values
      up[i] = static_cast<float>(i);
    }
    ExpectAsNthElement(v);
    ExpectAsNthElement(dup);
    ExpectAsNthElement(up);
    std::reverse(up.begin(), up.end());
    ExpectAsNthElement(up);
  }
  // All equal, large: ends at once (a search shrinking by one value a round would take n²).
  std::vector<float> flat(200000, 1.5f);
  EXPECT_EQ(KthSmallest(flat.data(), flat.size(), 150000), 1.5f);
}

}  // namespace
}  // namespace inkcell
