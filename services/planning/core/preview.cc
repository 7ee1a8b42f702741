#include "services/planning/core/preview.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <string>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/string_view.h"
#include "common/status_macros.h"

namespace inkcell::planning {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

// Layout of the image around the map, pixels.
constexpr int kMarginLeft = 92;    // θ tick labels
constexpr int kMarginTop = 80;     // title, θ axis caption
constexpr int kMarginBottom = 76;  // φ tick labels and caption
constexpr int kLegendGap = 28;     // between the map and the legend
constexpr int kLegendWidth = 440;  // legend column
constexpr int kMarginRight = 16;
constexpr int kMinPanelHeight = 600;  // the legend needs this much even beside a small map

// Colours.
constexpr Rgb kBackground{28, 30, 34};
constexpr Rgb kText{235, 235, 235};
constexpr Rgb kDimText{170, 172, 178};
constexpr Rgb kBlack{0, 0, 0};
constexpr Rgb kWhite{255, 255, 255};
constexpr Rgb kHoleA{86, 86, 90};
constexpr Rgb kHoleB{104, 104, 108};
constexpr Rgb kCrossingNode{255, 70, 70};
constexpr Rgb kSplitNode{255, 200, 0};
constexpr Rgb kFrame{150, 150, 156};

constexpr int kTextScale = 2;
constexpr double kLayerAlpha = 0.18;  // opacity of the layer boundary lines
constexpr double kArrowSpacingMm = 60.0;
constexpr double kJunctionRadius = 6.0;  // pixels
constexpr double kGapRingRadius = 9.0;   // pixels: larger than a curve's end cap

std::string Fmt(const char* format, double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), format, v);
  return buf;
}

// `text` cut to at most `max_chars` characters (bytes: the texts are ASCII), "..." marking a cut.
std::string Truncate(absl::string_view text, int max_chars) {
  if (max_chars <= 0) return "";
  if (static_cast<int>(text.size()) <= max_chars) return std::string(text);
  if (max_chars <= 3) return std::string(text.substr(0, max_chars));
  return absl::StrCat(text.substr(0, max_chars - 3), "...");
}

// Angles of a direction in frame B: θ from +X, φ about X from +Y towards +Z, degrees.
struct Angles {
  double theta_deg, phi_deg;
};
Angles AnglesOf(const Eigen::Vector3d& p) {
  const double rho = std::hypot(p.y(), p.z());
  return Angles{std::atan2(rho, p.x()) / kDeg, std::atan2(p.z(), p.y()) / kDeg};
}

// Within this many degrees of a pole, azimuth is so stretched on the map (1 / sin θ ≥ 19×) that a
// curve passing near the pole would be drawn as a long line along the map's top or bottom edge.
// Paths are not drawn inside these caps; where they enter or leave one they are drawn straight to
// the edge, which is how a line over the pole looks on this map.
constexpr double kPolarCapDeg = 3.0;

// A point projected onto the map. `cap` is −1 inside the +X polar cap (top), +1 inside the −X cap
// (bottom), 0 elsewhere; `axis` when the point is (numerically) on the X axis, where φ means
// nothing.
struct MapPoint {
  double x, y, theta_deg;
  int cap;
  bool axis;
};

MapPoint Project(const PreviewLayout& layout, const Eigen::Vector3d& p) {
  const Eigen::Vector2d px = layout.MapPixel(p);
  const double theta = AnglesOf(p).theta_deg;
  const int cap = theta < kPolarCapDeg ? -1 : theta > 180.0 - kPolarCapDeg ? 1 : 0;
  const bool axis = std::hypot(p.y(), p.z()) <= 1e-9 * std::max(1.0, p.norm());
  return MapPoint{px.x(), px.y(), theta, cap, axis};
}

// The projection of points[i] of a polyline; inside a polar cap, with the azimuth of the nearest
// point outside it in direction `step` (+1 forward, −1 backward), so a curve starting at a pole is
// marked where it leaves the pole.
MapPoint ProjectAlong(const PreviewLayout& layout, const std::vector<Eigen::Vector3d>& points,
                      std::size_t i, int step) {
  MapPoint p = Project(layout, points[i]);
  for (std::size_t k = 1; p.cap != 0 && k < points.size(); ++k) {
    const std::size_t j = step > 0 ? i + k : i - k;
    if (j >= points.size()) break;
    const MapPoint q = Project(layout, points[j]);
    if (q.cap == 0) {
      p.x = q.x;
      break;
    }
  }
  return p;
}

// Calls fn(x0, y0, x1, y1) for the piece a → b, the short way round in φ (leaving the map across
// the φ = ±180° seam if need be: the caller draws each piece also one map width to either side, see
// kCopyShifts).
template <typename Fn>
void EmitSegment(const MapPoint& a, const MapPoint& b, const PreviewLayout& layout, Fn&& fn) {
  const double w = layout.map_width;
  double ax = a.x, bx = b.x;
  if (a.axis && !b.axis) ax = bx;
  if (b.axis && !a.axis) bx = ax;
  const double dx = bx - ax;
  const double wrapped = dx - w * std::round(dx / w);
  fn(ax, a.y, ax + wrapped, b.y);
}

// A vertical piece from `p` to the map edge of its polar cap.
template <typename Fn>
void EmitSpike(const MapPoint& p, const PreviewLayout& layout, Fn&& fn) {
  fn(p.x, p.y, p.x, p.cap < 0 ? -1.0 : static_cast<double>(layout.map_height));
}

