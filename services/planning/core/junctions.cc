#include "services/planning/core/junctions.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "services/planning/core/continuation.h"

namespace inkcell::planning {
namespace {

// Quintic Hermite on [0, 1] from (y, y', y'') at both ends (derivatives per unit parameter).
double Quintic(double t, double y0, double d0, double a0, double y1, double d1, double a1) {
  const double t2 = t * t, t3 = t2 * t, t4 = t3 * t, t5 = t4 * t;
  const double h0 = 1 - 10 * t3 + 15 * t4 - 6 * t5, h1 = t - 6 * t3 + 8 * t4 - 3 * t5,
               h2 = 0.5 * (t2 - 3 * t3 + 3 * t4 - t5), h3 = 0.5 * (t3 - 2 * t4 + t5),
               h4 = -4 * t3 + 7 * t4 - 3 * t5, h5 = 10 * t3 - 15 * t4 + 6 * t5;
  return h0 * y0 + h1 * d0 + h2 * a0 + h3 * a1 + h4 * d1 + h5 * y1;
}

}  // namespace

std::vector<Junction> BridgeJunctions(std::vector<PathNode>* nodes, TopologyResult* top,
                                      const JunctionOptions& o) {
  struct Gap {
    Eigen::Vector3d middle;
    double length;
  };
  std::vector<Gap> gaps;
  for (NodeChain& chain : top->curves) {
    const int n = static_cast<int>(chain.nodes.size());
    if (n < 4) continue;
    auto P = [&](int i) -> Eigen::Vector3d {
      return (*nodes)[chain.nodes[((i % n) + n) % n]].node.point;
    };
    std::vector<int> out;
    const int pairs = chain.closed ? n : n - 1;
    for (int i = 0; i < n; ++i) {
      out.push_back(chain.nodes[i]);
      if (i >= pairs) continue;
      const Eigen::Vector3d a = P(i), b = P(i + 1);
      const double g = (b - a).norm();
      if (g <= o.min_gap_mm) continue;
      // Each side's last path points, up to the next gap and within the span.
      std::vector<Eigen::Vector3d> side[2];
      for (int sd = 0; sd < 2; ++sd) {
        const int dir = sd == 0 ? -1 : 1;
        int j = sd == 0 ? i : i + 1;
        Eigen::Vector3d prev = P(j);
        const Eigen::Vector3d end = prev;
        for (int k = 0; k < o.side_points && k < n - 1; ++k, j += dir) {
          const Eigen::Vector3d p = P(j);
          if ((p - prev).norm() > o.min_gap_mm && k > 0) break;
          if ((p - end).norm() > o.side_span_mm) break;
          side[sd].push_back(p);
          prev = p;
        }
      }
      const EndFit fit = FitEnds(side[0], side[1]);
      if (!fit.ok) continue;
      const GnomonicChart& ch = fit.chart;
      const Eigen::Vector3d &ca = fit.a, &cb = fit.b;
      const double xa = fit.xa, xb = fit.xb, L = xb - xa;
      auto val = [](const Eigen::Vector3d& c, double x) { return c[0] + c[1] * x + c[2] * x * x; };
      auto der = [](const Eigen::Vector3d& c, double x) { return c[1] + 2 * c[2] * x; };
      const double y0 = val(ca, xa), d0 = der(ca, xa) * L, a0 = 2 * ca[2] * L * L;
      const double y1 = val(cb, xb), d1 = der(cb, xb) * L, a1 = 2 * cb[2] * L * L;
      const double ra = a.norm(), rb = b.norm();
      const int steps = std::max(2, static_cast<int>(std::ceil(g / o.spacing_mm)));
      Eigen::Vector3d last = a;
      for (int k = 1; k < steps; ++k) {
        const double t = static_cast<double>(k) / steps;
        const double x = xa + t * L;
        const double y = Quintic(t, y0, d0, a0, y1, d1, a1);
        PathNode pn;
        pn.node.point = ch.Direction({x, y}) * ((1 - t) * ra + t * rb);
        pn.node.centroid = pn.node.point;
        pn.node.layer = -1;
        pn.node.bridged = true;
        pn.bottom_radius_mm = pn.node.point.norm();
        pn.tangent = (pn.node.point - last).normalized();
        last = pn.node.point;
        nodes->push_back(pn);
        out.push_back(static_cast<int>(nodes->size()) - 1);
      }
      gaps.push_back({(a + b) / 2, g});
    }
    chain.nodes = std::move(out);
  }

  // Gaps close together are one junction.
  std::vector<Junction> junctions;
  std::vector<int> owner(gaps.size(), -1);
  std::vector<std::vector<double>> lengths;
  for (std::size_t i = 0; i < gaps.size(); ++i) {
    for (std::size_t j = 0; j < junctions.size() && owner[i] < 0; ++j) {
      if ((junctions[j].position - gaps[i].middle).norm() < o.cluster_mm) owner[i] = j;
    }
    if (owner[i] < 0) {
      owner[i] = static_cast<int>(junctions.size());
      Junction jn;
      jn.position = gaps[i].middle;
      junctions.push_back(jn);
      lengths.emplace_back();
    }
    ++junctions[owner[i]].grooves;
    lengths[owner[i]].push_back(gaps[i].length);
  }
  for (std::size_t j = 0; j < junctions.size(); ++j) {
    std::string ls;
    for (double l : lengths[j])
      absl::StrAppend(&ls, ls.empty() ? "" : ", ", absl::StrFormat("%.0f", l));
    junctions[j].resolution =
        junctions[j].grooves == 1
            ? absl::StrCat("1 groove bridged over a gap of ", ls,
                           " mm (scan hole or merged channel) on a curvature-continuous curve")
            : absl::StrCat(junctions[j].grooves,
                           " grooves followed through on their own centrelines "
                           "(curvature-continuous bridges of ",
                           ls, " mm)");
  }
  return junctions;
}

}  // namespace inkcell::planning
