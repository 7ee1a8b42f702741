#include "services/planning/core/topology.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>

#include "absl/strings/str_cat.h"
#include "common/plane_fit.h"

namespace inkcell::planning {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

struct Chain {
  std::vector<int> nodes;
  bool closed = false;
  bool alive = true;
};

// Whether path points (crossings included) lie all along the arc from a to b: a merged
// channel is scanned groove, a seam under the holder or in a scan hole is not, and a long gap
// with nothing measured in it is not bridged (the pen would ink where nobody looked).
bool Scanned(const std::vector<PathNode>& nodes, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
             const TopologyOptions& o) {
  const double g = (b - a).norm();
  const int samples = std::max(2, static_cast<int>(g / 5.0));
  int seen = 0;
  for (int k = 1; k < samples; ++k) {
    const double t = static_cast<double>(k) / samples;
    const Eigen::Vector3d q =
        ((1 - t) * a + t * b).normalized() * ((1 - t) * a.norm() + t * b.norm());
    for (const PathNode& n : nodes) {
      if ((n.node.point - q).squaredNorm() < o.long_gap_reach_mm * o.long_gap_reach_mm) {
        ++seen;
        break;
      }
    }
  }
  return seen >= 0.9 * (samples - 1);
}

}  // namespace

absl::Status TopologyOptions::Validate() const {
  if (!(link_distance_mm > 0) || !(max_link_angle_deg > 0 && max_link_angle_deg < 90) ||
      !(merge_distance_mm >= 0) || !(max_gap_mm > 0) || !(max_join_rms_mm > 0) || join_points < 2 ||
      min_chain_points < 2) {
    return absl::InvalidArgumentError(
        "topology options: need link_distance_mm > 0, 0 < max_link_angle_deg < 90, "
        "merge_distance_mm ≥ 0, max_gap_mm > 0, max_join_rms_mm > 0, join_points ≥ 2, "
        "min_chain_points ≥ 2");
  }
  if (!(long_gap_mm > 0 && long_gap_mm <= max_gap_mm) || !(max_long_join_rms_mm > 0) ||
      !(long_gap_reach_mm > 0) || !(join_rms_weight > 0)) {
    return absl::InvalidArgumentError(
        "topology options: need 0 < long_gap_mm ≤ max_gap_mm, max_long_join_rms_mm > 0, "
        "long_gap_reach_mm > 0, join_rms_weight > 0");
  }
  return absl::OkStatus();
}