// Map pieces are drawn three times, shifted by these multiples of the map width, so what leaves
// one edge (a thick line on φ = 180°, a segment across the seam) reappears at the other; the map
// clips the rest.
constexpr std::array<int, 3> kCopyShifts = {-1, 0, 1};

// Calls fn(x0, y0, x1, y1) for the map pieces of a polyline (closing it if `closed`): segments
// longer than 1° of arc are subdivided so long chords (transitions) follow their projection, and
// the polar caps are handled as described at kPolarCapDeg.
template <typename Fn>
void EmitPath(const std::vector<Eigen::Vector3d>& points, bool closed, const PreviewLayout& layout,
              Fn&& fn) {
  if (points.size() < 2) return;
  const std::size_t n = points.size();
  // A closed path starts at a point outside the caps (if it has one), so a pass over a pole is not
  // cut in two by the start.
  std::size_t first = 0;
  if (closed) {
    while (first < n && Project(layout, points[first]).cap != 0) ++first;
    if (first == n) first = 0;
  }
  std::vector<MapPoint> seq;
  seq.push_back(Project(layout, points[first]));
  const std::size_t segments = closed ? n : n - 1;
  for (std::size_t s = 0; s < segments; ++s) {
    const Eigen::Vector3d& p = points[(first + s) % n];
    const Eigen::Vector3d& q = points[(first + s + 1) % n];
    const double np = p.norm(), nq = q.norm();
    if (!(np > 0) || !(nq > 0)) continue;
    const double angle = std::acos(std::clamp(p.dot(q) / (np * nq), -1.0, 1.0));
    const int steps = std::clamp(static_cast<int>(std::ceil(angle / kDeg)), 1, 360);
    for (int k = 1; k <= steps; ++k) {
      const Eigen::Vector3d r = p + (q - p) * (static_cast<double>(k) / steps);
      if (r.norm() < 1e-9) continue;  // a chord through the centre: skip its midpoint
      seq.push_back(Project(layout, r));
    }
  }
  for (std::size_t i = 1; i < seq.size(); ++i) {
    MapPoint a = seq[i - 1], b = seq[i];
    if (a.cap != 0 && a.cap == b.cap) continue;  // inside a cap
    if (a.cap != 0) {  // leaving a cap: from the edge down to the first point outside
      if (b.cap == 0) {
        a.x = b.x;
        EmitSpike(a, layout, fn);
      }
      EmitSegment(a, b, layout, fn);
      continue;
    }
    if (b.cap != 0) {  // entering a cap: to its first point, then straight to the edge
      b.x = a.x;
      EmitSegment(a, b, layout, fn);
      EmitSpike(b, layout, fn);
      continue;
    }
    EmitSegment(a, b, layout, fn);
  }
}

absl::Status CheckFinite(const Eigen::Vector3d& p, absl::string_view what) {
  if (p.allFinite()) return absl::OkStatus();
  return absl::InvalidArgumentError(
      absl::StrCat(what, " is not finite: (", p.x(), ", ", p.y(), ", ", p.z(), ")"));
}

absl::Status CheckInput(const PreviewInput& in) {
  if (!std::isfinite(in.radius_mm) || in.radius_mm <= 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("radius_mm: must be a positive finite number, got ", in.radius_mm));
  }
  for (std::size_t i = 0; i < in.cloud_B.size(); ++i) {
    INKCELL_RETURN_IF_ERROR(
        CheckFinite(in.cloud_B[i].cast<double>(), absl::StrCat("cloud_B[", i, "]")));
  }
  for (std::size_t c = 0; c < in.curves.size(); ++c) {
    for (std::size_t i = 0; i < in.curves[c].points.size(); ++i) {
      INKCELL_RETURN_IF_ERROR(
          CheckFinite(in.curves[c].points[i],
                      absl::StrCat("curves[", c, "] ('", in.curves[c].name, "') points[", i, "]")));
    }
  }
  for (std::size_t t = 0; t < in.transitions.size(); ++t) {
    for (std::size_t i = 0; i < in.transitions[t].points.size(); ++i) {
      INKCELL_RETURN_IF_ERROR(CheckFinite(in.transitions[t].points[i],
                                          absl::StrCat("transitions[", t, "].points[", i, "]")));
    }
  }
  for (std::size_t i = 0; i < in.nodes.size(); ++i) {
    INKCELL_RETURN_IF_ERROR(CheckFinite(in.nodes[i].point, absl::StrCat("nodes[", i, "].point")));
  }
  for (std::size_t i = 0; i < in.uncovered.size(); ++i) {
    const UncoveredStretch& u = in.uncovered[i];
    for (const auto& [p, name] :
         {std::pair{&u.start, "start"}, std::pair{&u.centre, "centre"}, std::pair{&u.end, "end"}}) {
      INKCELL_RETURN_IF_ERROR(CheckFinite(*p, absl::StrCat("uncovered[", i, "].", name)));
    }
  }
  for (std::size_t i = 0; i < in.junctions.size(); ++i) {
    INKCELL_RETURN_IF_ERROR(
        CheckFinite(in.junctions[i].position, absl::StrCat("junctions[", i, "].position")));
  }
  return absl::OkStatus();
}

