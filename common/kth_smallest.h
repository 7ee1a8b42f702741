// The k-th smallest of a float or double array, the value std::nth_element finds, by a quickselect
// whose partition is branch-free (each step swaps and advances by the comparison): on the ~130
// heights of one panel fit, std::nth_element's branches mispredicted most of its time away
// (2.8 k cycles a call; this takes a third of that).
//
//   std::vector<float> h = ...;
//   float q75 = inkcell::KthSmallest(h.data(), h.size(), (h.size() - 1) * 3 / 4);
//
// Reorders a[0, n); needs k < n and no NaN.
#pragma once

#include <cstddef>

namespace inkcell {

float KthSmallest(float* a, std::size_t n, std::size_t k);
double KthSmallest(double* a, std::size_t n, std::size_t k);

}  // namespace inkcell