absl::StatusOr<TopologyResult> BuildCurves(const std::vector<PathNode>& nodes,
                                           const TopologyOptions& o) {
  if (absl::Status s = o.Validate(); !s.ok()) return s;
  TopologyResult result;
  const int n = static_cast<int>(nodes.size());
  // Active points: not at a crossing, and not a duplicate of an earlier active point.
  std::vector<int> active;
  for (int i = 0; i < n; ++i) {
    if (nodes[i].node.crossing) {
      ++result.crossing_points;
      continue;
    }
    bool dup = false;
    for (int j : active) {
      if ((nodes[j].node.point - nodes[i].node.point).norm() < o.merge_distance_mm) {
        dup = true;
        break;
      }
    }
    if (!dup) active.push_back(i);
  }
  const int m = static_cast<int>(active.size());
  auto P = [&](int a) -> const Eigen::Vector3d& { return nodes[active[a]].node.point; };
  auto T = [&](int a) -> const Eigen::Vector3d& { return nodes[active[a]].tangent; };

  // Best neighbour ahead (slot 0) and behind (slot 1) of every active point.
  const double tan_max = std::tan(o.max_link_angle_deg * kDeg);
  std::vector<std::array<int, 2>> best(m, {-1, -1});
  for (int a = 0; a < m; ++a) {
    const Eigen::Vector3d nrm = P(a).normalized();
    double cost[2] = {1e300, 1e300};
    for (int b = 0; b < m; ++b) {
      if (b == a) continue;
      Eigen::Vector3d d = P(b) - P(a);
      const double dist = d.norm();
      if (dist > o.link_distance_mm || dist < 1e-9) continue;
      d -= d.dot(nrm) * nrm;  // in the tangent plane
      const double along = d.dot(T(a));
      const double side = (d - along * T(a)).norm();
      if (std::abs(along) < 0.3 || side > tan_max * std::abs(along)) continue;
      const int slot = along > 0 ? 0 : 1;
      const double c = dist * (1.0 + 2.0 * side / std::abs(along));
      if (c < cost[slot]) {
        cost[slot] = c;
        best[a][slot] = b;
      }
    }
  }
  std::vector<std::vector<int>> adj(m);
  for (int a = 0; a < m; ++a) {
    for (int b : best[a]) {
      if (b < 0 || b < a) continue;
      if (best[b][0] == a || best[b][1] == a) {
        adj[a].push_back(b);
        adj[b].push_back(a);
        ++result.links;
      }
    }
  }
  // Mutual links with b < a were added when visiting b; links from a to b > a once: dedupe.
  for (auto& v : adj) {
    std::sort(v.begin(), v.end());
    v.erase(std::unique(v.begin(), v.end()), v.end());
  }

  // Chains and cycles.
  std::vector<Chain> chains;
  std::vector<char> seen(m, 0);
  auto walk = [&](int start) {
    Chain c;
    int prev = -1, cur = start;
    while (cur >= 0 && !seen[cur]) {
      seen[cur] = 1;
      c.nodes.push_back(cur);
      int next = -1;
      for (int x : adj[cur]) {
        if (x != prev && !seen[x]) next = x;
      }
      if (next < 0) {
        for (int x : adj[cur]) {
          if (x == start && x != prev && c.nodes.size() > 2) c.closed = true;
        }
      }
      prev = cur;
      cur = next;
    }
    return c;
  };
  for (int a = 0; a < m; ++a) {
    if (!seen[a] && adj[a].size() <= 1) chains.push_back(walk(a));
  }
  for (int a = 0; a < m; ++a) {
    if (!seen[a]) chains.push_back(walk(a));  // what is left lies on cycles
  }

  // Join chain ends across gaps: candidates scored by the plane RMS of both ends' points.
  struct End {
    int chain;
    bool tail;  // true: the last node; false: the first
  };
  auto end_points = [&](const Chain& c, bool tail, int k) {
    std::vector<Eigen::Vector3d> pts;
    const int len = static_cast<int>(c.nodes.size());
    for (int i = 0; i < std::min(k, len); ++i) pts.push_back(P(c.nodes[tail ? len - 1 - i : i]));
    return pts;  // pts[0] is the end itself
  };
  for (;;) {
    double best_cost = 1e300;
    End be1{-1, false}, be2{-1, false};
    for (int c1 = 0; c1 < static_cast<int>(chains.size()); ++c1) {
      if (!chains[c1].alive || chains[c1].closed) continue;
      for (int t1 = 0; t1 < 2; ++t1) {
        const auto e1 = end_points(chains[c1], t1 == 1, o.join_points);
        if (e1.size() < 2) continue;
        const Eigen::Vector3d out1 = (e1[0] - e1[1]).normalized();
        for (int c2 = c1; c2 < static_cast<int>(chains.size()); ++c2) {
          if (!chains[c2].alive || chains[c2].closed) continue;
          for (int t2 = 0; t2 < 2; ++t2) {
            if (c2 == c1 && t2 <= t1) continue;  // a chain may close on itself (head ↔ tail)
            const auto e2 = end_points(chains[c2], t2 == 1, o.join_points);
            if (e2.size() < 2) continue;
            const Eigen::Vector3d gap = e2[0] - e1[0];
            const double g = gap.norm();
            if (g > o.max_gap_mm) continue;
            const Eigen::Vector3d out2 = (e2[0] - e2[1]).normalized();
            // The ends must face each other across the gap.
            if (g > 1e-6 && (out1.dot(gap) < 0.5 * g || out2.dot(-gap) < 0.5 * g)) continue;
            // Ends of one groove face each other, compared in the tangent plane at the gap's
            // middle (the ends' own tangent planes differ across a long gap). Across a long
            // merged channel the converging ends of a curved seam (a tangent kiss) meet at an
            // angle (up to 96°: a classic ball's curved seam, ended 40 and 50 mm from the
            // junction on a pillowed or 8 mm-groove ball), so the limit is looser there; a
            // hairpin (two seams leaving the same side of a junction) never passes.
            {
              const Eigen::Vector3d m = (e1[0] + e2[0]).normalized();
              const Eigen::Vector3d f1 = (out1 - out1.dot(m) * m).normalized();
              const Eigen::Vector3d f2 = (out2 - out2.dot(m) * m).normalized();
              const double limit = g <= o.short_gap_mm ? -std::cos(45.0 * kDeg) : -0.1;
              if (f1.dot(f2) > limit) continue;
            }
            if (c1 == c2 && static_cast<int>(chains[c1].nodes.size()) < 2 * o.join_points) continue;
            // Both ends' points lie on one plane curve: a groove is locally a circle on the
            // sphere, and a seam that runs tangentially into another is still nearly planar
            // across the junction (0.06 mm in the classic ball's) where the wrong pairings are
            // not (≥ 2 mm). (Quadratic continuations, tried as a second test, paired a loop with
            // the ring it crosses on sparse scans.)
            std::vector<Eigen::Vector3d> both = e1;
            both.insert(both.end(), e2.begin(), e2.end());
            const double rms = FitPlane(both).rms_mm;
            if (rms > o.max_join_rms_mm) continue;
            // Across a gap longer than any junction of seams that are not planar, only a nearly
            // planar pairing is believed: a wrong pairing of two seams' ends far apart can be
            // planar within a few tenths (0.15 mm seen on a pillowed ball, 100 mm apart), one
            // groove's two ends are within 0.01 mm.
            if (g > o.long_gap_mm &&
                (rms > o.max_long_join_rms_mm || !Scanned(nodes, e1[0], e2[0], o))) {
              continue;
            }
            // Shorter gaps first, but among gaps longer than long_gap_mm (a shallow crossing's
            // channel, where the two seams' ends lie 5-15 mm apart) only the plane fit decides:
            // a seam's own far end is planar within 0.02 mm, the other seam's end 7 mm nearer
            // is 0.03-0.1 mm off.
            double cost = o.join_rms_weight * rms;
            cost += 0.01 * std::min(g, o.long_gap_mm);
            if (cost < best_cost) {
              best_cost = cost;
              be1 = {c1, t1 == 1};
              be2 = {c2, t2 == 1};
            }
          }
        }
      }
    }
    if (be1.chain < 0) break;
    ++result.joins;
    Chain& a = chains[be1.chain];
    if (be1.chain == be2.chain) {
      a.closed = true;
      continue;
    }
    Chain& b = chains[be2.chain];
    // Orient so that a's tail meets b's head.
    if (!be1.tail) std::reverse(a.nodes.begin(), a.nodes.end());
    if (be2.tail) std::reverse(b.nodes.begin(), b.nodes.end());
    a.nodes.insert(a.nodes.end(), b.nodes.begin(), b.nodes.end());
    b.alive = false;
  }

  for (const Chain& c : chains) {
    if (!c.alive) continue;
    if (static_cast<int>(c.nodes.size()) < o.min_chain_points) {
      ++result.dropped_chains;
      continue;
    }
    NodeChain nc;
    nc.closed = c.closed;
    for (int a : c.nodes) nc.nodes.push_back(active[a]);
    result.curves.push_back(std::move(nc));
  }
  return result;
}

}  // namespace inkcell::planning
