#include "common/kth_smallest.h"

#include <algorithm>
#include <utility>

namespace inkcell {

namespace {

template <typename T>
T Select(T* a, std::size_t n, std::size_t k) {
  std::size_t lo = 0, hi = n;  // the k-th lies in [lo, hi)
  while (hi - lo > 16) {
    // Median of three as the pivot, moved to the end.
    const std::size_t mid = lo + (hi - lo) / 2;
    T x = a[lo], y = a[mid], z = a[hi - 1];
    const T pivot = std::max(std::min(x, y), std::min(std::max(x, y), z));
    const std::size_t at = pivot == x ? lo : pivot == y ? mid : hi - 1;
    std::swap(a[at], a[hi - 1]);
    std::size_t j = lo;  // a[lo, j) < pivot ≤ a[j, i)
    for (std::size_t i = lo; i + 1 < hi; ++i) {
      const T v = a[i];
      const bool less = v < pivot;
      a[i] = a[j];
      a[j] = v;
      j += less ? 1 : 0;
    }
    std::swap(a[j], a[hi - 1]);  // the pivot between the two sides
    if (k == j) return a[j];
    if (k < j) {
      hi = j;
      continue;
    }
    // Right of the pivot: the values equal to it first, so that many equal values (a flat
    // patch, quantised heights) end the search instead of shrinking it one at a time.
    std::size_t e = j + 1;
    for (std::size_t i = j + 1; i < hi; ++i) {
      const T v = a[i];
      const bool equal = !(pivot < v);
      a[i] = a[e];
      a[e] = v;
      e += equal ? 1 : 0;
    }
    if (k < e) return pivot;
    lo = e;
  }
  for (std::size_t i = lo + 1; i < hi; ++i) {  // insertion sort of the rest
    const T v = a[i];
    std::size_t j = i;
    for (; j > lo && a[j - 1] > v; --j) a[j] = a[j - 1];
    a[j] = v;
  }
  return a[k];
}

}  // namespace

float KthSmallest(float* a, std::size_t n, std::size_t k) { return Select(a, n, k); }
double KthSmallest(double* a, std::size_t n, std::size_t k) { return Select(a, n, k); }

}  // namespace inkcell
