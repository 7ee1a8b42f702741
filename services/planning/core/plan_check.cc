#include "services/planning/core/plan_check.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <optional>

#include "Eigen/Eigenvalues"
#include "absl/container/flat_hash_map.h"
#include "absl/container/flat_hash_set.h"
#include "common/euclidean_clusters.h"
#include "common/grid_key.h"
#include "common/spatial_grid.h"
#include "services/planning/core/floor_profile.h"

namespace inkcell::planning {
namespace {

// One point per cell (the first), so floor density does not depend on the scan's density.
std::vector<Eigen::Vector3f> Thin(const std::vector<Eigen::Vector3f>& pts, double cell) {
  const double inv = 1.0 / cell;
  absl::flat_hash_set<std::uint64_t> seen;
  seen.reserve(pts.size() / 4);
  std::vector<Eigen::Vector3f> out;
  for (const Eigen::Vector3f& p : pts) {
    if (seen.insert(CellKey(p, inv)).second) out.push_back(p);
  }
  return out;
}

// The floor: indices of the thinned groove points within `band` of the deepest point within `r`
// of them.
std::vector<std::size_t> Floor(const std::vector<Eigen::Vector3f>& thin, double r, double band) {
  // Deepest and highest radius per cell of r/2, then over each cell's 27 neighbours (a
  // neighbourhood of r/2–r): one pass over the points, a few over the cells.
  const double inv = 2.0 / r;
  absl::flat_hash_map<std::uint64_t, std::pair<float, float>> cell;
  for (const Eigen::Vector3f& q : thin) {
    auto [it, fresh] = cell.try_emplace(CellKey(q, inv), q.norm(), q.norm());
    if (!fresh) {
      it->second.first = std::min(it->second.first, q.norm());
      it->second.second = std::max(it->second.second, q.norm());
    }
  }
  absl::flat_hash_map<std::uint64_t, std::pair<float, float>> around;
  around.reserve(cell.size());
  std::vector<std::size_t> floor;
  for (std::size_t i = 0; i < thin.size(); ++i) {
    const Eigen::Vector3f& q = thin[i];
    const std::uint64_t key = CellKey(q, inv);
    auto it = around.find(key);
    if (it == around.end()) {
      std::pair<float, float> mm(q.norm(), q.norm());
      for (int dx = -1; dx <= 1; ++dx) {
        for (int dy = -1; dy <= 1; ++dy) {
          for (int dz = -1; dz <= 1; ++dz) {
            auto c = cell.find(CellKey(q, inv, dx, dy, dz));
            if (c == cell.end()) continue;
            mm.first = std::min(mm.first, c->second.first);
            mm.second = std::max(mm.second, c->second.second);
          }
        }
      }
      it = around.emplace(key, mm).first;
    }
    const float deepest = it->second.first, highest = it->second.second;
    // A shallow groove's floor band is a share of its depth, not a fixed height.
    const double b = std::clamp(0.35 * (highest - deepest), 0.1, band);
    if (q.norm() - deepest <= b) floor.push_back(i);
  }
  return floor;
}

// An uncovered cluster as a stretch: its extreme points along its principal direction.
UncoveredStretch Stretch(const std::vector<Eigen::Vector3f>& pts, double cell) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : pts) mean += p.cast<double>();
  mean /= static_cast<double>(pts.size());
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  for (const auto& p : pts) {
    const Eigen::Vector3d d = p.cast<double>() - mean;
    C += d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(C);
  const Eigen::Vector3d axis = es.eigenvectors().col(2);
  double lo = 1e300, hi = -1e300;
  std::size_t ilo = 0, ihi = 0;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const double s = (pts[i].cast<double>() - mean).dot(axis);
    if (s < lo) lo = s, ilo = i;
    if (s > hi) hi = s, ihi = i;
  }
  UncoveredStretch u;
  u.start = pts[ilo].cast<double>();
  u.end = pts[ihi].cast<double>();
  // The point nearest the middle, so the centre lies on the groove even for a curved stretch.
  double best = 1e300;
  for (const auto& p : pts) {
    const double d = std::abs((p.cast<double>() - mean).dot(axis) - 0.5 * (lo + hi));
    if (d < best) best = d, u.centre = p.cast<double>();
  }
  u.length_mm = (hi - lo) + cell;
  u.kind = "groove";
  return u;
}

}  // namespace