// The depth map: each map pixel gets the Gaussian-weighted mean of R − ‖p‖ over the scan points
// within a splat radius of it on the sphere (the radius follows the cloud's mean spacing, so the
// voxel-centroid cloud leaves no pinholes, also near the poles where a pixel is narrow), then
// small gaps are closed from their neighbours; what remains empty is a scan hole and is hatched.
Image RenderDepthMap(const PreviewInput& in, const PreviewOptions& options) {
  const int w = options.width, h = options.height;
  const double r = in.radius_mm;
  std::vector<double> cos_phi(w), sin_phi(w), cos_theta(h), sin_theta(h);
  for (int c = 0; c < w; ++c) {
    const double phi = (-180.0 + (c + 0.5) * 360.0 / w) * kDeg;
    cos_phi[c] = std::cos(phi);
    sin_phi[c] = std::sin(phi);
  }
  for (int row = 0; row < h; ++row) {
    const double theta = (row + 0.5) * 180.0 / h * kDeg;
    cos_theta[row] = std::cos(theta);
    sin_theta[row] = std::sin(theta);
  }

  // Splat radius: 1.5 × the mean point spacing the cloud would have over the whole sphere (the
  // real spacing where there are points is no larger), at least 1.5 pixels at the equator.
  const double n = static_cast<double>(std::max<std::size_t>(in.cloud_B.size(), 1));
  const double spacing = std::clamp(std::sqrt(4 * kPi * r * r / n), 0.3, 8.0);
  const double pixel_mm = 2 * kPi * r / w;
  const double splat = std::max(1.5 * spacing, 1.5 * pixel_mm);
  const double sigma2 = (splat / 2) * (splat / 2);
  const double alpha = std::min(splat / r, kPi);  // angular splat radius
  const double cos_alpha = std::cos(alpha);

  std::vector<float> sum_w(static_cast<std::size_t>(w) * h, 0.0f);
  std::vector<float> sum_wd(sum_w.size(), 0.0f);
  for (const Eigen::Vector3f& pf : in.cloud_B) {
    const Eigen::Vector3d p = pf.cast<double>();
    const double norm = p.norm();
    if (!(norm > 1e-9)) continue;
    const Eigen::Vector3d u = p / norm;
    const double depth = r - norm;
    const Angles a = AnglesOf(u);
    const double theta = a.theta_deg * kDeg, phi = a.phi_deg * kDeg;
    const double ct = std::cos(theta), st = std::sin(theta);
    const int row0 = std::max(0, static_cast<int>(std::floor((theta - alpha) / kPi * h - 0.5)));
    const int row1 = std::min(h - 1, static_cast<int>(std::ceil((theta + alpha) / kPi * h - 0.5)));
    for (int row = row0; row <= row1; ++row) {
      // Columns whose direction is within α of u: cos Δφ ≥ q.
      const double denom = st * sin_theta[row];
      int c0 = 0, c1 = w - 1;
      bool full = false;
      if (denom < 1e-12) {
        if (ct * cos_theta[row] < cos_alpha) continue;
        full = true;
      } else {
        const double q = (cos_alpha - ct * cos_theta[row]) / denom;
        if (q > 1) continue;
        if (q <= -1) {
          full = true;
        } else {
          const double dphi = std::acos(q);
          const double x0 = (phi - dphi + kPi) / (2 * kPi) * w - 0.5;
          const double x1 = (phi + dphi + kPi) / (2 * kPi) * w - 0.5;
          if (x1 - x0 >= w - 1) {
            full = true;
          } else {
            c0 = static_cast<int>(std::floor(x0));
            c1 = static_cast<int>(std::ceil(x1));
          }
        }
      }
      if (full) c0 = 0, c1 = w - 1;
      for (int cc = c0; cc <= c1; ++cc) {
        const int c = ((cc % w) + w) % w;
        const double dot =
            u.x() * cos_theta[row] + sin_theta[row] * (u.y() * cos_phi[c] + u.z() * sin_phi[c]);
        const double chord2 = 2 * (1 - dot) * r * r;
        if (chord2 > splat * splat) continue;
        const double weight = std::exp(-chord2 / (2 * sigma2));
        const std::size_t i = static_cast<std::size_t>(row) * w + c;
        sum_w[i] += static_cast<float>(weight);
        sum_wd[i] += static_cast<float>(weight * depth);
      }
    }
  }

  // Depth per pixel; NaN = no data. Then close small gaps (≤ 3 pixels) from ≥ 3 filled neighbours.
  std::vector<double> depth(sum_w.size(), std::nan(""));
  for (std::size_t i = 0; i < depth.size(); ++i) {
    if (sum_w[i] > 1e-6f) depth[i] = sum_wd[i] / sum_w[i];
  }
  std::vector<std::size_t> empty;
  for (std::size_t i = 0; i < depth.size(); ++i) {
    if (std::isnan(depth[i])) empty.push_back(i);
  }
  if (empty.size() == depth.size()) empty.clear();  // no data at all: nothing to fill from
  for (int pass = 0; pass < 3 && !empty.empty(); ++pass) {
    std::vector<std::pair<std::size_t, double>> filled;
    std::vector<std::size_t> still_empty;
    for (std::size_t i : empty) {
      const int row = static_cast<int>(i / w), c = static_cast<int>(i % w);
      double sum = 0;
      int count = 0;
      for (int dy = -1; dy <= 1; ++dy) {
        const int yy = row + dy;
        if (yy < 0 || yy >= h) continue;
        for (int dx = -1; dx <= 1; ++dx) {
          const int xx = (c + dx + w) % w;
          const double d = depth[static_cast<std::size_t>(yy) * w + xx];
          if (!std::isnan(d)) sum += d, ++count;
        }
      }
      if (count >= 3) {
        filled.emplace_back(i, sum / count);
      } else {
        still_empty.push_back(i);
      }
    }
    for (const auto& [i, d] : filled) depth[i] = d;
    empty = std::move(still_empty);
  }

  Image map = MakeImage(w, h);
  for (int row = 0; row < h; ++row) {
    for (int c = 0; c < w; ++c) {
      const double d = depth[static_cast<std::size_t>(row) * w + c];
      Rgb color;
      if (std::isnan(d)) {
        color = ((c + row) / 6) % 2 == 0 ? kHoleA : kHoleB;
      } else {
        color = MapColor(1.0 - d / options.depth_range_mm, Colormap::kParula);
      }
      SetPixel(map, c, row, color);
    }
  }
  return map;
}

