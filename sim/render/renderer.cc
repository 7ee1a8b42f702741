#include "sim/render/renderer.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstring>
#include <numbers>
#include <thread>
#include <vector>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/str_cat.h"
#include "common/random.h"
#include "sim/render/sensor_effects.h"

namespace inkcell::render {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr int kPebbleWaves = 8;
constexpr int kMaxRenderThreads = 8;  // rows shaded in parallel, at most

absl::Status Bad(absl::string_view field, double v, absl::string_view range) {
  return absl::InvalidArgumentError(absl::StrCat(field, " ", v, " not in ", range));
}

struct Segment {
  Eigen::Vector3d a, b;
  double radius;
};

// Segments of ink hashed by the cells their reach touches.
class InkIndex {
 public:
  InkIndex(const InkPath& path, double R, const InkOptions& o, double groove_width)
      : cell_(std::max(o.pen_width_mm, o.blob_diameter_mm) + groove_width + 1.0) {
    const double pen_r = 0.5 * o.pen_width_mm, blob_r = 0.5 * o.blob_diameter_mm;
    auto on_sphere = [&](const Eigen::Vector3d& p) -> Eigen::Vector3d {
      return R * p.normalized();
    };
    for (const auto& s : path.strokes) {
      for (std::size_t i = 0; i + 1 < s.size(); ++i) {
        Add({on_sphere(s[i]), on_sphere(s[i + 1]), pen_r});
      }
      if (s.size() == 1) Add({on_sphere(s[0]), on_sphere(s[0]), pen_r});
    }
    for (const auto& b : path.blobs) Add({on_sphere(b), on_sphere(b), blob_r});
  }

  template <typename Fn>
  void ForCandidates(const Eigen::Vector3d& p, Fn&& fn) const {
    auto it = cells_.find(Key(Coord(p.x()), Coord(p.y()), Coord(p.z())));
    if (it == cells_.end()) return;
    for (int i : it->second) {
      if (fn(segments_[i])) return;
    }
  }

 private:
  int Coord(double v) const { return static_cast<int>(std::floor(v / cell_)); }
  static std::uint64_t Key(int x, int y, int z) {
    return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(x) & 0x1fffff) << 42) |
           (static_cast<std::uint64_t>(static_cast<std::uint32_t>(y) & 0x1fffff) << 21) |
           (static_cast<std::uint64_t>(static_cast<std::uint32_t>(z) & 0x1fffff));
  }
  void Add(const Segment& s) {
    const int id = static_cast<int>(segments_.size());
    segments_.push_back(s);
    const double reach = cell_;  // radius + groove width < cell_: one cell of margin
    const Eigen::Vector3d lo = s.a.cwiseMin(s.b).array() - reach;
    const Eigen::Vector3d hi = s.a.cwiseMax(s.b).array() + reach;
    for (int x = Coord(lo.x()); x <= Coord(hi.x()); ++x)
      for (int y = Coord(lo.y()); y <= Coord(hi.y()); ++y)
        for (int z = Coord(lo.z()); z <= Coord(hi.z()); ++z) {
          auto& v = cells_[Key(x, y, z)];
          if (v.empty() || v.back() != id) v.push_back(id);
        }
  }
  double cell_;
  std::vector<Segment> segments_;
  absl::flat_hash_map<std::uint64_t, std::vector<int>> cells_;
};

struct Wave {
  Eigen::Vector3d k;
  double phase;
};

// Signed lateral offset (mm) of unit vector u from a circle: > 0 away from the axis.
double Lateral(const sim::GrooveCircle& c, const Eigen::Vector3d& u, double R) {
  return (std::acos(std::clamp(u.dot(c.axis), -1.0, 1.0)) - c.angular_radius_rad) * R;
}

struct Scene {
  const BallModel& ball;
  const InkIndex* ink;
  const InkOptions& io;
  const LookOptions& look;
  std::array<Wave, kPebbleWaves> waves;
  std::vector<std::pair<Eigen::Vector3d, double>> lights_B;  // towards the light, intensity
  Eigen::Matrix3d R_seat_T;                                  // B → the ball model's frame
  Eigen::Vector3d holder_tip, holder_axis;                   // frame B
};

struct SurfaceHit {
  bool hit = false;      // the ray meets the ball first (not the holder)
  bool on_ball = false;  // the ray meets the ball at all (the unoccluded silhouette)
  bool holder = false;   // the ray meets the holder first
  bool groove = false, ink = false, polar = false;
  Eigen::Vector3d rgb = Eigen::Vector3d::Zero();
};