PlanCoverage MeasureCoverage(const std::vector<Eigen::Vector3f>& groove_B,
                             const std::vector<InkCurve>& curves, const CoverageOptions& o,
                             const SpatialGrid* floor_grid,
                             const std::vector<Junction>& junctions) {
  PlanCoverage cov;
  const double w = o.groove_width_mm;
  const float reach = static_cast<float>(o.tolerance_mm + 0.25 * w);
  const std::vector<Eigen::Vector3f> thin = Thin(groove_B, o.cell_mm);
  const std::vector<std::size_t> floor_index = Floor(thin, 0.6 * w, o.floor_band_mm);
  std::vector<Eigen::Vector3f> floor;
  floor.reserve(floor_index.size());
  for (std::size_t i : floor_index) floor.push_back(thin[i]);

  std::vector<Eigen::Vector3f> path;
  std::vector<std::size_t> path_curve;  // the curve of every path point
  std::vector<Eigen::Vector3d> path_tangent;
  for (std::size_t k = 0; k < curves.size(); ++k) {
    for (std::size_t i = 0; i < curves[k].points.size(); ++i) {
      path.push_back(curves[k].points[i].cast<float>());
      path_curve.push_back(k);
      path_tangent.push_back(i < curves[k].tangents.size() ? curves[k].tangents[i]
                                                           : Eigen::Vector3d::Zero());
    }
  }
  if (!path.empty() && !floor.empty()) {
    const SpatialGrid floor_grid(floor, reach);
    for (const InkCurve& c : curves) {
      const std::size_t n = c.points.size();
      for (std::size_t i = 0; i < n; ++i) {
        if (!c.closed && i + 1 == n) break;
        const Eigen::Vector3d& a = c.points[i];
        const Eigen::Vector3d& b = c.points[(i + 1) % n];
        if (floor_grid.AnyWithin((0.5 * (a + b)).cast<float>(), reach)) {
          cov.covered_length_mm += (b - a).norm();
        }
      }
    }
  }
  // Ink beside the floor: where the cross-section under the path shows the groove's own floor
  // (a valley with walls), it must lie within the tolerance of the path.
  if (!groove_B.empty()) {
    std::optional<SpatialGrid> own;
    if (floor_grid == nullptr) own.emplace(groove_B, FloorGridCell(w));
    const SpatialGrid& grid = floor_grid != nullptr ? *floor_grid : *own;
    const SpatialGrid path_grid(path, static_cast<float>(o.tolerance_mm));
    const float other_reach = static_cast<float>(1.2 * w);
    const SpatialGrid other_grid(path, other_reach);
    for (std::size_t k = 0; k < curves.size(); ++k) {
      const InkCurve& c = curves[k];
      const std::size_t n = c.points.size();
      // One run per kind: ink beside the floor, ink beside the centre of the walls.
      struct Run {
        UncoveredStretch u;
        std::vector<Eigen::Vector3d> points;
      };
      Run runs[2];
      runs[0].u.kind = "off_floor";
      runs[1].u.kind = "off_centre";
      auto close_run = [&](Run& r) {
        if (r.u.length_mm >= (&r == &runs[1] ? o.min_off_centre_mm : o.min_stretch_mm)) {
          r.u.centre = r.points[r.points.size() / 2];
          cov.uncovered.push_back(r.u);
          cov.covered_length_mm = std::max(0.0, cov.covered_length_mm - r.u.length_mm);
        }
        r.u.length_mm = 0;
        r.points.clear();
      };
      auto extend_run = [&](Run& r, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
        if (r.u.length_mm == 0) r.u.start = a;
        r.u.end = b;
        r.u.length_mm += (b - a).norm();
        r.points.push_back(b);
      };
      // Every ~2 mm of curve (the cross-section needs no finer sampling than that).
      constexpr std::size_t kStride = 4;
      const std::size_t last = c.closed ? n : n - 1;
      for (std::size_t i = 0; i < last; i += kStride) {
        const Eigen::Vector3d& a = c.points[i];
        const Eigen::Vector3d& b = c.points[std::min(i + kStride, last) % n];
        bool in_core = false;
        for (const Junction& jn : junctions) in_core |= (jn.position - a).norm() < w;
        const std::optional<Eigen::Vector3d> f =
            in_core ? std::nullopt
                    : FindOwnFloor(a, c.tangents[i], groove_B, grid, w, o.floor_search_mm);
        bool beside = false;
        if (f) {
          const Eigen::Vector3d nrm = a.normalized();
          const Eigen::Vector3d v = *f - a;
          beside = (v - v.dot(nrm) * nrm).norm() > o.tolerance_mm;
          // The floor aside is another curve's (two seams merging into a tangent junction, their
          // floors 0.3-1.6 mm apart 6-15 mm out): this curve's own floor is not visible there.
          if (beside) {
            path_grid.ForEachWithin(f->cast<float>(), static_cast<float>(o.tolerance_mm),
                                    [&](std::uint32_t j, float) { beside &= path_curve[j] == k; });
          }
        }
        // The centre of the walls, from this groove's cross-section alone: where another curve
        // crosses within 1.2 widths its groove points (nearer to it than the tolerance beyond
        // its half-width) are left out; where one runs alongside (within 20°: a merged channel,
        // a tangent junction) the cross-section is no one groove's and nothing is judged.
        bool off_centre = false, judged_centre = !in_core;
        if (!in_core && o.centre_search_mm > 0) {
          bool parallel = false, crossed = false;
          const Eigen::Vector3d& t = c.tangents[i];
          other_grid.ForEachWithin(a.cast<float>(), other_reach, [&](std::uint32_t j, float) {
            if (path_curve[j] == k) return;
            crossed = true;
            parallel |= std::abs(path_tangent[j].dot(t)) > std::cos(20.0 * std::numbers::pi / 180);
          });
          const float clear = static_cast<float>(0.5 * w + o.tolerance_mm);
          auto own = [&](std::uint32_t g) {
            bool mine = true;
            other_grid.ForEachWithin(groove_B[g], clear,
                                     [&](std::uint32_t j, float) { mine &= path_curve[j] == k; });
            return mine;
          };
          std::optional<double> centre;
          if (!parallel) {
            centre = crossed ? FindGrooveCentre(a, t, groove_B, grid, w, o.centre_search_mm, own)
                             : FindGrooveCentre(a, t, groove_B, grid, w, o.centre_search_mm);
          }
          // Ink beside the floor is that stretch already: not counted twice.
          off_centre = !beside && centre && std::abs(*centre) > o.centre_tolerance_mm;
          // Where the cross-section says nothing new, a run of ink beside the centre goes on.
          if (!centre || beside) judged_centre = false;
        }
        for (int kind = 0; kind < 2; ++kind) {
          if (kind == 1 && !judged_centre && !off_centre) continue;
          if (kind == 0 ? beside : off_centre) {
            extend_run(runs[kind], a, b);
          } else {
            close_run(runs[kind]);
          }
        }
      }
      close_run(runs[0]);
      close_run(runs[1]);
    }
  }
  // Floor far from every curve. Where it lies in a small valley of its own, connected to no
  // inked floor (a sunk sliver of panel between two seams near a tangent junction reads as a
  // 20-26 mm piece of groove on a pillowed ball), it is reported apart and not counted: every
  // seam crosses or meets another, so a real groove missed by the path stays connected to the
  // inked network, and a real piece cut off by scan holes leaves curve ends that are gaps.
  std::vector<char> covered(floor.size(), 0);
  if (!path.empty()) {
    const SpatialGrid path_grid(path, reach);
    for (std::size_t k = 0; k < floor.size(); ++k)
      covered[k] = path_grid.AnyWithin(floor[k], reach);
  }
  // Whether a floor point no curve covers lies in a piece of the network no curve inks (a
  // detached valley): a walk from it over the thinned points within the link distance, which
  // stops at the first covered floor point it reaches (or a point a walk found inked); a piece
  // walked whole without one is measured. Only uncovered floor needs the answer, so this walks
  // a few points where clustering the whole network took milliseconds.
  enum : char { kUnseen, kInked, kSmall, kLarge };
  std::vector<char> piece_of(thin.size(), kUnseen);
  const bool any_missed = std::find(covered.begin(), covered.end(), 0) != covered.end();
  if (any_missed && !thin.empty() && o.max_detached_mm > 0) {
    std::vector<int> thin_floor(thin.size(), -1);  // the floor point a thinned point is, if any
    for (std::size_t k = 0; k < floor.size(); ++k) thin_floor[floor_index[k]] = static_cast<int>(k);
    const float link = static_cast<float>(o.network_link_mm);
    const SpatialGrid thin_grid(thin, link);
    std::vector<std::uint32_t> walk_of(thin.size(), 0), piece, stack;
    std::uint32_t walk = 0;
    for (std::size_t k = 0; k < floor.size(); ++k) {
      const std::size_t i0 = floor_index[k];
      if (covered[k] || piece_of[i0] != kUnseen) continue;
      ++walk;
      piece.assign(1, static_cast<std::uint32_t>(i0));
      stack.assign(1, static_cast<std::uint32_t>(i0));
      walk_of[i0] = walk;
      bool inked = false;
      while (!stack.empty() && !inked) {
        const std::uint32_t i = stack.back();
        stack.pop_back();
        thin_grid.ForEachWithin(thin[i], link, [&](std::uint32_t j, float) {
          if (inked || walk_of[j] == walk) return;
          walk_of[j] = walk;
          if (piece_of[j] == kInked || (thin_floor[j] >= 0 && covered[thin_floor[j]])) {
            inked = true;
            return;
          }
          piece.push_back(j);
          stack.push_back(j);
        });
      }
      char kind = kInked;
      if (!inked) {
        std::sort(piece.begin(), piece.end());  // the piece's points in the network's order
        std::vector<Eigen::Vector3f> members;
        members.reserve(piece.size());
        for (std::uint32_t i : piece) members.push_back(thin[i]);
        kind = Stretch(members, o.cell_mm).length_mm <= o.max_detached_mm ? kSmall : kLarge;
      }
      for (std::uint32_t i : piece) piece_of[i] = kind;
    }
  }
  std::vector<Eigen::Vector3f> missed, detached;
  for (std::size_t k = 0; k < floor.size(); ++k) {
    if (covered[k]) continue;
    const bool apart = piece_of[floor_index[k]] == kSmall;
    (apart ? detached : missed).push_back(floor[k]);
  }
  auto stretches = [&](const std::vector<Eigen::Vector3f>& pts, const char* kind,
                       std::vector<UncoveredStretch>* out) {
    if (pts.empty()) return;
    std::vector<std::size_t> sizes;
    const std::vector<int> label = EuclideanClusters(pts, 2.0 * o.cell_mm + 0.5, &sizes);
    std::vector<std::vector<Eigen::Vector3f>> groups(sizes.size());
    for (std::size_t i = 0; i < pts.size(); ++i) groups[label[i]].push_back(pts[i]);
    for (const auto& g : groups) {
      if (g.size() < 3) continue;
      UncoveredStretch u = Stretch(g, o.cell_mm);
      u.kind = kind;
      if (u.length_mm >= o.min_stretch_mm) out->push_back(u);
    }
  };
  stretches(missed, "groove", &cov.uncovered);
  stretches(detached, "detached", &cov.detached);

  // Open curves whose ends meet no other groove.
  std::vector<Eigen::Vector3d> ends, outward;
  for (std::size_t k = 0; k < curves.size(); ++k) {
    const InkCurve& c = curves[k];
    if (c.closed || c.points.size() < 2) continue;
    for (int side = 0; side < 2; ++side) {
      const Eigen::Vector3d e = side == 0 ? c.points.front() : c.points.back();
      bool met = false;
      for (std::size_t j = 0; j < curves.size() && !met; ++j) {
        const InkCurve& d = curves[j];
        const double own_skip = 2.0 * w;  // the curve's own points near the end do not count
        double along = 0;
        const std::size_t n = d.points.size();
        for (std::size_t i = 0; i < n && !met; ++i) {
          const std::size_t ii = side == 0 ? i : n - 1 - i;
          if (j == k) {
            if (i > 0) {
              along += (d.points[ii] - d.points[side == 0 ? ii - 1 : ii + 1]).norm();
            }
            if (along < own_skip) continue;
          }
          met = (d.points[ii] - e).norm() < w;
        }
      }
      if (met) continue;
      ends.push_back(e);
      const Eigen::Vector3d inner =
          side == 0 ? c.points[std::min<std::size_t>(4, c.points.size() - 1)]
                    : c.points[c.points.size() - 1 - std::min<std::size_t>(4, c.points.size() - 1)];
      outward.push_back((e - inner).normalized());
    }
  }
  std::vector<char> paired(ends.size(), 0);
  for (std::size_t a = 0; a < ends.size(); ++a) {
    if (paired[a]) continue;
    // The nearest other dead end ahead of this one.
    int best = -1;
    double best_d = 1e300;
    for (std::size_t b = 0; b < ends.size(); ++b) {
      if (b == a || paired[b]) continue;
      const Eigen::Vector3d gap = ends[b] - ends[a];
      const double d = gap.norm();
      if (outward[a].dot(gap) < 0.3 * d) continue;
      if (d < best_d) best_d = d, best = static_cast<int>(b);
    }
    UncoveredStretch u;
    u.kind = "gap";
    u.start = ends[a];
    paired[a] = 1;
    if (best >= 0) {
      paired[best] = 1;
      u.end = ends[best];
      const double r = 0.5 * (u.start.norm() + u.end.norm());
      const double ang =
          std::acos(std::clamp(u.start.normalized().dot(u.end.normalized()), -1.0, 1.0));
      u.length_mm = r * ang;
      u.centre = (u.start + u.end).normalized() * r;
    } else {
      u.end = u.start;
      u.centre = u.start;
      u.length_mm = 0;  // unknown: nothing faces it
    }
    cov.uncovered.push_back(u);
  }

  auto longest_first = [](const UncoveredStretch& a, const UncoveredStretch& b) {
    return a.length_mm > b.length_mm;
  };
  std::sort(cov.uncovered.begin(), cov.uncovered.end(), longest_first);
  std::sort(cov.detached.begin(), cov.detached.end(), longest_first);
  for (const UncoveredStretch& u : cov.uncovered) cov.uncovered_length_mm += u.length_mm;
  const double total = cov.covered_length_mm + cov.uncovered_length_mm;
  cov.fraction = total > 0 ? cov.covered_length_mm / total : 0.0;
  return cov;
}

bool CoverageComplete(const PlanCoverage& coverage, double min_fraction, double max_off_floor_mm) {
  if (coverage.fraction < min_fraction) return false;
  for (const UncoveredStretch& u : coverage.uncovered) {
    if (u.kind == "gap") return false;
    // Ink beside the groove is overflow on the panel, not a missed bit of floor.
    if (u.kind == "off_floor" && u.length_mm > max_off_floor_mm) return false;
    // Ink beside the groove's centre of symmetry: a path gone astray on a flat floor.
    if (u.kind == "off_centre") return false;
  }
  return true;
}

}  // namespace inkcell::planning