// Cumulative arc length along a polyline (closing edge included when closed): s[i] at point i,
// s[n] = total for closed curves.
std::vector<double> ArcLengths(const std::vector<Eigen::Vector3d>& points, bool closed) {
  std::vector<double> s(1, 0.0);
  for (std::size_t i = 1; i < points.size(); ++i) {
    s.push_back(s.back() + (points[i] - points[i - 1]).norm());
  }
  if (closed && points.size() > 1) s.push_back(s.back() + (points.front() - points.back()).norm());
  return s;
}

// The point at arc length `t` (clamped; closed curves wrap).
Eigen::Vector3d PointAt(const std::vector<Eigen::Vector3d>& points, const std::vector<double>& s,
                        bool closed, double t) {
  const double total = s.back();
  if (closed && total > 0) t = std::fmod(std::fmod(t, total) + total, total);
  t = std::clamp(t, 0.0, total);
  const std::size_t k =
      std::min<std::size_t>(std::upper_bound(s.begin(), s.end(), t) - s.begin(), s.size() - 1);
  const std::size_t i = k == 0 ? 0 : k - 1;
  const Eigen::Vector3d& a = points[i % points.size()];
  const Eigen::Vector3d& b = points[(i + 1) % points.size()];
  const double len = s[i + 1 < s.size() ? i + 1 : i] - s[i];
  const double u = len > 0 ? (t - s[i]) / len : 0.0;
  return a + (b - a) * u;
}

// Arrowheads along a curve every kArrowSpacingMm (the first half a spacing from the start), or one
// at the middle of a shorter curve, pointing in the ink direction.
void DrawArrows(Image& map, const PreviewLayout& layout, const InkCurve& curve, Rgb color,
                double thickness) {
  if (curve.points.size() < 2) return;
  const std::vector<double> s = ArcLengths(curve.points, curve.closed);
  const double total = s.back();
  if (!(total > 0)) return;
  std::vector<double> at;
  if (total < kArrowSpacingMm) {
    at.push_back(total / 2);
  } else {
    for (double t = kArrowSpacingMm / 2; t < total - 10; t += kArrowSpacingMm) at.push_back(t);
  }
  const double len = 4.2 * thickness, width = 3.6 * thickness;
  const double w = layout.map_width;
  for (double t : at) {
    const MapPoint a = Project(layout, PointAt(curve.points, s, curve.closed, t - 2));
    const MapPoint b = Project(layout, PointAt(curve.points, s, curve.closed, t + 2));
    const MapPoint m = Project(layout, PointAt(curve.points, s, curve.closed, t));
    if (a.cap != 0 || b.cap != 0 || m.cap != 0) continue;
    double dx = b.x - a.x;
    dx -= w * std::round(dx / w);
    if (std::abs(dx) > w / 8) continue;  // near a pole the direction is meaningless
    const double dy = b.y - a.y;
    const double norm = std::hypot(dx, dy);
    if (!(norm > 1e-9)) continue;
    const double ux = dx / norm, uy = dy / norm;
    for (int k : kCopyShifts) {  // the copies show an arrow cut by the seam
      const double shift = k * w;
      const double tip_x = m.x + shift + ux * len / 2, tip_y = m.y + uy * len / 2;
      DrawArrowHead(map, tip_x + ux * 2.5, tip_y + uy * 2.5, ux, uy, len + 5, width + 5, kBlack);
      DrawArrowHead(map, tip_x, tip_y, ux, uy, len, width, color);
    }
  }
}