bool Inked(const Scene& s, const Eigen::Vector3d& u, double R, const std::array<double, 8>& lateral,
           const std::array<bool, 8>& in_groove) {
  if (s.ink == nullptr) return false;
  const Eigen::Vector3d p = R * u;
  const double half_w = 0.5 * s.ball.groove_width_mm;
  bool inked = false;
  s.ink->ForCandidates(p, [&](const Segment& seg) {
    const Eigen::Vector3d ab = seg.b - seg.a;
    const double l2 = ab.squaredNorm();
    const double t = l2 > 0 ? std::clamp((p - seg.a).dot(ab) / l2, 0.0, 1.0) : 0.0;
    const Eigen::Vector3d q = seg.a + t * ab;
    const double d2 = (p - q).squaredNorm();
    const double r2 = seg.radius * seg.radius;
    if (d2 <= r2) return inked = true;
    if (!s.io.wick_into_groove || d2 > (seg.radius + 2 * half_w) * (seg.radius + 2 * half_w)) {
      return false;
    }
    const Eigen::Vector3d qu = q.normalized();
    for (std::size_t g = 0; g < s.ball.circles.size(); ++g) {
      if (!in_groove[g]) continue;
      const double dq = Lateral(s.ball.circles[g], qu, R);
      if (std::abs(dq) >= half_w + seg.radius) continue;
      const double dl = lateral[g] - dq;
      if (d2 - dl * dl <= r2) return inked = true;
    }
    return false;
  });
  return inked;
}

// Distance along the ray to the holder (a cylinder from the tip along the axis, round tip), or
// a negative value when it misses; *normal gets the surface normal there.
double HitHolder(const Scene& s, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                 Eigen::Vector3d* normal) {
  if (!s.look.holder.enabled) return -1;
  const double r = s.look.holder.radius_mm;
  const Eigen::Vector3d& a = s.holder_axis;
  const Eigen::Vector3d w = o - s.holder_tip;
  double best = -1;
  // The cylinder part (axial coordinate ≥ 0).
  const Eigen::Vector3d dp = d - d.dot(a) * a, wp = w - w.dot(a) * a;
  const double qa = dp.squaredNorm(), qb = wp.dot(dp), qc = wp.squaredNorm() - r * r;
  const double disc = qb * qb - qa * qc;
  if (qa > 1e-12 && disc >= 0) {
    const double t = (-qb - std::sqrt(disc)) / qa;
    if (t > 0 && (w + t * d).dot(a) >= 0) {
      best = t;
      const Eigen::Vector3d q = w + t * d;
      *normal = (q - q.dot(a) * a).normalized();
    }
  }
  // The round tip.
  const double b = w.dot(d), c = w.squaredNorm() - r * r, disc2 = b * b - c;
  if (disc2 >= 0) {
    const double t = -b - std::sqrt(disc2);
    if (t > 0 && (best < 0 || t < best) && (w + t * d).dot(a) < 0) {
      best = t;
      *normal = (w + t * d).normalized();
    }
  }
  return best;
}

// Diffuse and specular light on a surface with normal n seen along d (frame B).
Eigen::Vector3d Light(const Scene& s, const Eigen::Vector3d& n, const Eigen::Vector3d& d,
                      const Eigen::Vector3d& albedo, double spec) {
  double diffuse = 0, highlight = 0;
  for (const auto& [l, k] : s.lights_B) {
    diffuse += k * std::max(0.0, n.dot(l));
    const Eigen::Vector3d hv = (l - d).normalized();
    highlight += k * std::pow(std::max(0.0, n.dot(hv)), s.look.shininess);
  }
  if (s.look.ring_light > 0) {  // from the lens: towards the light is −d, the half vector too
    const double cos_v = std::max(0.0, -n.dot(d));
    diffuse += s.look.ring_light * cos_v;
    highlight += s.look.ring_light * std::pow(cos_v, s.look.shininess);
  }
  return s.look.light * (albedo * (s.look.ambient + (1 - s.look.ambient) * diffuse) +
                         Eigen::Vector3d::Constant(spec * highlight));
}

