#include "services/planning/core/cross_section.h"

#include <algorithm>
#include <optional>

#include "Eigen/Dense"
#include "common/spd_solve.h"

namespace inkcell::planning {

CrossSection::CrossSection(std::vector<std::pair<double, double>> samples) {
  std::sort(samples.begin(), samples.end());
  const std::size_t n = samples.size();
  d_.resize(n);
  prefix_.assign((n + 1) * kTerms, 0.0);
  for (std::size_t i = 0; i < n; ++i) {
    const double d = samples[i].first, r = samples[i].second;
    d_[i] = d;
    const double* p = &prefix_[i * kTerms];
    double* q = &prefix_[(i + 1) * kTerms];
    double dj = 1;
    for (int j = 0; j <= 6; ++j, dj *= d) {
      q[j] = p[j] + dj;
      if (j <= 3) q[7 + j] = p[7 + j] + dj * r;
    }
    q[11] = p[11] + r * r;
  }
}

// Branch-free binary searches (the comparisons on a cross-section's offsets are coin tosses to
// the branch predictor): the same indices as std::lower_bound and std::upper_bound.
std::size_t CrossSection::Lower(double v) const {  // first d ≥ v
  if (d_.empty()) return 0;
  std::size_t base = 0, n = d_.size();
  while (n > 1) {
    const std::size_t half = n / 2;
    base = d_[base + half] < v ? base + half : base;
    n -= half;
  }
  return base + (d_[base] < v ? 1 : 0);
}

std::size_t CrossSection::Upper(double v) const {  // first d > v
  if (d_.empty()) return 0;
  std::size_t base = 0, n = d_.size();
  while (n > 1) {
    const std::size_t half = n / 2;
    base = !(v < d_[base + half]) ? base + half : base;
    n -= half;
  }
  return base + (!(v < d_[base]) ? 1 : 0);
}

CrossSection::Sums CrossSection::About(double c, double h) const {
  Sums s;
  const std::size_t lo = Lower(c - h), mid = Lower(c), hi = Upper(c + h);
  s.m = hi - lo;
  s.left = Lower(c - 0.4 * h) - lo;
  s.right = hi - Upper(c + 0.4 * h);
  // Below c a = c − d (side σ = −1), from c on a = d − c (σ = +1):
  // Σa^k = σ^k Σ_j C(k, j) (−c)^(k−j) Σd^j.
  AddSide(lo, mid, -1.0, c, &s);
  AddSide(mid, hi, 1.0, c, &s);
  s.rr = Term(hi, 11) - Term(lo, 11);
  return s;
}

void CrossSection::AddSide(std::size_t i0, std::size_t i1, double sigma, double c, Sums* s) const {
  if (i0 >= i1) return;
  double S[7], T[4];
  for (int j = 0; j <= 6; ++j) S[j] = Term(i1, j) - Term(i0, j);
  for (int j = 0; j <= 3; ++j) T[j] = Term(i1, 7 + j) - Term(i0, 7 + j);
  static constexpr double kBinom[7][7] = {{1},
                                          {1, 1},
                                          {1, 2, 1},
                                          {1, 3, 3, 1},
                                          {1, 4, 6, 4, 1},
                                          {1, 5, 10, 10, 5, 1},
                                          {1, 6, 15, 20, 15, 6, 1}};
  double mc[7];  // (−c)^j
  mc[0] = 1;
  for (int j = 1; j <= 6; ++j) mc[j] = mc[j - 1] * -c;
  double sk = 1;  // σ^k
  for (int k = 0; k <= 6; ++k, sk *= sigma) {
    double v = 0, w = 0;
    for (int j = 0; j <= k; ++j) {
      v += kBinom[k][j] * mc[k - j] * S[j];
      if (k <= 3) w += kBinom[k][j] * mc[k - j] * T[j];
    }
    s->a[k] += sk * v;
    if (k <= 3) s->ar[k] += sk * w;
  }
}

EvenProfileFit FitEvenProfile(const CrossSection::Sums& s) {
  EvenProfileFit fit;
  if (s.m == 0) return fit;
  Eigen::Matrix4d A;
  A << static_cast<double>(s.m), s.a[1], s.a[2], s.a[3],  //
      s.a[1], s.a[2], s.a[3], s.a[4],                     //
      s.a[2], s.a[3], s.a[4], s.a[5],                     //
      s.a[3], s.a[4], s.a[5], s.a[6];
  const Eigen::Vector4d b(s.ar[0], s.ar[1], s.ar[2], s.ar[3]);
  const std::optional<Eigen::Vector4d> fast = SolveSpd(A, b);
  const Eigen::Vector4d k = fast ? *fast : Eigen::Vector4d(A.ldlt().solve(b));
  fit.k0 = k[0];
  fit.residual = s.rr - k.dot(b);
  return fit;
}

}  // namespace inkcell::planning