// The ink order numbers at the curve starts, moved aside (with a leader line) when they would
// cover an earlier one.
void DrawStartMarkers(Image& map, const PreviewLayout& layout, const std::vector<InkCurve>& curves,
                      double thickness) {
  std::vector<Eigen::Vector2d> placed;
  for (std::size_t c = 0; c < curves.size(); ++c) {
    if (curves[c].points.empty()) continue;
    const std::string label = absl::StrCat(c + 1);
    const double radius = std::max(2.4 * thickness, TextWidth(label, kTextScale) / 2.0 + 5);
    const MapPoint start = ProjectAlong(layout, curves[c].points, 0, +1);
    const Eigen::Vector2d anchor(start.x, start.y);
    auto inside = [&](const Eigen::Vector2d& p) {
      return Eigen::Vector2d(std::clamp(p.x(), radius + 1, layout.map_width - radius - 2),
                             std::clamp(p.y(), radius + 1, layout.map_height - radius - 2));
    };
    auto free = [&](const Eigen::Vector2d& p) {
      for (const Eigen::Vector2d& q : placed) {
        if ((p - q).norm() < 2 * radius + 3) return false;
      }
      return true;
    };
    Eigen::Vector2d centre = inside(anchor);
    for (int ring = 1; ring <= 4 && !free(centre); ++ring) {
      for (int k = 0; k < 8; ++k) {
        const double angle = (-45.0 - 45.0 * k) * kDeg;  // up-right first
        const Eigen::Vector2d candidate = inside(
            anchor + (2.2 * radius * ring) * Eigen::Vector2d(std::cos(angle), std::sin(angle)));
        if (free(candidate)) {
          centre = candidate;
          break;
        }
      }
    }
    if ((centre - anchor).norm() > radius) {
      DrawLine(map, anchor.x(), anchor.y(), centre.x(), centre.y(), kBlack, 4);
      DrawLine(map, anchor.x(), anchor.y(), centre.x(), centre.y(), kWhite, 2);
      FillCircle(map, anchor.x(), anchor.y(), thickness * 0.9, kWhite);
    }
    const Rgb color = PreviewCurveColor(c);
    FillCircle(map, centre.x(), centre.y(), radius + 2, kBlack);
    FillCircle(map, centre.x(), centre.y(), radius, color);
    const double luma = 0.2126 * color.r + 0.7152 * color.g + 0.0722 * color.b;
    const Rgb ink = luma > 140 ? kBlack : kWhite;
    DrawText(map, static_cast<int>(std::lround(centre.x() - TextWidth(label, kTextScale) / 2.0)),
             static_cast<int>(std::lround(centre.y() - TextHeight(kTextScale) / 2.0)), label, ink,
             kTextScale);
    placed.push_back(centre);
  }
}

// Uncovered stretches over everything but the arrows and order numbers: a thick red line from
// start through centre to end (through the centre, so a stretch bending along its groove is not
// drawn as a chord), on a black outline; a zero-length gap — a groove end facing nothing — is a
// red ring around that end.
void DrawUncovered(Image& map, const PreviewLayout& layout,
                   const std::vector<UncoveredStretch>& uncovered, double thickness) {
  const int w = layout.map_width;
  const double width = thickness + 2;
  for (const UncoveredStretch& u : uncovered) {
    if (u.kind == "gap" && u.length_mm == 0) {
      const MapPoint p = Project(layout, u.start);
      for (int k : kCopyShifts) {
        DrawCircle(map, p.x + k * w, p.y, kGapRingRadius, kBlack, width + 3);
        DrawCircle(map, p.x + k * w, p.y, kGapRingRadius, kPreviewUncoveredColor, width);
      }
      continue;
    }
    const std::vector<Eigen::Vector3d> path = {u.start, u.centre, u.end};
    for (const auto& [line_color, line_width] :
         {std::pair{kBlack, width + 3}, std::pair{kPreviewUncoveredColor, width}}) {
      EmitPath(path, false, layout, [&](double x0, double y0, double x1, double y1) {
        for (int k : kCopyShifts) {
          DrawLine(map, x0 + k * w, y0, x1 + k * w, y1, line_color, line_width);
        }
      });
    }
  }
}