SurfaceHit Shade(const Scene& s, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                 bool want_colour) {
  SurfaceHit h;
  const double R = s.ball.radius_mm;
  const double b = o.dot(d), c = o.squaredNorm() - R * R;
  const double disc = b * b - c;
  const double t = disc < 0 ? -1 : -b - std::sqrt(disc);
  h.on_ball = t > 0;
  Eigen::Vector3d holder_n;
  const double th = HitHolder(s, o, d, &holder_n);
  if (th > 0 && (t <= 0 || th < t)) {
    h.holder = true;
    if (want_colour) h.rgb = Light(s, holder_n, d, s.look.holder.rgb, 0.3 * s.look.specular);
    return h;
  }
  if (t <= 0) return h;
  h.hit = true;
  const Eigen::Vector3d p_B = o + t * d;
  // Grooves, texture and ink belong to the ball: judge them in its model frame.
  const Eigen::Vector3d u = s.R_seat_T * (p_B / R);
  const Eigen::Vector3d p = R * u;
  const Eigen::Vector3d d_m = s.R_seat_T * d;
  h.polar = std::abs(u.x()) > std::cos(30.0 * kPi / 180.0);
  const double half_w = 0.5 * s.ball.groove_width_mm;
  const double soft = std::min(s.look.groove_edge_soft_mm, half_w);
  std::array<double, 8> lateral{};
  std::array<bool, 8> in_groove{};
  Eigen::Vector3d n = u;
  double groove_weight = 0;  // 1 inside the channel, fading to 0 at a soft edge
  for (std::size_t g = 0; g < s.ball.circles.size() && g < 8; ++g) {
    lateral[g] = Lateral(s.ball.circles[g], u, R);
    in_groove[g] = std::abs(lateral[g]) < half_w;
    if (in_groove[g]) {
      h.groove = true;
      const double from_edge = half_w - std::abs(lateral[g]);
      const double wgt = soft > 0 ? std::min(1.0, from_edge / soft) : 1.0;
      const double smooth = wgt * wgt * (3 - 2 * wgt);
      groove_weight = std::max(groove_weight, smooth);
      if (want_colour) {
        // Wall shading: tilt the normal across the channel (a U-shaped section); a soft edge
        // rounds into the panel (no slope at the edge).
        const Eigen::Vector3d a = s.ball.circles[g].axis;
        Eigen::Vector3d grad = -(a - a.dot(u) * u);  // direction of increasing lateral offset
        if (grad.norm() > 1e-9) grad.normalize();
        n += 0.45 * smooth * std::sin(kPi * lateral[g] / s.ball.groove_width_mm) * grad;
      }
    }
  }
  h.ink = Inked(s, u, R, lateral, in_groove);
  if (!want_colour) return h;
  Eigen::Vector3d albedo;
  double spec = s.look.specular;
  if (h.ink) {
    albedo = s.look.ink_rgb;
    spec *= s.look.ink_gloss;
    n = u;
  } else {
    double pebble = 0;
    Eigen::Vector3d grad = Eigen::Vector3d::Zero();
    for (const Wave& w : s.waves) {
      const double arg = w.k.dot(p) + w.phase;
      pebble += std::sin(arg);
      grad += std::cos(arg) * w.k;
    }
    pebble /= std::sqrt(static_cast<double>(kPebbleWaves));
    const bool second =
        s.look.two_colour && !s.ball.circles.empty() &&
        u.dot(s.ball.circles[0].axis) > std::cos(s.ball.circles[0].angular_radius_rad);
    const Eigen::Vector3d panel =
        (second ? s.look.panel2_rgb : s.look.panel_rgb) * (1.0 + s.look.pebble_contrast * pebble);
    if (h.groove) {
      albedo = groove_weight * s.look.groove_rgb + (1 - groove_weight) * panel;
      if (groove_weight >= 1) albedo = s.look.groove_rgb;
    } else {
      albedo = panel;
      grad -= grad.dot(u) * u;
      n += 0.04 * s.look.pebble_size_mm * grad / std::sqrt(static_cast<double>(kPebbleWaves));
    }
  }
  n.normalize();
  h.rgb = Light(s, s.R_seat_T.transpose() * n, s.R_seat_T.transpose() * d_m, albedo, spec);
  return h;
}

// The backdrop's colour at pixel (px, py) of a w × h image.
Eigen::Vector3d BackdropAt(const LookOptions& look, const std::array<Wave, 3>& cloth, double px,
                           double py, int h) {
  switch (look.backdrop) {
    case Backdrop::kUniform:
      return look.background_rgb;
    case Backdrop::kGradient: {
      const double f = std::clamp(py / std::max(1, h - 1), 0.0, 1.0);
      return (1 - f) * look.background_rgb + f * look.background2_rgb;
    }
    case Backdrop::kTextured: {
      double v = 0;
      for (const Wave& w : cloth) v += std::sin(w.k.x() * px + w.k.y() * py + w.phase);
      const double f = std::clamp(0.5 + v / 6.0, 0.0, 1.0);
      return (1 - f) * look.background_rgb + f * look.background2_rgb;
    }
  }
  return look.background_rgb;
}

}  // namespace

BallModel BallFromPattern(sim::GroovePattern pattern, double radius_mm, double groove_width_mm) {
  BallModel b;
  b.radius_mm = radius_mm;
  b.groove_width_mm = groove_width_mm;
  b.circles = sim::PatternCircles(pattern);
  for (auto& c : b.circles) c.axis.normalize();
  return b;
}

absl::Status CameraOptions::Validate() const {
  if (width < 16 || width > 16384) return Bad("camera.width", width, "[16, 16384]");
  if (height < 16 || height > 16384) return Bad("camera.height", height, "[16, 16384]");
  if (!(focal_px >= 0 && focal_px < 1e6)) return Bad("camera.focal_px", focal_px, "[0, 1e6)");
  if (!view_dir_B.allFinite() || view_dir_B.norm() < 1e-6) {
    return absl::InvalidArgumentError("camera.view_dir_B must be a finite non-zero vector");
  }
  if (!up_B.allFinite() || up_B.normalized().cross(view_dir_B.normalized()).norm() < 1e-3) {
    return absl::InvalidArgumentError("camera.up_B must not be parallel to view_dir_B");
  }
  if (!(ball_fraction > 0.05 && ball_fraction <= 1.0)) {
    return Bad("camera.ball_fraction", ball_fraction, "(0.05, 1]");
  }
  return absl::OkStatus();
}

