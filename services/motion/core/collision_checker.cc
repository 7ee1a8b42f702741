#include "services/motion/core/collision_checker.h"

#include <algorithm>
#include <cmath>

namespace inkcell::motion {

ClearanceResult CheckClearance(const CollisionChecker& checker, std::size_t n,
                               absl::FunctionRef<const AxisState&(std::size_t)> sample,
                               double clearance_mm, bool stop_at_first) {
  ClearanceResult r;
  r.samples = n;
  const std::vector<BodyPair>& pairs = checker.pairs();
  const std::vector<std::string>& names = checker.body_names();
  for (const BodyPair& p : pairs) r.pairs.push_back({p, names[p.a], names[p.b]});
  if (n == 0 || pairs.empty()) return r;

  // Cumulative motion bound of every body from sample 0: moved[b][k] ≥ how far any point of body
  // b can have travelled by sample k.
  const std::size_t nb = names.size();
  std::vector<std::vector<double>> moved(nb, std::vector<double>(n, 0.0));
  for (std::size_t b = 0; b < nb; ++b) {
    const AxisState& lever = checker.Levers(static_cast<int>(b));
    std::vector<double>& m = moved[b];
    AxisState last = sample(0);
    for (std::size_t k = 1; k < n; ++k) {
      const AxisState& q = sample(k);
      double step = 0;
      for (int j = 0; j < kAxes; ++j) step += lever[j] * std::abs(q[j] - last[j]);
      m[k] = m[k - 1] + step;
      last = q;
    }
  }
  // The pair's bound between samples k and k2.
  auto bound = [&](const BodyPair& p, std::size_t k, std::size_t k2) {
    return (moved[p.a][k2] - moved[p.a][k]) + (moved[p.b][k2] - moved[p.b][k]);
  };

  std::vector<std::size_t> next(pairs.size(), 0);  // the next sample each pair is computed at
  std::vector<std::size_t> due;
  std::vector<double> dist;
  for (std::size_t k = 0; k < n; ++k) {
    due.clear();
    for (std::size_t p = 0; p < pairs.size(); ++p) {
      if (next[p] == k) due.push_back(p);
    }
    if (due.empty()) continue;
    dist.assign(due.size(), 0.0);
    checker.Distances(sample(k), due, dist);
    r.queries += due.size();
    for (std::size_t i = 0; i < due.size(); ++i) {
      const std::size_t p = due[i];
      const double d = dist[i];
      PairClearance& pc = r.pairs[p];
      if (d < pc.min_mm) {
        pc.min_mm = d;
        pc.sample = k;
      }
      pc.lower_bound_mm = std::min(pc.lower_bound_mm, d);
      const double margin = d - clearance_mm;
      if (margin < 0) {
        if (!r.first) r.first = ClearanceViolation{k, p, d};
        next[p] = k + 1;
        continue;
      }
      // Computed again once the bound has used up most of the margin: all of a small one, 3/4
      // of a larger one (so min_mm is also an estimate of the true minimum: within
      // max(0.5 mm, 3/4 of its margin); lower_bound_mm is the proven one).
      const double allow = std::min(margin, std::max(0.5, 0.75 * margin));
      // First k2 > k with bound(k, k2) ≥ allow (the bound is non-decreasing in k2).
      std::size_t lo = k + 1, hi = n;
      while (lo < hi) {
        const std::size_t mid = lo + (hi - lo) / 2;
        if (bound(pairs[p], k, mid) >= allow) {
          hi = mid;
        } else {
          lo = mid + 1;
        }
      }
      next[p] = lo;
      // Samples k+1 .. lo−1 are proven at d − bound(k, lo − 1) ≥ d − allow ≥ clearance.
      if (lo > k + 1) {
        pc.lower_bound_mm = std::min(pc.lower_bound_mm, d - bound(pairs[p], k, lo - 1));
      }
    }
    if (stop_at_first && r.first) break;
  }
  for (std::size_t p = 0; p < r.pairs.size(); ++p) {
    if (!r.closest || r.pairs[p].min_mm < r.pairs[*r.closest].min_mm) r.closest = p;
  }
  return r;
}

}  // namespace inkcell::motion