void DrawOverlays(Image& map, const PreviewLayout& layout, const PreviewInput& in,
                  const PreviewOptions& options) {
  const int w = layout.map_width, h = layout.map_height;
  // Grid every 30°, layer boundaries.
  for (int phi = -150; phi <= 150; phi += 30) {
    const double x = (phi + 180.0) / 360.0 * w - 0.5;
    DrawLine(map, x, 0, x, h - 1, kBlack, 1, true, phi == 0 ? 0.5 : 0.3);
  }
  for (int theta = 30; theta <= 150; theta += 30) {
    const double y = theta / 180.0 * h - 0.5;
    DrawLine(map, 0, y, w - 1, y, kBlack, 1, true, theta == 90 ? 0.5 : 0.3);
  }
  if (options.draw_layers) {
    for (int k = 1; k * options.layer_step_deg < 180.0 - 1e-9; ++k) {
      const double y = k * options.layer_step_deg / 180.0 * h - 0.5;
      DrawLine(map, 0, y, w - 1, y, kBlack, 1, true, kLayerAlpha);
    }
  }

  const double thickness = std::clamp(w / 288.0, 3.0, 8.0);
  for (std::size_t c = 0; c < in.curves.size(); ++c) {
    const InkCurve& curve = in.curves[c];
    const Rgb color = PreviewCurveColor(c);
    for (const auto& [line_color, line_width] :
         {std::pair{kBlack, thickness + 3}, std::pair{color, thickness}}) {
      EmitPath(curve.points, curve.closed, layout, [&](double x0, double y0, double x1, double y1) {
        for (int k : kCopyShifts) {
          DrawLine(map, x0 + k * w, y0, x1 + k * w, y1, line_color, line_width);
        }
      });
    }
    if (!curve.closed && curve.points.size() >= 2) {  // an open curve's end: a square cap
      const MapPoint end = ProjectAlong(layout, curve.points, curve.points.size() - 1, -1);
      const int half = static_cast<int>(std::lround(thickness));
      const int ey = static_cast<int>(std::lround(end.y));
      for (int k : kCopyShifts) {
        const int shift = k * w;
        const int ex = static_cast<int>(std::lround(end.x)) + shift;
        FillRect(map, ex - half - 2, ey - half - 2, 2 * half + 5, 2 * half + 5, kBlack);
        FillRect(map, ex - half, ey - half, 2 * half + 1, 2 * half + 1, color);
      }
    }
  }
  for (const Transition& t : in.transitions) {
    // Dashed, on a dashed black shadow; the dash pattern runs on along the whole transition.
    for (const auto& [line_color, line_width] : {std::pair{kBlack, 4.0}, std::pair{kWhite, 2.0}}) {
      double phase = 0;
      EmitPath(t.points, false, layout, [&](double x0, double y0, double x1, double y1) {
        double next = phase;
        for (int k : kCopyShifts) {
          next = DrawDashedLine(map, x0 + k * w, y0, x1 + k * w, y1, line_color, line_width, 10, 7,
                                phase);
        }
        phase = next;
      });
    }
  }
  for (const LayerNode& node : in.nodes) {
    const MapPoint p = Project(layout, node.point);
    const Rgb fill = node.crossing ? kCrossingNode : node.split ? kSplitNode : kWhite;
    for (int k : kCopyShifts) {
      const int shift = k * w;
      FillCircle(map, p.x + shift, p.y, 3.2, kBlack);
      FillCircle(map, p.x + shift, p.y, 2.0, fill);
    }
  }
  DrawUncovered(map, layout, in.uncovered, thickness);
  for (const Junction& j : in.junctions) {
    const MapPoint p = Project(layout, j.position);
    for (int k : kCopyShifts) {
      DrawCircle(map, p.x + k * w, p.y, kJunctionRadius, kBlack, 3.5);
      DrawCircle(map, p.x + k * w, p.y, kJunctionRadius, kWhite, 1.6);
    }
  }
  for (std::size_t c = 0; c < in.curves.size(); ++c) {
    DrawArrows(map, layout, in.curves[c], PreviewCurveColor(c), thickness);
  }
  DrawStartMarkers(map, layout, in.curves, thickness);
}

// Tick labels, captions and the frame around the map.
void DrawAxes(Image& image, const PreviewLayout& layout) {
  const int mx = layout.map_x, my = layout.map_y, w = layout.map_width, h = layout.map_height;
  const int s = kTextScale;
  DrawLine(image, mx - 1, my - 1, mx + w, my - 1, kFrame, 1, false);
  DrawLine(image, mx - 1, my + h, mx + w, my + h, kFrame, 1, false);
  DrawLine(image, mx - 1, my - 1, mx - 1, my + h, kFrame, 1, false);
  DrawLine(image, mx + w, my - 1, mx + w, my + h, kFrame, 1, false);
  const int phi_label_step = w >= 720 ? 30 : 60;
  for (int phi = -180; phi <= 180; phi += 30) {
    const int x = mx + static_cast<int>(std::lround((phi + 180.0) / 360.0 * w - 0.5));
    DrawLine(image, x, my + h + 1, x, my + h + 7, kFrame, 1, false);
    if ((phi + 180) % phi_label_step != 0) continue;
    const std::string label = absl::StrCat(phi);
    DrawText(image, x - TextWidth(label, s) / 2, my + h + 12, label, kText, s);
  }
  const std::string phi_caption = "\xCF\x86 (deg): azimuth about X, from +Y towards +Z";
  DrawText(image, mx + w / 2 - TextWidth(phi_caption, s) / 2, my + h + 44, phi_caption, kDimText,
           s);
  for (int theta = 0; theta <= 180; theta += 30) {
    const int y = my + static_cast<int>(std::lround(theta / 180.0 * h - 0.5));
    DrawLine(image, mx - 8, y, mx - 2, y, kFrame, 1, false);
    const std::string label = absl::StrCat(theta);
    DrawText(image, mx - 12 - TextWidth(label, s), y - TextHeight(s) / 2, label, kText, s);
  }
  DrawText(image, 8, my - 30, "\xCE\xB8 (deg)", kDimText, s);
}

// One legend line: a short sample of the curve (with an arrowhead) and its text.
void DrawCurveKey(Image& image, int x, int y, Rgb color) {
  const double cy = y + TextHeight(kTextScale) / 2.0;
  DrawLine(image, x, cy, x + 30, cy, kBlack, 7);
  DrawLine(image, x, cy, x + 30, cy, color, 4);
  DrawArrowHead(image, x + 40, cy, 1, 0, 16, 16, kBlack);
  DrawArrowHead(image, x + 38, cy, 1, 0, 13, 12, color);
}

