#include "services/planning/core/junctions.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <optional>

#include "Eigen/Dense"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/spatial_grid.h"
#include "services/planning/core/continuation.h"
#include "services/planning/core/floor_profile.h"

namespace inkcell::planning {
namespace {

// The bridge between two ends (each list from the end inwards): points strictly between
// side_a[0] and side_b[0], about `spacing` apart. Empty when the ends cannot be charted.
//
// One polynomial y(x) is fitted to both sides at once in the gap's gnomonic chart, so the curve
// across the gap is held by data on both sides of it instead of by each side's own slope and
// curvature (a quadratic through six noisy points a few centimetres long misjudges curvature
// enough to put an 80 mm bridge a millimetre off). The fit's small misses at the two end points
// are blended out with a quintic smoothstep (zero slope and curvature at both ends), so the
// bridge starts and ends on the path.
std::vector<Eigen::Vector3d> Bridge(const std::vector<Eigen::Vector3d>& side_a,
                                    const std::vector<Eigen::Vector3d>& side_b, double spacing) {
  std::vector<Eigen::Vector3d> out;
  const EndFit fit = FitEnds(side_a, side_b);
  if (!fit.ok) return out;
  const double xa = fit.xa, xb = fit.xb, L = xb - xa;
  std::vector<Eigen::Vector2d> pts;
  for (const auto* side : {&side_a, &side_b}) {
    for (const Eigen::Vector3d& p : *side) pts.push_back(fit.chart.To(p));
  }
  // Degree 4 (5 unknowns) with enough points; x scaled by the gap for conditioning.
  const int deg = std::min(4, static_cast<int>(pts.size()) - 2);
  const double xm = 0.5 * (xa + xb);
  Eigen::MatrixXd A(pts.size(), deg + 1);
  Eigen::VectorXd rhs(pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const double u = (pts[i].x() - xm) / L;
    double pw = 1;
    for (int k = 0; k <= deg; ++k, pw *= u) A(i, k) = pw;
    rhs(i) = pts[i].y();
  }
  const Eigen::VectorXd c = A.colPivHouseholderQr().solve(rhs);
  if (!c.allFinite()) return out;
  auto poly = [&](double x) {
    const double u = (x - xm) / L;
    double y = 0, pw = 1;
    for (int k = 0; k <= deg; ++k, pw *= u) y += c(k) * pw;
    return y;
  };
  const double miss_a = pts.front().y() - poly(xa);
  const double miss_b = pts[side_a.size()].y() - poly(xb);
  const double ra = side_a[0].norm(), rb = side_b[0].norm();
  const double g = (side_b[0] - side_a[0]).norm();
  const int steps = std::max(2, static_cast<int>(std::ceil(g / spacing)));
  for (int k = 1; k < steps; ++k) {
    const double t = static_cast<double>(k) / steps;
    const double s = t * t * t * (10 - 15 * t + 6 * t * t);
    const double y = poly(xa + t * L) + (1 - s) * miss_a + s * miss_b;
    out.push_back(fit.chart.Direction({xa + t * L, y}) * ((1 - t) * ra + t * rb));
  }
  return out;
}

// One step of `step` mm beyond hist[0] along the curve through hist (nearest first): a quadratic
// in a gnomonic chart about hist[0], x along the last direction.
std::optional<Eigen::Vector3d> PredictStep(const std::vector<Eigen::Vector3d>& hist, double step) {
  if (hist.size() < 3) return std::nullopt;
  const Eigen::Vector3d& p0 = hist[0];
  GnomonicChart ch = GnomonicChart::Between(hist[1], p0);
  ch.m = p0.normalized();
  ch.ex = (ch.ex - ch.ex.dot(ch.m) * ch.m).normalized();
  ch.ey = ch.m.cross(ch.ex);
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
  for (const auto& h : hist) {
    if (h.dot(ch.m) <= 0) return std::nullopt;
    const Eigen::Vector2d c = ch.To(h);
    const Eigen::Vector3d x(1, c.x(), c.x() * c.x());
    A += x * x.transpose();
    rhs += x * c.y();
  }
  const Eigen::Vector3d c = A.ldlt().solve(rhs);
  if (!c.allFinite()) return std::nullopt;
  const double r = p0.norm();
  const double x = step / r;
  return ch.Direction({x, c[0] + c[1] * x + c[2] * x * x}) * r;
}

// Distance from q to the polyline through `pts` (open); `nearest` (optional): the point of it
// nearest q.
double DistanceToPolyline(const std::vector<Eigen::Vector3d>& pts, const Eigen::Vector3d& q,
                          Eigen::Vector3d* nearest = nullptr) {
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i + 1 < pts.size(); ++i) {
    const Eigen::Vector3d ab = pts[i + 1] - pts[i];
    const double t = std::clamp((q - pts[i]).dot(ab) / std::max(ab.squaredNorm(), 1e-12), 0.0, 1.0);
    const double d = (pts[i] + t * ab - q).norm();
    if (d < best) {
      best = d;
      if (nearest != nullptr) *nearest = pts[i] + t * ab;
    }
  }
  if (pts.size() == 1) {
    best = (pts[0] - q).norm();
    if (nearest != nullptr) *nearest = pts[0];
  }
  return best;
}

// Removes from `chain` every run of path points with a gap on both sides for which
// `drop(first, last, span, before, after)` holds (chain positions first..last, possibly past the
// end of a closed chain; its length along the chain and the gaps before and after it, mm).
template <typename Pred>
void DropRuns(const std::vector<PathNode>& nodes, NodeChain* chain, const JunctionOptions& o,
              Pred drop_run) {
  const int n = static_cast<int>(chain->nodes.size());
  if (n < 8) return;
  auto P = [&](int i) -> const Eigen::Vector3d& {
    return nodes[chain->nodes[((i % n) + n) % n]].node.point;
  };
  // Runs between gaps: [start, end] index ranges.
  std::vector<int> gap_after;  // i such that P(i) → P(i + 1) is a gap
  const int pairs = chain->closed ? n : n - 1;
  for (int i = 0; i < pairs; ++i) {
    if ((P(i + 1) - P(i)).norm() > o.min_gap_mm) gap_after.push_back(i);
  }
  if (gap_after.size() < 2) return;
  std::vector<char> drop(n, 0);
  bool any = false;
  const int g = static_cast<int>(gap_after.size());
  for (int k = 0; k + 1 < g || (chain->closed && k < g); ++k) {
    const int first = gap_after[k] + 1;
    const int last = k + 1 < g ? gap_after[k + 1] : gap_after[0] + n;
    if (last - first + 1 >= n / 2) continue;
    double span = 0;
    for (int i = first; i < last; ++i) span += (P(i + 1) - P(i)).norm();
    const double before = (P(first) - P(first - 1)).norm(), after = (P(last + 1) - P(last)).norm();
    if (!drop_run(first, last, span, before, after)) continue;
    for (int i = first; i <= last; ++i) drop[((i % n) + n) % n] = 1;
    any = true;
  }
  if (!any) return;
  std::vector<int> kept;
  for (int i = 0; i < n; ++i) {
    if (!drop[i]) kept.push_back(chain->nodes[i]);
  }
  if (kept.size() >= 8) chain->nodes = std::move(kept);
}

// Removes from `chain` every short run of path points with a gap on both sides: where two
// seams cross at a shallow angle, the merged channel's middle is measured as a groove of its own
// for a few millimetres at the crossing; its direction there is neither seam's, and a bridge held
// by it bends (0.6-1.2 mm off at 8 degrees). Without it the whole channel is one bridge, held by
// the two seams' well-measured sides (0.06-0.14 mm over 150 mm).
void DropIslands(const std::vector<PathNode>& nodes, NodeChain* chain, const JunctionOptions& o) {
  DropRuns(nodes, chain, o, [&](int, int, double span, double before, double after) {
    // Short against the gaps around it too: 24 mm of channel middle between two 74 mm gaps.
    return span < std::max(o.island_mm, 0.4 * std::min(before, after));
  });
}

// Removes from `chain` every path point that lies off the curve through its neighbours (two on
// each side, no gap between them) by more than max_node_offset_mm across it: on a flat floor
// the cross-section fit of a single path point now and then settles a wall's way off the centre
// (0.4-0.8 mm on a 0.6 mm flat-floored groove, its neighbours 0.02-0.09 mm), and the spline
// follows it. The worst of a neighbourhood goes first, so one bad point does not take a good
// one with it.
void DropOffsetNodes(const std::vector<PathNode>& nodes, NodeChain* chain,
                     const JunctionOptions& o) {
  for (int pass = 0; pass < 4; ++pass) {
    const int n = static_cast<int>(chain->nodes.size());
    if (n < 8) return;
    auto P = [&](int i) -> const Eigen::Vector3d& {
      return nodes[chain->nodes[((i % n) + n) % n]].node.point;
    };
    std::vector<double> off(n, 0.0);
    for (int i = 0; i < n; ++i) {
      if (!chain->closed && (i < 2 || i + 2 >= n)) continue;
      bool gap = false;
      for (int k = i - 2; k < i + 2 && !gap; ++k) gap = (P(k + 1) - P(k)).norm() > o.min_gap_mm;
      if (gap) continue;
      const GnomonicChart ch = GnomonicChart::Between(P(i - 1), P(i + 1));
      Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
      Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
      for (int k : {i - 2, i - 1, i + 1, i + 2}) {
        const Eigen::Vector2d c = ch.To(P(k));
        const Eigen::Vector3d x(1, c.x(), c.x() * c.x());
        A += x * x.transpose();
        rhs += x * c.y();
      }
      const Eigen::Vector3d c = A.ldlt().solve(rhs);
      const Eigen::Vector2d q = ch.To(P(i));
      const double e = (q.y() - (c[0] + c[1] * q.x() + c[2] * q.x() * q.x())) * P(i).norm();
      if (std::isfinite(e)) off[i] = std::abs(e);
    }
    std::vector<int> kept;
    bool any = false;
    for (int i = 0; i < n; ++i) {
      bool worst = off[i] > o.max_node_offset_mm;
      for (int k = i - 2; k <= i + 2 && worst; ++k) {
        const int j = ((k % n) + n) % n;
        if (k != i && (chain->closed || (k >= 0 && k < n))) worst = off[j] < off[i];
      }
      if (worst) {
        any = true;
        continue;
      }
      kept.push_back(chain->nodes[i]);
    }
    if (!any) return;
    chain->nodes = std::move(kept);
  }
}

// Distance from q to the polyline through `chain`'s nodes (closed chains wrap).
double DistanceToChain(const std::vector<PathNode>& nodes, const NodeChain& chain,
                       const Eigen::Vector3d& q) {
  const int n = static_cast<int>(chain.nodes.size());
  double best = std::numeric_limits<double>::infinity();
  const int segs = chain.closed ? n : n - 1;
  for (int i = 0; i < segs; ++i) {
    const Eigen::Vector3d& a = nodes[chain.nodes[i]].node.point;
    const Eigen::Vector3d& b = nodes[chain.nodes[(i + 1) % n]].node.point;
    const Eigen::Vector3d ab = b - a;
    const double t = std::clamp((q - a).dot(ab) / std::max(ab.squaredNorm(), 1e-12), 0.0, 1.0);
    best = std::min(best, (a + t * ab - q).norm());
  }
  return best;
}

// Drops every short open chain that lies along another curve all the way (within a third of a
// groove width): the merged channel's middle at a shallow crossing, left over when both seams
// have been bridged through it. Inking it would ink that groove twice.
void DropDuplicates(const std::vector<PathNode>& nodes, TopologyResult* top,
                    const JunctionOptions& o) {
  std::vector<char> drop(top->curves.size(), 0);
  for (std::size_t c = 0; c < top->curves.size(); ++c) {
    const NodeChain& chain = top->curves[c];
    if (chain.closed || chain.nodes.size() > 40) continue;
    bool along = true;
    for (int k : chain.nodes) {
      double d = std::numeric_limits<double>::infinity();
      for (std::size_t other = 0; other < top->curves.size() && d > o.groove_width_mm / 3;
           ++other) {
        if (other == c || drop[other] || top->curves[other].nodes.size() < 2) continue;
        d = std::min(d, DistanceToChain(nodes, top->curves[other], nodes[k].node.point));
      }
      if (d > o.groove_width_mm / 3) {
        along = false;
        break;
      }
    }
    if (along) drop[c] = 1;
  }
  std::vector<NodeChain> kept;
  for (std::size_t c = 0; c < top->curves.size(); ++c) {
    if (!drop[c]) kept.push_back(std::move(top->curves[c]));
  }
  top->curves = std::move(kept);
}

// Each side's last path points of the gap after chain position i (nearest the gap first), up to
// the next gap and within the span.
void GapSides(const std::vector<PathNode>& nodes, const NodeChain& chain, int i,
              const JunctionOptions& o, std::vector<Eigen::Vector3d> side[2]) {
  const int n = static_cast<int>(chain.nodes.size());
  auto P = [&](int k) -> const Eigen::Vector3d& {
    return nodes[chain.nodes[((k % n) + n) % n]].node.point;
  };
  for (int sd = 0; sd < 2; ++sd) {
    side[sd].clear();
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
}

// Whether q lies within `reach` of one of the other gaps' bridges where that bridge runs within
// 30° of parallel to `dir`: two seams crossing at a shallow angle are that close only where their
// channels have merged, and a track beyond it follows the merged floor (0.4-0.8 mm off at 8°).
bool NearParallelBridge(const std::vector<std::vector<Eigen::Vector3d>>& bridges, std::size_t own,
                        const Eigen::Vector3d& q, const Eigen::Vector3d& dir, double reach) {
  const Eigen::Vector3d u = dir.normalized();
  for (std::size_t b = 0; b < bridges.size(); ++b) {
    if (b == own) continue;
    const std::vector<Eigen::Vector3d>& pts = bridges[b];
    for (std::size_t i = 0; i + 1 < pts.size(); ++i) {
      const Eigen::Vector3d ab = pts[i + 1] - pts[i];
      const double L2 = ab.squaredNorm();
      if (L2 < 1e-12) continue;
      const double t = std::clamp((q - pts[i]).dot(ab) / L2, 0.0, 1.0);
      if ((pts[i] + t * ab - q).squaredNorm() > reach * reach) continue;
      if (std::abs(ab.dot(u)) > std::cos(30.0 * std::numbers::pi / 180) * std::sqrt(L2)) {
        return true;
      }
    }
  }
  return false;
}

}  // namespace

std::vector<Junction> BridgeJunctions(std::vector<PathNode>* nodes, TopologyResult* top,
                                      const std::vector<Eigen::Vector3f>& groove,
                                      const SpatialGrid* grid, const JunctionOptions& o) {
  struct Gap {
    Eigen::Vector3d middle;
    double length;
  };
  std::vector<Gap> gaps;
  // First every gap's bridge from its two sides alone, so that a track into one gap knows where
  // the other seams run through theirs.
  std::vector<std::vector<Eigen::Vector3d>> initial;
  std::vector<std::size_t> initial_chain;  // the chain each initial bridge belongs to
  auto bridge_all = [&] {
    initial.clear();
    initial_chain.clear();
    for (std::size_t c = 0; c < top->curves.size(); ++c) {
      const NodeChain& chain = top->curves[c];
      const int n = static_cast<int>(chain.nodes.size());
      if (n < 4) continue;
      const int pairs = chain.closed ? n : n - 1;
      for (int i = 0; i < pairs; ++i) {
        const Eigen::Vector3d& a = (*nodes)[chain.nodes[i]].node.point;
        const Eigen::Vector3d& b = (*nodes)[chain.nodes[(i + 1) % n]].node.point;
        if ((b - a).norm() <= o.min_gap_mm) continue;
        std::vector<Eigen::Vector3d> side[2];
        GapSides(*nodes, chain, i, o, side);
        initial.push_back(Bridge(side[0], side[1], o.spacing_mm));
        initial_chain.push_back(c);
      }
    }
  };
  for (NodeChain& chain : top->curves) {
    DropOffsetNodes(*nodes, &chain, o);
    DropIslands(*nodes, &chain, o);
  }
  bridge_all();
  // A run between two gaps that lies along another seam's bridge all the way is the merged
  // channel's middle at a shallow crossing, however long: the two seams are a millimetre or two
  // apart there, one valley, and its middle is neither's centreline (0.45-0.78 mm off a curved
  // seam crossing another at 5 degrees, 10-17 mm from the crossing). Two equal grooves merged
  // into one valley make it mirror-symmetric about their midpoint, which is what a path point
  // measures: this seam lies as far beyond it as the other seam lies before it. Each such node
  // is put there, reflected about the other seam's bridge across the groove.
  std::vector<std::pair<int, Eigen::Vector3d>> reflected;
  for (std::size_t c = 0; c < top->curves.size(); ++c) {
    NodeChain& chain = top->curves[c];
    const int n = static_cast<int>(chain.nodes.size());
    DropRuns(*nodes, &chain, o, [&](int first, int last, double, double, double) {
      std::vector<std::pair<int, Eigen::Vector3d>> run;
      for (int i = first; i <= last; ++i) {
        const int k = chain.nodes[((i % n) + n) % n];
        const Eigen::Vector3d& q = (*nodes)[k].node.point;
        double best = o.shared_mm;
        Eigen::Vector3d other = q;
        for (std::size_t b = 0; b < initial.size(); ++b) {
          if (initial_chain[b] == c) continue;
          Eigen::Vector3d x = q;
          const double d = DistanceToPolyline(initial[b], q, &x);
          if (d < best) best = d, other = x;
        }
        if (!(best < o.shared_mm)) return false;
        // Across the groove only: the tangent-plane part of q − other, at q's radius.
        const Eigen::Vector3d u = q.normalized();
        const Eigen::Vector3d v = (q - other) - (q - other).dot(u) * u;
        run.push_back({k, (q + v).normalized() * q.norm()});
      }
      reflected.insert(reflected.end(), run.begin(), run.end());
      return false;
    });
  }
  for (const auto& [k, q] : reflected) {
    (*nodes)[k].node.point = q;
    (*nodes)[k].bottom_radius_mm = q.norm();
  }
  if (!reflected.empty()) bridge_all();
  std::size_t gap_index = 0;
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
      std::vector<Eigen::Vector3d> side[2];
      GapSides(*nodes, chain, i, o, side);
      const std::size_t own = gap_index++;
      std::vector<Eigen::Vector3d> pts = initial[own];
      if (pts.empty()) continue;
      // Measure what can be measured: from each side, track the groove into the gap — predict
      // a step ahead from the last measured points (direction and curvature), put the
      // prediction on the floor it finds there — until the floor is no longer its own (the
      // channels have merged). The rest of the gap is bridged from the tracked points, shorter.
      if (grid != nullptr) {
        std::vector<Eigen::Vector3d> run[2];
        for (int sd = 0; sd < 2; ++sd) {
          std::vector<Eigen::Vector3d> hist = side[sd];  // nearest the gap first
          const Eigen::Vector3d target = sd == 0 ? b : a;
          int misses = 0;
          while ((hist[0] - target).norm() > (2.0 + misses) * o.spacing_mm) {
            const std::optional<Eigen::Vector3d> next =
                PredictStep(hist, (1 + misses) * o.spacing_mm);
            // A track that no longer closes in on the far end has left its groove.
            if (!next || (*next - target).norm() >= (hist[0] - target).norm()) break;
            if (!run[1 - sd].empty() && (*next - run[1 - sd].back()).norm() < o.spacing_mm) break;
            double neighbour = 0;
            const std::optional<Eigen::Vector3d> snap =
                FindOwnFloor(*next, *next - hist[0], groove, *grid, o.groove_width_mm,
                             (1 + misses) * o.max_snap_mm, &neighbour);
            // The other groove of a merged channel this close: the two valleys are about to
            // become one, and a floor found farther in is no longer this groove's own.
            if (snap && neighbour < o.min_separation * o.groove_width_mm) break;
            // A track corrects the bridge fitted to both sides (0.6 mm off at worst on the
            // classic balls); one that leaves it farther has jumped onto another groove.
            if (snap && DistanceToPolyline(pts, *snap) > o.max_departure * o.groove_width_mm) {
              break;
            }
            // Where another seam's bridge runs alongside this close, the channels have merged
            // (one valley, no neighbour to see): the floor found is no longer this groove's own.
            if (snap && NearParallelBridge(initial, own, *snap, *snap - hist[0],
                                           o.min_separation * o.groove_width_mm)) {
              break;
            }
            // One noisy cross-section does not end the track: look a step farther, up to
            // track_misses times (more, and a track can jump to the other groove's floor).
            if (!snap) {
              if (++misses > o.track_misses) break;
              continue;
            }
            misses = 0;
            run[sd].push_back(*snap);
            hist.insert(hist.begin(), *snap);
            if (hist.size() > static_cast<std::size_t>(o.side_points)) hist.pop_back();
          }
        }
        // Each side's measured points, nearest the gap first: the tracked floors, then the path.
        auto tracked_side = [&](int sd) {
          std::vector<Eigen::Vector3d> s(run[sd].rbegin(), run[sd].rend());
          s.insert(s.end(), side[sd].begin(), side[sd].end());
          return s;
        };
        // A track's last floor is judged against the curve the rest holds across the gap (its
        // own earlier floors and path, and the other side): it is dropped where it lies farther
        // than max_node_offset_mm from that curve while the floor before it lies within half of
        // that of the curve held without both, i.e. where the floor jumps off a curve that fits
        // the track up to it. On a faceted ball a curved seam's track into its tangent junction
        // ended on a floor 0.40 mm off the centre towards the equator (0.34 mm off that curve,
        // the floor before it 0.08), and the bridge started from it. Where the curve itself
        // misses the track (88 mm left of a shallow crossing's merged channel: the last floor
        // 0.28 mm off it, the one before 0.25), the floor stays: dropped, it put the seam 0.25 mm
        // off where it had been 0.05.
        auto end_offset = [&](int sd, double* off) {
          const Eigen::Vector3d end = run[sd].back();
          run[sd].pop_back();
          std::vector<Eigen::Vector3d> s[2] = {tracked_side(0), tracked_side(1)};
          std::vector<Eigen::Vector3d> held = Bridge(s[0], s[1], o.spacing_mm);
          run[sd].push_back(end);
          if (held.empty()) return false;
          held.insert(held.begin(), s[0][0]);
          held.push_back(s[1][0]);
          *off = DistanceToPolyline(held, end);
          return true;
        };
        for (int sd = 0; sd < 2; ++sd) {
          double off = 0, before = 0;
          if (run[sd].size() < 2 || !end_offset(sd, &off) || !(off > o.max_node_offset_mm)) {
            continue;
          }
          const Eigen::Vector3d end = run[sd].back();
          run[sd].pop_back();
          if (!end_offset(sd, &before) || !(before <= 0.5 * o.max_node_offset_mm))
            run[sd].push_back(end);
        }
        if (!run[0].empty() || !run[1].empty()) {
          std::vector<Eigen::Vector3d> sa = tracked_side(0), sb = tracked_side(1);
          std::vector<Eigen::Vector3d> middle;
          if ((sb[0] - sa[0]).norm() > o.spacing_mm) middle = Bridge(sa, sb, o.spacing_mm);
          std::vector<Eigen::Vector3d> all = run[0];
          all.insert(all.end(), middle.begin(), middle.end());
          all.insert(all.end(), run[1].rbegin(), run[1].rend());
          pts = std::move(all);
        }
      }
      Eigen::Vector3d last = a;
      for (const Eigen::Vector3d& q : pts) {
        PathNode pn;
        pn.node.point = q;
        pn.node.centroid = q;
        pn.node.layer = -1;
        pn.node.bridged = true;
        pn.bottom_radius_mm = q.norm();
        pn.tangent = (q - last).normalized();
        last = q;
        nodes->push_back(pn);
        out.push_back(static_cast<int>(nodes->size()) - 1);
      }
      gaps.push_back({(a + b) / 2, g});
    }
    chain.nodes = std::move(out);
  }

  DropDuplicates(*nodes, top, o);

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
            ? absl::StrCat(
                  "1 groove bridged over a gap of ", ls,
                  " mm (scan hole or merged channel) on a smooth curve fitted to both sides")
            : absl::StrCat(junctions[j].grooves,
                           " grooves followed through on their own centrelines "
                           "(bridges of ",
                           ls, " mm)");
  }
  return junctions;
}

}  // namespace inkcell::planning