Camera MakeCamera(const CameraOptions& o, double R) {
  Camera c;
  c.width = o.width;
  c.height = o.height;
  c.fx = c.fy = o.focal_px > 0 ? o.focal_px : 1.6 * o.width;
  c.cx = 0.5 * (o.width - 1);
  c.cy = 0.5 * (o.height - 1);
  // The sphere's image radius is f · tan(asin(R / D)); solve for D.
  const double r_px = 0.5 * o.ball_fraction * std::min(o.width, o.height);
  const double alpha = std::atan(r_px / c.fx);
  const double D = R / std::sin(alpha);
  const Eigen::Vector3d v = o.view_dir_B.normalized();
  const Eigen::Vector3d z = -v;                                          // optical axis, in B
  const Eigen::Vector3d x = z.cross(-o.up_B.normalized()).normalized();  // image right
  const Eigen::Vector3d y = z.cross(x);                                  // image down
  Eigen::Matrix3d R_B_C;
  R_B_C.col(0) = x;
  R_B_C.col(1) = y;
  R_B_C.col(2) = z;
  Eigen::Isometry3d T_B_C = Eigen::Isometry3d::Identity();
  T_B_C.linear() = R_B_C;
  T_B_C.translation() = D * v;
  c.T_C_B = T_B_C.inverse();
  return c;
}

Holder HolderInFront(const Camera& cam, double R, double x_frac, double tip_frac,
                     double radius_frac) {
  Holder h;
  h.enabled = true;
  h.radius_mm = radius_frac * R;
  const Eigen::Isometry3d T_B_C = cam.T_C_B.inverse();
  const double D = cam.T_C_B.translation().norm();  // camera to ball centre
  const double z = D - R - h.radius_mm - 2.0;       // clear of the ball, in front of it
  const Eigen::Vector3d tip_C(x_frac * R * z / D, tip_frac * R * z / D, z);
  h.tip_B = T_B_C * tip_C;
  h.axis_B = T_B_C.linear() * Eigen::Vector3d::UnitY();  // down the image
  return h;
}

Camera MoveCamera(const Camera& c, double sx, double sy, double roll_deg) {
  Camera m = c;
  m.cx += sx;
  m.cy += sy;
  const Eigen::AngleAxisd roll(roll_deg * kPi / 180.0, Eigen::Vector3d::UnitZ());
  m.T_C_B = Eigen::Isometry3d(roll) * c.T_C_B;
  return m;
}

InkPath PathFromCircles(const BallModel& ball, double spacing_mm) {
  InkPath p;
  for (const auto& c : ball.circles) {
    const Eigen::Vector3d a = c.axis.normalized();
    const Eigen::Vector3d e1 = a.unitOrthogonal(), e2 = a.cross(e1);
    const double ring_r = ball.radius_mm * std::sin(c.angular_radius_rad);
    const int n = std::max(8, static_cast<int>(std::ceil(2 * kPi * ring_r / spacing_mm)));
    std::vector<Eigen::Vector3d> pts;
    for (int i = 0; i <= n; ++i) {
      const double t = 2 * kPi * i / n;
      pts.push_back(ball.radius_mm *
                    (std::cos(c.angular_radius_rad) * a +
                     std::sin(c.angular_radius_rad) * (std::cos(t) * e1 + std::sin(t) * e2)));
    }
    p.strokes.push_back(std::move(pts));
  }
  return p;
}

void OffsetPath(InkPath* path, double R, double offset_mm) {
  for (auto& s : path->strokes) {
    if (s.size() < 2) continue;
    std::vector<Eigen::Vector3d> out(s.size());
    for (std::size_t i = 0; i < s.size(); ++i) {
      const Eigen::Vector3d u = s[i].normalized();
      const Eigen::Vector3d t = (i + 1 < s.size() ? s[i + 1] - s[i] : s[i] - s[i - 1]).normalized();
      const Eigen::Vector3d left = u.cross(t).normalized();
      out[i] = R * (u + (offset_mm / R) * left).normalized();
    }
    s = std::move(out);
  }
  // Blobs: moved like the nearest stroke point.
  for (auto& b : path->blobs) {
    double best = 1e300;
    Eigen::Vector3d moved = b;
    for (const auto& s : path->strokes) {
      for (std::size_t i = 0; i + 1 < s.size(); ++i) {
        const double d = (s[i] - b).squaredNorm();
        if (d < best) {
          best = d;
          const Eigen::Vector3d u = b.normalized();
          const Eigen::Vector3d t = (s[i + 1] - s[i]).normalized();
          moved = R * (u + (offset_mm / R) * u.cross(t).normalized()).normalized();
        }
      }
    }
    b = moved;
  }
}