void DrawLegend(Image& image, const PreviewLayout& layout, const PreviewInput& in,
                const PreviewOptions& options) {
  const int s = kTextScale;
  const int x = layout.map_x + layout.map_width + kLegendGap;
  const int row = TextHeight(s) + 9;
  int y = layout.map_y;
  const int text_x = x + 52;

  // The fixed block at the bottom of the legend, and how many curve rows fit above it.
  int notes = 7;  // depth caption, bar, bar labels, transition, hole, poles, spacing
  if (!in.nodes.empty()) notes += 1;
  if (options.draw_layers) notes += 1;
  if (!in.uncovered.empty()) notes += 1;
  if (!in.junctions.empty()) notes += 1;
  const int bottom =
      std::max(layout.map_y + layout.map_height, layout.image_height - kMarginBottom);
  const int max_rows = std::max(1, (bottom - y - (notes + 4) * row) / row);

  DrawText(image, x, y, absl::StrCat("Ink order (", in.curves.size(), " curves)"), kText, s);
  y += row + 4;
  double total_ink = 0;
  for (const InkCurve& c : in.curves) total_ink += c.length_mm;
  const std::size_t shown =
      in.curves.size() <= static_cast<std::size_t>(max_rows) ? in.curves.size() : max_rows - 1;
  for (std::size_t c = 0; c < shown; ++c) {
    const InkCurve& curve = in.curves[c];
    DrawCurveKey(image, x, y, PreviewCurveColor(c));
    char buf[96];
    std::snprintf(buf, sizeof(buf), "%2zu %-11s%-7s%5.0f mm", c + 1,
                  Truncate(curve.name, 10).c_str(), curve.closed ? "closed" : "open",
                  curve.length_mm);
    DrawText(image, text_x, y, buf, kText, s);
    y += row;
  }
  if (shown < in.curves.size()) {
    DrawText(image, text_x, y, absl::StrCat("... and ", in.curves.size() - shown, " more"), kText,
             s);
    y += row;
  }
  if (in.curves.empty()) {
    DrawText(image, text_x, y, "(no curves)", kDimText, s);
    y += row;
  }
  DrawText(image, x, y + 4, absl::StrCat("ink total ", Fmt("%.0f", total_ink), " mm"), kText, s);
  y += row + 4;
  if (!in.uncovered.empty()) {
    double length = 0;
    for (const UncoveredStretch& u : in.uncovered) length += u.length_mm;
    DrawText(image, x, y,
             absl::StrCat("uncovered: ", in.uncovered.size(),
                          in.uncovered.size() == 1 ? " stretch, " : " stretches, ",
                          Fmt("%.0f", length), " mm"),
             kPreviewUncoveredColor, s);
    y += row;
  }
  if (!in.transitions.empty()) {
    int retract = 0, blend = 0, cont = 0;
    double travel = 0;
    for (const Transition& t : in.transitions) {
      travel += t.length_mm;
      retract += t.kind == TransitionKind::kRetract;
      blend += t.kind == TransitionKind::kBlend;
      cont += t.kind == TransitionKind::kContinue;
    }
    std::string kinds;
    for (const auto& [count, kind] :
         {std::pair{retract, TransitionKind::kRetract}, std::pair{blend, TransitionKind::kBlend},
          std::pair{cont, TransitionKind::kContinue}}) {
      if (count == 0) continue;
      absl::StrAppend(&kinds, kinds.empty() ? "" : ", ", count, " ", TransitionKindName(kind));
    }
    DrawText(image, x, y,
             absl::StrCat(in.transitions.size(), " transitions, ", Fmt("%.0f", travel), " mm"),
             kText, s);
    y += row;
    DrawText(image, x + 24, y, Truncate(kinds, 30), kDimText, s);
    y += row;
  }

  // Depth colour scale.
  y += row;
  DrawText(image, x, y, absl::StrCat("depth below sphere R ", Fmt("%.2f", in.radius_mm), " mm"),
           kText, s);
  y += row;
  const int bar_w = 300, bar_h = 16;
  for (int i = 0; i < bar_w; ++i) {
    DrawLine(image, x + i, y, x + i, y + bar_h - 1, MapColor(1.0 - i / (bar_w - 1.0)), 1, false);
  }
  DrawLine(image, x - 1, y - 1, x + bar_w, y - 1, kFrame, 1, false);
  DrawLine(image, x - 1, y + bar_h, x + bar_w, y + bar_h, kFrame, 1, false);
  DrawLine(image, x - 1, y - 1, x - 1, y + bar_h, kFrame, 1, false);
  DrawLine(image, x + bar_w, y - 1, x + bar_w, y + bar_h, kFrame, 1, false);
  y += bar_h + 4;
  for (int k = 0; k <= 2; ++k) {
    const std::string label = Fmt(k == 2 ? "%.1f mm" : "%.1f", options.depth_range_mm * k / 2);
    const int lx = x + bar_w * k / 2 - (k == 0 ? 0 : k == 2 ? 40 : TextWidth(label, s) / 2);
    DrawText(image, lx, y, label, kDimText, s);
  }
  y += row + 4;

  // Symbols.
  const double cy = TextHeight(s) / 2.0;
  DrawDashedLine(image, x, y + cy, x + 40, y + cy, kBlack, 4, 10, 7);
  DrawDashedLine(image, x, y + cy, x + 40, y + cy, kWhite, 2, 10, 7);
  DrawText(image, text_x, y, "transition (pen up)", kText, s);
  y += row;
  for (int yy = 0; yy < TextHeight(s); ++yy) {
    for (int xx = 0; xx < 40; ++xx)
      SetPixel(image, x + xx, y + yy, ((xx + yy) / 6) % 2 ? kHoleB : kHoleA);
  }
  DrawText(image, text_x, y, "no scan data", kText, s);
  y += row;
  if (!in.nodes.empty()) {
    int px = x + 6;
    for (Rgb fill : {kWhite, kCrossingNode, kSplitNode}) {
      FillCircle(image, px, y + cy, 3.2, kBlack);
      FillCircle(image, px, y + cy, 2.0, fill);
      px += 14;
    }
    DrawText(image, text_x, y, "node / crossing / split", kText, s);
    y += row;
  }
  if (!in.junctions.empty()) {
    DrawCircle(image, x + 8, y + cy, kJunctionRadius, kBlack, 3.5);
    DrawCircle(image, x + 8, y + cy, kJunctionRadius, kWhite, 1.6);
    DrawText(image, text_x, y, absl::StrCat("junction (", in.junctions.size(), ")"), kText, s);
    y += row;
  }
  if (options.draw_layers) {
    FillRect(image, x, y, 40, TextHeight(s), MapColor(1.0));
    DrawLine(image, x, y + cy, x + 39, y + cy, kBlack, 1, true, 2 * kLayerAlpha);
    DrawText(image, text_x, y,
             absl::StrCat("layer every ", Fmt("%.1f", options.layer_step_deg), "\xC2\xB0"), kText,
             s);
    y += row;
  }
  DrawText(image, x, y, "\xCE\xB8 = 0: +X pole, 90: equator", kDimText, s);
  y += row;
  DrawText(image, x, y, absl::StrCat("arrows every ", Fmt("%.0f", kArrowSpacingMm), " mm of ink"),
           kDimText, s);
}

}  // namespace

