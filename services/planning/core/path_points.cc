#include "services/planning/core/path_points.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "Eigen/Eigenvalues"
#include "Eigen/Geometry"
#include "absl/container/flat_hash_set.h"
#include "absl/strings/str_cat.h"
#include "common/angles.h"
#include "common/euclidean_clusters.h"
#include "common/grid_key.h"
#include "common/spatial_grid.h"
#include "common/spd_solve.h"
#include "services/planning/core/cross_section.h"

namespace inkcell::planning {
namespace {

// Orthonormal basis (e1, e2) of the plane perpendicular to the unit vector n.
void TangentBasis(const Eigen::Vector3d& n, Eigen::Vector3d* e1, Eigen::Vector3d* e2) {
  const Eigen::Vector3d a =
      std::abs(n.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  *e1 = n.cross(a).normalized();
  *e2 = n.cross(*e1);
}

struct Local {
  std::size_t count = 0;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  Eigen::Vector3d major = Eigen::Vector3d::Zero();  // principal direction in the tangent plane
  double l1 = 0, l2 = 0;                            // tangent-plane variances, l1 ≥ l2
};

// Statistics of the groove points within `r` of p, in the tangent plane at p; with `band_mm` >
// 0, only those within band_mm of p across the direction `lat` (one groove's strip).
Local Neighbourhood(const std::vector<Eigen::Vector3f>& pts, const SpatialGrid& grid,
                    const Eigen::Vector3d& p, double r,
                    const Eigen::Vector3d& lat = Eigen::Vector3d::Zero(), double band_mm = 0) {
  Local L;
  Eigen::Vector3d n = p.normalized(), e1, e2;
  TangentBasis(n, &e1, &e2);
  double sx = 0, sy = 0, sxx = 0, syy = 0, sxy = 0;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  grid.ForEachWithin(p.cast<float>(), static_cast<float>(r), [&](std::uint32_t i, float) {
    const Eigen::Vector3d q = pts[i].cast<double>();
    const Eigen::Vector3d d = q - p;
    if (band_mm > 0 && std::abs(d.dot(lat)) > band_mm) return;
    const double x = d.dot(e1), y = d.dot(e2);
    sx += x;
    sy += y;
    sxx += x * x;
    syy += y * y;
    sxy += x * y;
    sum += q;
    ++L.count;
  });
  if (L.count == 0) return L;
  const double m = static_cast<double>(L.count);
  L.mean = sum / m;
  const double cxx = sxx / m - (sx / m) * (sx / m), cyy = syy / m - (sy / m) * (sy / m),
               cxy = sxy / m - (sx / m) * (sy / m);
  const double tr = cxx + cyy, det = cxx * cyy - cxy * cxy;
  const double disc = std::sqrt(std::max(0.0, tr * tr / 4 - det));
  L.l1 = tr / 2 + disc;
  L.l2 = std::max(0.0, tr / 2 - disc);
  // Eigenvector of the larger eigenvalue.
  Eigen::Vector2d v = std::abs(cxy) > 1e-12
                          ? Eigen::Vector2d(L.l1 - cyy, cxy)
                          : (cxx >= cyy ? Eigen::Vector2d(1, 0) : Eigen::Vector2d(0, 1));
  v.normalize();
  L.major = (v.x() * e1 + v.y() * e2).normalized();
  return L;
}

// The crossing test's neighbourhood (radius r about p, groove direction t): all groove points,
// unless those outside p's own band (|lateral| > 0.6 w) are one other groove running beside this
// one — on one side, within 13° of parallel, its points on average more than 0.9 widths away — in
// which case only the band's own points (a strip across the whole radius) count. Two seams crossing
// at 5° on a size-5 ball are never more than 9.5 mm apart, and 5.4-9.5 mm apart over 120° of
// each: each is a groove of its own there, not a junction.
Local CrossingNeighbourhood(const std::vector<Eigen::Vector3f>& pts, const SpatialGrid& grid,
                            const Eigen::Vector3d& p, const Eigen::Vector3d& t, double r,
                            double w) {
  const Local all = Neighbourhood(pts, grid, p, r);
  const Eigen::Vector3d n = p.normalized();
  const Eigen::Vector3d tan = (t - t.dot(n) * n).normalized();
  const Eigen::Vector3d lat = n.cross(tan);
  // Least squares d = a + b·x over the points outside the band; one side only.
  double sx = 0, sd = 0, sxx = 0, sxd = 0, sdd = 0;
  std::size_t out = 0, left = 0;
  grid.ForEachWithin(p.cast<float>(), static_cast<float>(r), [&](std::uint32_t i, float) {
    const Eigen::Vector3d v = pts[i].cast<double>() - p;
    const double d = v.dot(lat);
    if (std::abs(d) <= 0.6 * w) return;
    const double x = v.dot(tan);
    sx += x, sd += d, sxx += x * x, sxd += x * d, sdd += d * d;
    ++out;
    left += d < 0;
  });
  if (out < 10 || out * 20 < all.count) return all;
  if (left != 0 && left != out) {
    const std::size_t minority = std::min(left, out - left);
    if (minority * 20 > out) return all;  // grooves on both sides: not one neighbour
  }
  const double m = static_cast<double>(out);
  const double vx = sxx / m - (sx / m) * (sx / m);
  if (!(vx > 1e-9)) return all;
  const double b = (sxd / m - (sx / m) * (sd / m)) / vx;
  const double a = sd / m - b * sx / m;
  const double vd = sdd / m - (sd / m) * (sd / m) - b * b * vx;  // residual variance
  // Within 13° of parallel: a seam crossing another at 5° is beside it for 100 mm (the slope of
  // the other groove's few points is a few degrees noisy); at 20° (the limit this had while the
  // band's neighbourhood was a disc that failed the ratio test anyway) the classic ball's curved
  // seams counted as beside the equator in their tangent junctions, and their biased path points
  // put faceted balls' curves up to 0.64 mm off (10 seeds).
  if (std::abs(b) > std::tan(13.0 * std::numbers::pi / 180) || std::abs(a) < 0.9 * w ||
      vd > 0.35 * 0.35 * w * w) {
    return all;
  }
  // The band's own points over the whole radius: a disc of 0.6 w cut by the floor band is
  // nearly as wide as long (λ₂/λ₁ ≈ 0.35, a crossing by the ratio test); the strip is a groove.
  return Neighbourhood(pts, grid, p, r, lat, 0.6 * w);
}

// Cross-section fit: the groove points within `half_len` along the groove and `half_width`
// across it, as radius ‖q‖ against the lateral offset d, fitted with ‖q‖ = a + b·d + c·d².
// The vertex d₀ = −b / 2c is where the groove is deepest: its centre. This uses the depth of
// every point, not only its position, so it is far less noisy than a centroid of the band (whose
// spread is the band width), and it does not depend on the band being cut symmetrically.
struct Profile {
  bool ok = false;
  double d0 = 0;      // lateral offset of the groove centre from p, mm
  double bottom = 0;  // radius at the vertex, mm
  double sigma = 0;   // RMS residual of the fit, mm
  double mean_d = 0;  // mean lateral offset of the window's points (fallback step), mm
  std::size_t used = 0;
};

Profile FitProfile(const std::vector<Eigen::Vector3f>& pts, const SpatialGrid& grid,
                   const Eigen::Vector3d& p, const Eigen::Vector3d& t, double half_len,
                   double half_width, bool even = false) {
  Profile out;
  const Eigen::Vector3d n = p.normalized();
  const Eigen::Vector3d tan = (t - t.dot(n) * n).normalized();
  const Eigen::Vector3d lat = n.cross(tan);
  std::vector<std::pair<double, double>> dr;  // (d, radius)
  // The window's corner: the query reaches the whole window (the grid takes any radius; the cap
  // at its cell size dated from when it took no more).
  const double reach = std::hypot(half_len, half_width);
  grid.ForEachWithin(p.cast<float>(), static_cast<float>(reach), [&](std::uint32_t i, float) {
    const Eigen::Vector3d q = pts[i].cast<double>();
    const Eigen::Vector3d v = q - p;
    if (std::abs(v.dot(tan)) > half_len) return;
    const double d = v.dot(lat);
    if (std::abs(d) > half_width) return;
    dr.push_back({d, q.norm()});
  });
  if (dr.empty()) return out;
  for (const auto& [d, r] : dr) out.mean_d += d;
  out.mean_d /= static_cast<double>(dr.size());
  // Two passes: a plain least-squares fit, then again without the points beyond 3σ.
  double sigma = 1e300;
  Eigen::Vector3d coef = Eigen::Vector3d::Zero();
  for (int pass = 0; pass < 2; ++pass) {
    Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
    Eigen::Vector3d b = Eigen::Vector3d::Zero();
    std::size_t m = 0, left = 0, right = 0;
    for (const auto& [d, r] : dr) {
      if (pass == 1 && std::abs(r - (coef[0] + coef[1] * d + coef[2] * d * d)) > 3 * sigma)
        continue;
      const Eigen::Vector3d x(1, d, d * d);
      A.noalias() += x * x.transpose();
      b += x * r;
      ++m;
      left += d < -0.25 * half_width;
      right += d > 0.25 * half_width;
    }
    if (m < 10 || left < 3 || right < 3) return out;
    const std::optional<Eigen::Vector3d> fast = SolveSpd(A, b);
    coef = fast ? *fast : Eigen::Vector3d(A.ldlt().solve(b));
    double ss = 0;
    for (const auto& [d, r] : dr) {
      const double e = r - (coef[0] + coef[1] * d + coef[2] * d * d);
      ss += e * e;
    }
    sigma = std::sqrt(ss / static_cast<double>(dr.size()));
    out.sigma = sigma;
    out.used = m;
  }
  // A groove opens upwards (radius grows away from the centre).
  if (!(coef[2] > 1e-3)) return out;
  out.d0 = std::clamp(-coef[1] / (2 * coef[2]), -half_width, half_width);
  out.bottom = coef[0] - coef[1] * coef[1] / (4 * coef[2]);
  out.ok = std::isfinite(out.d0) && std::isfinite(out.bottom);
  // The parabola is a poor model of a V or a flat floor with steep walls: its vertex lies above
  // a V's apex (0.19 × half-width × wall slope: 0.5 mm in a 3 mm deep V) and wanders sideways on
  // a flat floor. Refine with an even profile about a free centre, r = f(|d − d0|), f a cubic in
  // |d − d0| (U, V and flat-floored grooves alike): d0 by golden-section search on the fit's
  // residual near the parabola's vertex, the floor f(0).
  if (out.ok) {
    // Radii about the first sample's: the fit's k0 absorbs it, and Σr² keeps its precision.
    const double r0 = dr.front().second;
    std::vector<std::pair<double, double>> rel;
    rel.reserve(dr.size());
    for (const auto& [d, r] : dr) rel.emplace_back(d, r - r0);
    const CrossSection section(std::move(rel));
    auto even_fit = [&](double c0, double* floor) {
      const EvenProfileFit fit = FitEvenProfile(section.About(c0));
      if (floor != nullptr) *floor = fit.k0 + r0;
      return fit.residual;  // residual sum of squares
    };
    if (even) {
      const double g = 0.5 * (std::sqrt(5.0) - 1);
      double lo = std::max(-half_width, out.d0 - 0.25), hi = std::min(half_width, out.d0 + 0.25);
      double x1 = hi - g * (hi - lo), x2 = lo + g * (hi - lo);
      double f1 = even_fit(x1, nullptr), f2 = even_fit(x2, nullptr);
      while (hi - lo > 0.004) {
        if (f1 < f2) {
          hi = x2, x2 = x1, f2 = f1, x1 = hi - g * (hi - lo), f1 = even_fit(x1, nullptr);
        } else {
          lo = x1, x1 = x2, f1 = f2, x2 = lo + g * (hi - lo), f2 = even_fit(x2, nullptr);
        }
      }
      out.d0 = 0.5 * (lo + hi);
    }
    double floor = out.bottom;
    even_fit(out.d0, &floor);
    if (std::isfinite(floor) && std::abs(floor - out.bottom) < 0.25 * half_width)
      out.bottom = floor;
  }
  return out;
}

}  // namespace

absl::Status PathPointOptions::Validate() const {
  if (!(groove_width_mm > 0.5 && groove_width_mm < 50)) {
    return absl::InvalidArgumentError(
        absl::StrCat("path groove_width_mm must be in (0.5, 50) mm, got ", groove_width_mm));
  }
  if (!(segment_tolerance_mm > 0) ||
      !(segment_cell_mm >= 0 && segment_cell_mm < segment_tolerance_mm) || !(split_factor >= 1) ||
      refine_iterations < 0 || !(crossing_spread_factor > 1) ||
      !(crossing_ratio > 0 && crossing_ratio < 1)) {
    return absl::InvalidArgumentError(
        "path options: need segment_tolerance_mm > 0, 0 ≤ segment_cell_mm < segment_tolerance_mm, "
        "split_factor ≥ 1, refine_iterations ≥ 0, "
        "crossing_spread_factor > 1, 0 < crossing_ratio < 1");
  }
  if (!(profile_half_length >= 0.1 && profile_half_length <= 2)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "path profile_half_length must be in [0.1, 2] layer widths, got ", profile_half_length));
  }
  return absl::OkStatus();
}