void MissStretch(InkPath* path, double start, double length) {
  if (length <= 0) return;
  const double end = start + length;
  std::vector<std::vector<Eigen::Vector3d>> out;
  double s = 0;
  for (const auto& stroke : path->strokes) {
    std::vector<Eigen::Vector3d> cur;
    for (std::size_t i = 0; i < stroke.size(); ++i) {
      if (i > 0) s += (stroke[i] - stroke[i - 1]).norm();
      const bool missed = s >= start && s < end;
      if (missed) {
        if (cur.size() >= 2) out.push_back(cur);
        cur.clear();
      } else {
        cur.push_back(stroke[i]);
      }
    }
    if (cur.size() >= 2) out.push_back(cur);
  }
  path->strokes = std::move(out);
}

absl::Status InkOptions::Validate() const {
  if (!(pen_width_mm > 0.05 && pen_width_mm < 50)) {
    return Bad("ink.pen_width_mm", pen_width_mm, "(0.05, 50)");
  }
  if (!(blob_diameter_mm > 0.05 && blob_diameter_mm < 50)) {
    return Bad("ink.blob_diameter_mm", blob_diameter_mm, "(0.05, 50)");
  }
  return absl::OkStatus();
}

absl::Status LookOptions::Validate() const {
  if (!light_dir_C.allFinite() || light_dir_C.norm() < 1e-6) {
    return absl::InvalidArgumentError("look.light_dir_C must be a finite non-zero vector");
  }
  if (!(light > 0 && light < 10)) return Bad("look.light", light, "(0, 10)");
  if (!(ambient >= 0 && ambient <= 1)) return Bad("look.ambient", ambient, "[0, 1]");
  if (!(pebble_contrast >= 0 && pebble_contrast < 1)) {
    return Bad("look.pebble_contrast", pebble_contrast, "[0, 1)");
  }
  if (!(pebble_size_mm > 0.1 && pebble_size_mm < 100)) {
    return Bad("look.pebble_size_mm", pebble_size_mm, "(0.1, 100)");
  }
  if (!(noise_sigma >= 0 && noise_sigma < 0.5))
    return Bad("look.noise_sigma", noise_sigma, "[0, 0.5)");
  if (supersample < 1 || supersample > 8) return Bad("look.supersample", supersample, "[1, 8]");
  if (extra_lights.size() > 2)
    return Bad("look.extra_lights (count)", extra_lights.size(), "[0, 2]");
  for (const ExtraLight& l : extra_lights) {
    if (!l.dir_C.allFinite() || l.dir_C.norm() < 1e-6) {
      return absl::InvalidArgumentError("look.extra_lights: a direction must be finite, non-zero");
    }
    if (!(l.intensity >= 0 && l.intensity < 10)) {
      return Bad("look.extra_lights.intensity", l.intensity, "[0, 10)");
    }
  }
  if (!(ring_light >= 0 && ring_light < 10)) return Bad("look.ring_light", ring_light, "[0, 10)");
  if (!(groove_edge_soft_mm >= 0 && groove_edge_soft_mm < 50)) {
    return Bad("look.groove_edge_soft_mm", groove_edge_soft_mm, "[0, 50)");
  }
  if (!(ink_gloss >= 0 && ink_gloss < 50)) return Bad("look.ink_gloss", ink_gloss, "[0, 50)");
  if (!(shininess >= 1 && shininess <= 1000)) return Bad("look.shininess", shininess, "[1, 1000]");
  if (!(backdrop_wave_px >= 2 && backdrop_wave_px < 1e5)) {
    return Bad("look.backdrop_wave_px", backdrop_wave_px, "[2, 1e5)");
  }
  for (const Eigen::Vector3d* c : {&panel_rgb, &panel2_rgb, &groove_rgb, &ink_rgb, &background_rgb,
                                   &background2_rgb, &holder.rgb}) {
    if (!c->allFinite() || c->minCoeff() < 0 || c->maxCoeff() > 1) {
      return absl::InvalidArgumentError("look: colours must be finite and in [0, 1]");
    }
  }
  if (holder.enabled) {
    if (!holder.tip_B.allFinite() || !holder.axis_B.allFinite() || holder.axis_B.norm() < 1e-6) {
      return absl::InvalidArgumentError("look.holder: tip and axis must be finite, axis non-zero");
    }
    if (!(holder.radius_mm > 0.1 && holder.radius_mm < 1000)) {
      return Bad("look.holder.radius_mm", holder.radius_mm, "(0.1, 1000)");
    }
  }
  if (absl::Status st = sensor.Validate(); !st.ok()) return st;
  if (sensor.jpeg_quality > 0 && bit_depth != 8) {
    return absl::InvalidArgumentError("look.sensor.jpeg_quality needs bit_depth 8");
  }
  if (bit_depth != 8 && bit_depth != 16) return Bad("look.bit_depth", bit_depth, "{8, 16}");
  return absl::OkStatus();
}

