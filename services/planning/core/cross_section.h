// A groove's cross-section as (lateral offset d, radius r) samples, sorted by d, with prefix sums
// that give the normal equations of the even profile r = k0 + k1·a + k2·a² + k3·a³, a = |d − c|,
// over any window c − h ≤ d ≤ c + h in O(log n) (a few differences and the binomial expansion of
// (±(d − c))^k) instead of a pass over the samples. The centre searches evaluate that fit at
// tens of trial centres a cross-section.
//
//   inkcell::planning::CrossSection section(samples);          // (d, r), mm
//   auto fit = inkcell::planning::FitEvenProfile(section.About(c, 2.7));
//   double floor = fit.k0, rss = fit.residual;
//
// Offsets and radii in mm; subtract a reference radius from r first (the fit's k0 absorbs it)
// so the sums of r² keep their precision. A window's sums are differences of sums over all
// samples: exact to a rounding error of the whole cross-section's Σ(|d| + |c|)^k (an absolute
// 1e-9 on a 0.5 mm window's Σa⁶ of 0.02 in an 8 mm section; negligible at the 2.7 mm windows the
// searches use).
#pragma once

#include <cstddef>
#include <limits>
#include <utility>
#include <vector>

namespace inkcell::planning {

class CrossSection {
 public:
  /// The sums over one window, a = |d − c|.
  struct Sums {
    std::size_t m = 0;      ///< samples in the window
    std::size_t left = 0;   ///< of them with d < c − 0.4·h
    std::size_t right = 0;  ///< with d > c + 0.4·h
    double a[7] = {};       ///< Σa^k, k = 0..6
    double ar[4] = {};      ///< Σa^k·r, k = 0..3
    double rr = 0;          ///< Σr²
  };

  explicit CrossSection(std::vector<std::pair<double, double>> samples);  // (d, r)

  /// The samples with c − h ≤ d ≤ c + h (h = +inf: all of them).
  Sums About(double c, double h = std::numeric_limits<double>::infinity()) const;
  std::size_t size() const { return d_.size(); }

 private:
  static constexpr int kTerms = 12;  // Σd^0..6, Σr·d^0..3, Σr²
  double Term(std::size_t i, int j) const { return prefix_[i * kTerms + j]; }
  std::size_t Lower(double v) const;
  std::size_t Upper(double v) const;
  void AddSide(std::size_t i0, std::size_t i1, double sigma, double c, Sums* s) const;

  std::vector<double> d_;
  std::vector<double> prefix_;  // (n + 1) rows of kTerms
};

struct EvenProfileFit {
  double k0 = std::numeric_limits<double>::quiet_NaN();       ///< the profile at a = 0 (the floor)
  double residual = std::numeric_limits<double>::infinity();  ///< Σr² − kᵀb, sum of squares
};

/// The least-squares even cubic over the samples summed in `s` (Cholesky, or pivoting LDLT where
/// the normal equations are not numerically positive definite).
EvenProfileFit FitEvenProfile(const CrossSection::Sums& s);

}  // namespace inkcell::planning