absl::StatusOr<PathPointsResult> ComputePathPoints(const std::vector<Eigen::Vector3f>& groove,
                                                   double radius_mm, const Slicer& slicer,
                                                   const PathPointOptions& o) {
  if (absl::Status s = o.Validate(); !s.ok()) return s;
  if (groove.empty()) return absl::InvalidArgumentError("no groove points to plan from");
  if (!(radius_mm > 0)) {
    return absl::InvalidArgumentError(absl::StrCat("radius_mm must be > 0, got ", radius_mm));
  }
  PathPointsResult result;
  const double w = o.groove_width_mm;
  const double layer_w = slicer.EquatorLayerWidth(radius_mm);
  const double r_refine = 0.7 * w;
  // The crossing test looks one groove width around a point: a groove running beside this one
  // more than 1.5 widths away (centre to centre) is not in it.
  const double r_cross = 1.5 * w;
  const SpatialGrid grid(groove, static_cast<float>(r_cross));

  // Segments only need the shape of each layer's groove pieces: slice a thinned copy (one point
  // per cell) and keep the dense points for the centreline fit below.
  std::vector<Eigen::Vector3f> thin;
  if (o.segment_cell_mm > 0) {
    const double inv = 1.0 / o.segment_cell_mm;
    absl::flat_hash_set<std::uint64_t> seen;
    seen.reserve(groove.size() / 2);
    for (const Eigen::Vector3f& p : groove) {
      if (seen.insert(CellKey(p, inv)).second) thin.push_back(p);
    }
  }
  const std::vector<Eigen::Vector3f>& sliced = o.segment_cell_mm > 0 ? thin : groove;
  std::vector<Layer> layers = slicer.Slice(sliced, radius_mm);
  for (const Layer& layer : layers) {
    if (layer.points.empty()) continue;
    std::vector<Eigen::Vector3f> lp;
    lp.reserve(layer.points.size());
    for (std::uint32_t i : layer.points) lp.push_back(sliced[i]);
    std::vector<std::size_t> sizes;
    const std::vector<int> label = EuclideanClusters(lp, o.segment_tolerance_mm, &sizes);
    const bool cap = layer.index == 0 || layer.index == slicer.layers() - 1;
    for (std::size_t seg = 0; seg < sizes.size(); ++seg) {
      if (sizes[seg] < o.min_segment_points) continue;
      ++result.segments;
      std::vector<std::size_t> members;
      Eigen::Vector3d c = Eigen::Vector3d::Zero();
      for (std::size_t k = 0; k < lp.size(); ++k) {
        if (label[k] == static_cast<int>(seg)) {
          members.push_back(k);
          c += lp[k].cast<double>();
        }
      }
      c /= static_cast<double>(members.size());
      // Extent along the layer (azimuth about X, measured at the segment's distance from X).
      const double phi_c = std::atan2(c.z(), c.y());
      const double rho = std::hypot(c.y(), c.z());
      double lo = 1e300, hi = -1e300;
      std::vector<double> dphi(members.size());
      for (std::size_t m = 0; m < members.size(); ++m) {
        const Eigen::Vector3f& q = lp[members[m]];
        dphi[m] = WrapAngle(std::atan2(q.z(), q.y()) - phi_c);
        lo = std::min(lo, dphi[m]);
        hi = std::max(hi, dphi[m]);
      }
      const double extent = (hi - lo) * std::max(rho, 1e-6);
      int pieces = 1;
      if (!cap && extent > o.split_factor * layer_w) {
        pieces = static_cast<int>(std::ceil(extent / layer_w));
        ++result.split_segments;
      }
      std::vector<Eigen::Vector3d> sum(pieces, Eigen::Vector3d::Zero());
      std::vector<int> count(pieces, 0);
      for (std::size_t m = 0; m < members.size(); ++m) {
        int k = pieces == 1 ? 0
                            : std::clamp(static_cast<int>((dphi[m] - lo) / (hi - lo) * pieces), 0,
                                         pieces - 1);
        sum[k] += lp[members[m]].cast<double>();
        ++count[k];
      }
      for (int k = 0; k < pieces; ++k) {
        if (count[k] == 0) continue;
        PathNode pn;
        pn.node.layer = layer.index;
        pn.node.centroid = sum[k] / count[k];
        pn.node.split = pieces > 1;
        result.nodes.push_back(pn);
      }
    }
  }

  // Put every path point on the groove centreline (lateral mean shift) and on the groove bottom.
  const double r_guess = radius_mm - 1.0;
  std::vector<PathNode> kept;
  kept.reserve(result.nodes.size());
  for (PathNode& pn : result.nodes) {
    Eigen::Vector3d p = pn.node.centroid.normalized() * r_guess;
    Local L = Neighbourhood(groove, grid, p, r_refine);
    // Coarse: mean shift over a ball (robust when the start is a band width off).
    for (int it = 0; it < 3 && L.count >= 5; ++it) {
      const Eigen::Vector3d lat = p.normalized().cross(L.major).normalized();
      p = (p + lat.dot(L.mean - p) * lat).normalized() * r_guess;
      L = Neighbourhood(groove, grid, p, r_refine);
    }
    if (L.count < 5) {
      ++result.dropped;
      continue;
    }
    const Local wide = CrossingNeighbourhood(groove, grid, p, L.major, r_cross, w);
    pn.lateral_variance = wide.l2;
    pn.node.crossing = wide.l1 > 0 && wide.l2 / wide.l1 > o.crossing_ratio;
    pn.tangent = (pn.node.crossing ? L.major : wide.major).normalized();
    pn.bottom_radius_mm = p.norm();
    if (!pn.node.crossing) {
      // Fine: the cross-section vertex, in a short slab across the groove. Where the slab sees
      // one side of the groove only, step towards its points and try again.
      for (int it = 0; it < o.refine_iterations; ++it) {
        const Profile pr =
            FitProfile(groove, grid, p, pn.tangent, o.profile_half_length * layer_w, 0.45 * w);
        const Eigen::Vector3d lat = p.normalized().cross(pn.tangent).normalized();
        if (!pr.ok) {
          if (pr.used == 0 && std::abs(pr.mean_d) > 0.05) {
            p = (p + pr.mean_d * lat).normalized() * p.norm();
            continue;
          }
          break;
        }
        p = (p + pr.d0 * lat).normalized() * pr.bottom;
        pn.bottom_radius_mm = pr.bottom;
        pn.profile_fit = true;
        pn.profile_sigma = pr.sigma;
        if (std::abs(pr.d0) < 0.002) break;
      }
      // Once converged, the centre of the even profile (the parabola's vertex wanders on a flat
      // floor: lateral RMS 0.063-0.075 mm on 0.6 mm flat-floored grooves, 0.023-0.037 so).
      if (pn.profile_fit) {
        const Profile pr = FitProfile(groove, grid, p, pn.tangent, o.profile_half_length * layer_w,
                                      0.45 * w, /*even=*/true);
        if (pr.ok) {
          const Eigen::Vector3d lat = p.normalized().cross(pn.tangent).normalized();
          p = (p + pr.d0 * lat).normalized() * pr.bottom;
          pn.bottom_radius_mm = pr.bottom;
        }
      }
    }
    pn.node.point = p.normalized() * pn.bottom_radius_mm;
    kept.push_back(pn);
  }
  result.nodes = std::move(kept);
  // Crossings also show as a lateral spread well above that of a single groove.
  std::vector<double> var;
  for (const PathNode& pn : result.nodes) var.push_back(pn.lateral_variance);
  if (!var.empty()) {
    std::nth_element(var.begin(), var.begin() + var.size() / 2, var.end());
    result.median_lateral_variance = var[var.size() / 2];
    std::vector<double> sig;
    for (const PathNode& pn : result.nodes) {
      if (pn.profile_fit) sig.push_back(pn.profile_sigma);
    }
    double median_sigma = 1e300;
    if (!sig.empty()) {
      std::nth_element(sig.begin(), sig.begin() + sig.size() / 2, sig.end());
      median_sigma = sig[sig.size() / 2];
    }
    for (PathNode& pn : result.nodes) {
      // A second groove in the neighbourhood shows as lateral spread, or as a cross-section the
      // parabola does not explain; a point without a cross-section fit is not trusted either.
      if (pn.lateral_variance > o.crossing_spread_factor * result.median_lateral_variance ||
          !pn.profile_fit || pn.profile_sigma > o.crossing_sigma_factor * median_sigma) {
        pn.node.crossing = true;
      }
    }
  }
  return result;
}

}  // namespace inkcell::planning