absl::StatusOr<RenderedView> RenderView(const BallModel& ball, const Camera& cam,
                                        const InkPath* ink, const InkOptions& io,
                                        const LookOptions& look, std::uint64_t seed,
                                        std::uint64_t noise_stream, bool image) {
  if (absl::Status s = io.Validate(); !s.ok()) return s;
  if (absl::Status s = look.Validate(); !s.ok()) return s;
  if (ball.circles.empty() || ball.circles.size() > 8) {
    return absl::InvalidArgumentError(
        absl::StrCat("ball has ", ball.circles.size(), " groove circles (need 1 to 8)"));
  }
  if (!(ball.radius_mm > 10 && ball.radius_mm < 1000)) {
    return Bad("ball.radius_mm", ball.radius_mm, "(10, 1000)");
  }
  std::unique_ptr<InkIndex> index;
  if (ink != nullptr)
    index = std::make_unique<InkIndex>(*ink, ball.radius_mm, io, ball.groove_width_mm);
  Scene s{ball, index.get(), io, look, {}, {}, ball.R_seat.transpose(), {}, {}};
  std::array<Wave, 3> cloth{};
  {
    Rng rng(seed, 11);
    const double k = 2 * kPi / look.pebble_size_mm;
    for (Wave& w : s.waves) {
      w.k = k * rng.UnitVector();
      w.phase = 2 * kPi * rng.Uniform();
    }
    Rng cloth_rng(seed, 12);
    for (Wave& w : cloth) {
      const double angle = 2 * kPi * cloth_rng.Uniform();
      const double kk = 2 * kPi / (look.backdrop_wave_px * (0.7 + 0.6 * cloth_rng.Uniform()));
      w.k = Eigen::Vector3d(kk * std::cos(angle), kk * std::sin(angle), 0);
      w.phase = 2 * kPi * cloth_rng.Uniform();
    }
  }
  const Eigen::Isometry3d T_B_C = cam.T_C_B.inverse();
  s.lights_B.emplace_back((T_B_C.linear() * look.light_dir_C).normalized(), 1.0);
  for (const ExtraLight& l : look.extra_lights) {
    s.lights_B.emplace_back((T_B_C.linear() * l.dir_C).normalized(), l.intensity);
  }
  s.holder_tip = look.holder.tip_B;
  s.holder_axis = look.holder.axis_B.normalized();
  const Eigen::Vector3d o = T_B_C.translation();
  RenderedView v;
  v.visible = inspection::MakeMask(cam.width, cam.height);
  v.groove = v.ink = v.polar = v.silhouette = v.visible;
  // The shaded image in linear [0, 1] (before the sensor), RGB interleaved.
  std::vector<float> radiance;
  if (image) radiance.resize(static_cast<std::size_t>(cam.width) * cam.height * 3);
  const int ss = look.supersample;
  auto ray = [&](double px, double py) {
    const Eigen::Vector3d d_C((px - cam.cx) / cam.fx, (py - cam.cy) / cam.fy, 1.0);
    return (T_B_C.linear() * d_C).normalized().eval();
  };
  // Rows are independent (the scene is read-only, every pixel writes its own samples).
  const int threads =
      std::clamp(static_cast<int>(std::thread::hardware_concurrency()), 1, kMaxRenderThreads);
  auto shade_row = [&](int y) {
    for (int x = 0; x < cam.width; ++x) {
      const SurfaceHit centre = Shade(s, o, ray(x, y), false);
      v.silhouette.Set(x, y, centre.on_ball);
      if (centre.hit) {
        v.visible.Set(x, y, true);
        v.groove.Set(x, y, centre.groove);
        v.ink.Set(x, y, centre.ink);
        v.polar.Set(x, y, centre.polar);
      }
      if (!image) continue;
      Eigen::Vector3d acc = Eigen::Vector3d::Zero();
      for (int j = 0; j < ss; ++j) {
        for (int i = 0; i < ss; ++i) {
          const double px = x + (i + 0.5) / ss - 0.5, py = y + (j + 0.5) / ss - 0.5;
          const SurfaceHit h = Shade(s, o, ray(px, py), true);
          acc += h.hit || h.holder ? h.rgb : BackdropAt(look, cloth, px, py, cam.height);
        }
      }
      acc /= ss * ss;
      const std::size_t at = (static_cast<std::size_t>(y) * cam.width + x) * 3;
      for (int c = 0; c < 3; ++c) radiance[at + c] = static_cast<float>(acc[c]);
    }
  };
  std::atomic<int> next_row{0};
  auto shade_rows = [&] {
    for (int y = next_row++; y < cam.height; y = next_row++) shade_row(y);
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(shade_rows);
  shade_rows();
  for (std::thread& t : pool) t.join();
  if (image) {
    // The sensor noise is drawn in raster order, so the image does not depend on the threads.
    Rng noise(seed, 1000 + noise_stream);
    std::vector<float> noise_samples(radiance.size());
    for (float& g : noise_samples) g = static_cast<float>(look.noise_sigma * noise.Gaussian());
    absl::StatusOr<inspection::Photo> photo =
        ApplySensor(radiance, cam.width, cam.height, noise_samples, look.sensor, look.bit_depth);
    if (!photo.ok()) return photo.status();
    v.image = std::move(*photo);
  }
  return v;
}

absl::Status PairOptions::Validate() const {
  if (absl::Status s = camera.Validate(); !s.ok()) return s;
  if (absl::Status s = look.Validate(); !s.ok()) return s;
  if (absl::Status s = ink.Validate(); !s.ok()) return s;
  if (!(std::abs(after_shift_x_px) < 10000 && std::abs(after_shift_y_px) < 10000)) {
    return absl::InvalidArgumentError("after shift must be finite and below 10000 px");
  }
  if (!(std::abs(after_roll_deg) <= 180))
    return Bad("after_roll_deg", after_roll_deg, "[-180, 180]");
  if (!(after_brightness > 0.1 && after_brightness < 5)) {
    return Bad("after_brightness", after_brightness, "(0.1, 5)");
  }
  if (!(roi_fraction > 0.1 && roi_fraction <= 1))
    return Bad("roi_fraction", roi_fraction, "(0.1, 1]");
  if (!(after_exposure > 0.1 && after_exposure < 5)) {
    return Bad("after_exposure", after_exposure, "(0.1, 5)");
  }
  if (!(std::abs(after_reseat_deg) <= 30)) {
    return Bad("after_reseat_deg", after_reseat_deg, "[-30, 30]");
  }
  if (!after_reseat_axis_B.allFinite() || after_reseat_axis_B.norm() < 1e-6) {
    return absl::InvalidArgumentError("after_reseat_axis_B must be a finite non-zero vector");
  }
  if (fixed_camera) {
    const Camera& c = *fixed_camera;
    if (c.width != camera.width || c.height != camera.height) {
      return absl::InvalidArgumentError(absl::StrCat("fixed_camera is ", c.width, " x ", c.height,
                                                     " px, camera ", camera.width, " x ",
                                                     camera.height));
    }
    if (!(c.fx > 0 && c.fy > 0) || !std::isfinite(c.cx) || !std::isfinite(c.cy) ||
        !c.T_C_B.matrix().allFinite() || !(c.T_C_B.translation().z() > 0)) {
      return absl::InvalidArgumentError(
          "fixed_camera: need finite intrinsics, fx, fy > 0 and the ball in front");
    }
  }
  return absl::OkStatus();
}

namespace {

Camera BeforeCamera(const PairOptions& o, double radius_mm) {
  return o.fixed_camera ? *o.fixed_camera : MakeCamera(o.camera, radius_mm);
}

}  // namespace

absl::StatusOr<RenderedView> RenderBefore(const BallModel& ball, const PairOptions& o) {
  if (absl::Status s = o.Validate(); !s.ok()) return s;
  return RenderView(ball, BeforeCamera(o, ball.radius_mm), nullptr, o.ink, o.look, o.seed, 0, true);
}

Eigen::Matrix3d TrueHomography(const Camera& b, const Camera& a) {
  Eigen::Matrix3d Kb, Ka;
  Kb << b.fx, 0, b.cx, 0, b.fy, b.cy, 0, 0, 1;
  Ka << a.fx, 0, a.cx, 0, a.fy, a.cy, 0, 0, 1;
  const Eigen::Matrix3d R = (a.T_C_B * b.T_C_B.inverse()).linear();
  return Ka * R * Kb.inverse();
}

absl::StatusOr<RenderedPair> RenderPair(const BallModel& ball, const InkPath& path,
                                        const PairOptions& o, const RenderedView* given_before,
                                        const inspection::Mask* truth_ink) {
  if (absl::Status s = o.Validate(); !s.ok()) return s;
  RenderedPair r;
  r.before_camera = BeforeCamera(o, ball.radius_mm);
  r.after_camera =
      MoveCamera(r.before_camera, o.after_shift_x_px, o.after_shift_y_px, o.after_roll_deg);
  absl::StatusOr<RenderedView> before =
      given_before != nullptr
          ? absl::StatusOr<RenderedView>(*given_before)
          : RenderView(ball, r.before_camera, nullptr, o.ink, o.look, o.seed, 0, true);
  if (!before.ok()) return before.status();
  if (before->image.width != o.camera.width || before->image.height != o.camera.height) {
    return absl::InvalidArgumentError(absl::StrCat("the given before view is ", before->image.width,
                                                   " x ", before->image.height, ", the camera ",
                                                   o.camera.width, " x ", o.camera.height));
  }
  LookOptions after_look = o.look;
  after_look.light *= o.after_brightness;
  after_look.sensor.exposure *= o.after_exposure;
  BallModel after_ball = ball;
  after_ball.R_seat =
      Eigen::AngleAxisd(o.after_reseat_deg * kPi / 180.0, o.after_reseat_axis_B.normalized())
          .toRotationMatrix() *
      ball.R_seat;
  absl::StatusOr<RenderedView> after =
      RenderView(after_ball, r.after_camera, &path, o.ink, after_look, o.seed, 1, true);
  if (!after.ok()) return after.status();
  const bool moved = o.after_shift_x_px != 0 || o.after_shift_y_px != 0 || o.after_roll_deg != 0 ||
                     o.after_reseat_deg != 0;
  if (truth_ink != nullptr &&
      (truth_ink->width != o.camera.width || truth_ink->height != o.camera.height)) {
    return absl::InvalidArgumentError(absl::StrCat("the given truth ink mask is ", truth_ink->width,
                                                   " x ", truth_ink->height, ", the camera ",
                                                   o.camera.width, " x ", o.camera.height));
  }
  if (moved && truth_ink != nullptr) {
    r.ink = *truth_ink;
  } else if (moved) {
    absl::StatusOr<RenderedView> truth =
        RenderView(ball, r.before_camera, &path, o.ink, o.look, o.seed, 0, false);
    if (!truth.ok()) return truth.status();
    r.ink = std::move(truth->ink);
  } else {
    r.ink = std::move(after->ink);
  }
  r.before = std::move(before->image);
  r.after = std::move(after->image);
  r.groove = std::move(before->groove);
  r.polar = std::move(before->polar);
  // The inspected disc, defined as the inspection stage defines it, on the true silhouette (the
  // ball's whole disc: a holder in front of it takes pixels out of `visible`, not the disc).
  const inspection::Mask& vis = before->visible;
  const inspection::Mask& disc = before->silhouette;
  double sx = 0, sy = 0, n = 0;
  for (int y = 0; y < vis.height; ++y)
    for (int x = 0; x < vis.width; ++x)
      if (disc.at(x, y)) {
        sx += x;
        sy += y;
        n += 1;
      }
  if (n == 0) return absl::FailedPreconditionError("the ball is not in view");
  PairTruth& t = r.truth;
  t.centre_x_px = sx / n;
  t.centre_y_px = sy / n;
  t.radius_px = std::sqrt(n / kPi);
  r.roi = inspection::MakeMask(vis.width, vis.height);
  const double rr = std::pow(o.roi_fraction * t.radius_px, 2);
  for (int y = 0; y < vis.height; ++y)
    for (int x = 0; x < vis.width; ++x)
      r.roi.Set(
          x, y,
          vis.at(x, y) && std::pow(x - t.centre_x_px, 2) + std::pow(y - t.centre_y_px, 2) <= rr);
  t.visible = inspection::CountRegion(r.groove, r.ink, vis, nullptr);
  t.roi = inspection::CountRegion(r.groove, r.ink, r.roi, nullptr);
  t.roi_polar = inspection::CountRegion(r.groove, r.ink, r.roi, &r.polar, false);
  t.roi_elsewhere = inspection::CountRegion(r.groove, r.ink, r.roi, &r.polar, true);
  return r;
}

inspection::GrooveModel GrooveModelOf(const BallModel& ball, double spacing_mm) {
  inspection::GrooveModel m;
  m.radius_mm = ball.radius_mm;
  m.groove_width_mm = ball.groove_width_mm;
  for (const sim::GrooveCircle& c : ball.circles) {
    const Eigen::Vector3d a = c.axis.normalized();
    const Eigen::Vector3d e1 = a.unitOrthogonal(), e2 = a.cross(e1);
    const double rho = c.angular_radius_rad;
    const double length = 2 * std::numbers::pi * ball.radius_mm * std::sin(rho);
    const int n = std::max(8, static_cast<int>(std::ceil(length / spacing_mm)));
    std::vector<Eigen::Vector3d> line;
    for (int i = 0; i < n; ++i) {
      const double phi = 2 * std::numbers::pi * i / n;
      const Eigen::Vector3d p =
          std::cos(rho) * a + std::sin(rho) * (std::cos(phi) * e1 + std::sin(phi) * e2);
      line.push_back(ball.R_seat * (ball.radius_mm * p));
    }
    m.centrelines_B.push_back(std::move(line));
    m.closed.push_back(true);
  }
  return m;
}

inspection::CameraModel CameraModelOf(const Camera& camera) {
  inspection::CameraModel c;
  c.fx = camera.fx, c.fy = camera.fy, c.cx = camera.cx, c.cy = camera.cy;
  c.T_C_B = camera.T_C_B;
  return c;
}

}  // namespace inkcell::render