absl::Status PreviewOptions::Validate() const {
  if (width < 360 || width > 8192) {
    return absl::InvalidArgumentError(
        absl::StrCat("PreviewOptions.width: must be in [360, 8192], got ", width));
  }
  if (height < 180 || height > 4096) {
    return absl::InvalidArgumentError(
        absl::StrCat("PreviewOptions.height: must be in [180, 4096], got ", height));
  }
  if (!(depth_range_mm > 0 && depth_range_mm <= 100)) {
    return absl::InvalidArgumentError(
        absl::StrCat("PreviewOptions.depth_range_mm: must be in (0, 100], got ", depth_range_mm));
  }
  if (!(layer_step_deg >= 0.1 && layer_step_deg <= 90)) {
    return absl::InvalidArgumentError(
        absl::StrCat("PreviewOptions.layer_step_deg: must be in [0.1, 90], got ", layer_step_deg));
  }
  return absl::OkStatus();
}

Eigen::Vector2d PreviewLayout::MapPixel(const Eigen::Vector3d& p_B) const {
  const Angles a = AnglesOf(p_B);
  return Eigen::Vector2d((a.phi_deg + 180.0) / 360.0 * map_width - 0.5,
                         a.theta_deg / 180.0 * map_height - 0.5);
}

Eigen::Vector2d PreviewLayout::ImagePixel(const Eigen::Vector3d& p_B) const {
  return MapPixel(p_B) + Eigen::Vector2d(map_x, map_y);
}

PreviewLayout ComputePreviewLayout(const PreviewOptions& options) {
  PreviewLayout layout;
  layout.map_x = kMarginLeft;
  layout.map_y = kMarginTop;
  layout.map_width = options.width;
  layout.map_height = options.height;
  layout.image_width = kMarginLeft + options.width + kLegendGap + kLegendWidth + kMarginRight;
  layout.image_height = kMarginTop + std::max(options.height, kMinPanelHeight) + kMarginBottom;
  return layout;
}

Rgb PreviewCurveColor(std::size_t index) {
  // Saturated colours that stand out on the blue grooves and the yellow surface; each drawn with
  // a black outline. No red: that is kPreviewUncoveredColor.
  static constexpr std::array<Rgb, 12> kPalette = {{
      {30, 144, 255},   // azure
      {255, 70, 230},   // magenta
      {255, 150, 20},   // orange
      {120, 255, 70},   // lime
      {255, 175, 205},  // pink
      {170, 90, 255},   // violet
      {0, 235, 255},    // cyan
      {165, 85, 40},    // brown
      {255, 245, 140},  // cream
      {150, 255, 200},  // mint
      {255, 120, 90},   // coral
      {200, 205, 255},  // lavender
  }};
  return kPalette[index % kPalette.size()];
}

absl::StatusOr<Image> RenderPlanPreview(const PreviewInput& in, const PreviewOptions& options) {
  INKCELL_RETURN_IF_ERROR(options.Validate());
  INKCELL_RETURN_IF_ERROR(CheckInput(in));
  const PreviewLayout layout = ComputePreviewLayout(options);

  Image map = RenderDepthMap(in, options);
  DrawOverlays(map, layout, in, options);

  Image image = MakeImage(layout.image_width, layout.image_height, kBackground);
  DrawImage(image, map, layout.map_x, layout.map_y);
  DrawAxes(image, layout);
  DrawLegend(image, layout, in, options);

  const std::string title = in.title.empty() ? "inkcell plan preview" : in.title;
  const int title_room = layout.image_width - 2 * 12;
  const int title_scale = TextWidth(title, 3) <= title_room ? 3 : 2;
  DrawText(image, 12, 16, Truncate(title, title_room / TextAdvance(title_scale)), kText,
           title_scale);
  return image;
}

absl::Status WritePlanPreview(const std::string& path, const PreviewInput& in,
                              const PreviewOptions& options) {
  INKCELL_ASSIGN_OR_RETURN(Image image, RenderPlanPreview(in, options));
  return WritePng(path, image);
}

}  // namespace inkcell::planning
