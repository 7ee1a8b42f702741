#include "services/inspection/core/groove_model.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <optional>

#include "Eigen/Dense"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/file_util.h"
#include "common/json_util.h"
#include "common/rotation.h"
#include "common/spatial_grid.h"
#include "common/status_macros.h"
#include "nlohmann/json.hpp"

namespace inkcell::inspection {
namespace {

// The centrelines' segments on a grid of cells one groove width wide: Distance(p) is exact when a
// segment lies within a width of p, and at least a width otherwise.
class SegmentGrid {
 public:
  explicit SegmentGrid(const GrooveModel& m)
      : width_(m.groove_width_mm), lo_(-(m.radius_mm + 2 * m.groove_width_mm)) {
    n_ = static_cast<int>(std::ceil(-2 * lo_ / width_)) + 1;
    cells_.resize(static_cast<std::size_t>(n_) * n_ * n_);
    for (std::size_t c = 0; c < m.centrelines_B.size(); ++c) {
      const auto& line = m.centrelines_B[c];
      const std::size_t segments = m.closed[c] ? line.size() : line.size() - 1;
      for (std::size_t i = 0; i < segments; ++i) {
        const Eigen::Vector3d& a = line[i];
        const Eigen::Vector3d& b = line[(i + 1) % line.size()];
        const int id = static_cast<int>(a_.size());
        a_.push_back(a);
        b_.push_back(b);
        const Eigen::Vector3d lo = a.cwiseMin(b).array() - width_;
        const Eigen::Vector3d hi = a.cwiseMax(b).array() + width_;
        int l[3], h[3];
        for (int k = 0; k < 3; ++k) l[k] = Cell(lo[k]), h[k] = Cell(hi[k]);
        for (int z = l[2]; z <= h[2]; ++z)
          for (int y = l[1]; y <= h[1]; ++y)
            for (int x = l[0]; x <= h[0]; ++x) cells_[Index(x, y, z)].push_back(id);
      }
    }
  }

  double Distance(const Eigen::Vector3d& p) const {
    double best = width_ * width_;
    for (int id : cells_[Index(Cell(p.x()), Cell(p.y()), Cell(p.z()))]) {
      const Eigen::Vector3d ab = b_[id] - a_[id];
      const double len2 = ab.squaredNorm();
      const double t = len2 > 0 ? std::clamp((p - a_[id]).dot(ab) / len2, 0.0, 1.0) : 0.0;
      best = std::min(best, (a_[id] + t * ab - p).squaredNorm());
    }
    return std::sqrt(best);
  }

 private:
  int Cell(double v) const {
    return std::clamp(static_cast<int>(std::floor((v - lo_) / width_)), 0, n_ - 1);
  }
  std::size_t Index(int x, int y, int z) const {
    return (static_cast<std::size_t>(z) * n_ + y) * n_ + x;
  }
  double width_, lo_;
  int n_ = 0;
  std::vector<std::vector<int>> cells_;
  std::vector<Eigen::Vector3d> a_, b_;
};

// Where the line of sight through image point (x, y) first meets the sphere of radius R about
// B's origin: the point (frame C), its distance from the camera along the ray, and the cosine
// between the ray back to the camera and the surface's normal there. nullopt: it misses.
struct SphereHit {
  Eigen::Vector3d p_C;
  double depth, cos_view;
};

std::optional<SphereHit> HitSphere(const CameraModel& cam, double R, double x, double y) {
  const Eigen::Vector3d c = cam.T_C_B.translation();
  const Eigen::Vector3d d =
      Eigen::Vector3d((x - cam.cx) / cam.fx, (y - cam.cy) / cam.fy, 1).normalized();
  const double dc = d.dot(c), disc = dc * dc - c.squaredNorm() + R * R;
  if (disc < 0) return std::nullopt;
  const double t = dc - std::sqrt(disc);
  const Eigen::Vector3d p = t * d;
  return SphereHit{p, t, -d.dot((p - c) / R)};
}

Eigen::Vector2d Project(const CameraModel& c, const Eigen::Vector3d& p_C) {
  return {c.fx * p_C.x() / p_C.z() + c.cx, c.fy * p_C.y() / p_C.z() + c.cy};
}

struct Sample {
  Eigen::Vector3d q_B, t_B;  // on the sphere; unit tangent
};

// Samples every `step` mm along the centrelines, projected onto the sphere, minus those within
// `near` mm of another groove (another centreline, or the same one more than 3 widths along).
std::vector<Sample> Samples(const GrooveModel& m, double step, double near) {
  struct Raw {
    Sample s;
    int line;
    double along, length;
  };
  std::vector<Raw> raw;
  for (std::size_t c = 0; c < m.centrelines_B.size(); ++c) {
    const auto& line = m.centrelines_B[c];
    const std::size_t segments = m.closed[c] ? line.size() : line.size() - 1;
    double length = 0;
    for (std::size_t i = 0; i < segments; ++i)
      length += (line[(i + 1) % line.size()] - line[i]).norm();
    double next = 0.5 * step, along = 0;
    for (std::size_t i = 0; i < segments; ++i) {
      const Eigen::Vector3d& a = line[i];
      const Eigen::Vector3d& b = line[(i + 1) % line.size()];
      const double len = (b - a).norm();
      if (len <= 0) continue;
      while (next < along + len) {
        const Eigen::Vector3d p = a + (next - along) / len * (b - a);
        raw.push_back(
            {{m.radius_mm * p.normalized(), (b - a) / len}, static_cast<int>(c), next, length});
        next += step;
      }
      along += len;
    }
  }
  // A grid of cells `near` wide for the neighbour test.
  if (!(near > 0)) {  // junction_widths 0: no sample is left out
    std::vector<Sample> all;
    for (const Raw& r : raw) all.push_back(r.s);
    return all;
  }
  std::vector<Eigen::Vector3f> points;
  points.reserve(raw.size());
  for (const Raw& r : raw) points.push_back(r.s.q_B.cast<float>());
  const SpatialGrid grid(points, static_cast<float>(near));
  const double same_line_skip = 3 * m.groove_width_mm;
  std::vector<Sample> out;
  for (std::size_t i = 0; i < raw.size(); ++i) {
    bool crowded = false;
    grid.ForEachWithin(points[i], static_cast<float>(near), [&](std::uint32_t j, float) {
      if (crowded || (raw[j].s.q_B - raw[i].s.q_B).norm() >= near) return;
      if (raw[j].line == raw[i].line) {
        double d = std::abs(raw[j].along - raw[i].along);
        if (m.closed[raw[i].line]) d = std::min(d, raw[i].length - d);
        if (d <= same_line_skip) return;
      }
      crowded = true;
    });
    if (!crowded) out.push_back(raw[i].s);
  }
  return out;
}

Eigen::Matrix3d Rotation(const Eigen::Vector3d& w) {
  const double a = w.norm();
  if (a < 1e-15) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(a, w / a).toRotationMatrix();
}

// Where one sample lies in the image under a pose, with its band's direction across.
struct Seen {
  bool ok = false;
  Eigen::Vector2d u, across;  // image point; unit vector across the band
  double width_px = 0;
};

Seen See(const Sample& s, const CameraModel& cam, double half_width, double min_cos) {
  Seen v;
  const Eigen::Matrix3d& R = cam.T_C_B.linear();
  const Eigen::Vector3d c = cam.T_C_B.translation();
  const Eigen::Vector3d n = R * s.q_B.normalized();
  const Eigen::Vector3d q = c + R * s.q_B;
  if (q.z() <= 0 || -q.normalized().dot(n) < min_cos) return v;
  const Eigen::Vector3d t = R * s.t_B, side = t.cross(n).normalized();
  const Eigen::Vector2d a = Project(cam, q + half_width * side),
                        b = Project(cam, q - half_width * side);
  // Across the band is perpendicular to its image, not along the side vector's image (they part
  // with the obliquity): a slide along the band must not read as an offset.
  const Eigen::Vector2d along =
      Project(cam, q + 0.5 * half_width * t) - Project(cam, q - 0.5 * half_width * t);
  if (!(along.norm() > 1e-9)) return v;
  v.across = Eigen::Vector2d(-along.y(), along.x()).normalized();
  if (v.across.dot(a - b) < 0) v.across = -v.across;
  v.width_px = v.across.dot(a - b);
  if (!(v.width_px > 0.5)) return v;
  // The band's middle in the image: perspective makes it the middle of its edges' images, not the
  // centreline's.
  v.u = 0.5 * (a + b);
  v.ok = true;
  return v;
}

// The correction from `prior` to `now`: the rotation vector of the ball about its centre and the
// translation of its centre (camera frame, rad and mm), as Moved applies them.
Eigen::Matrix<double, 6, 1> Correction(const CameraModel& prior, const CameraModel& now) {
  const Eigen::AngleAxisd aa(
      Eigen::Matrix3d(now.T_C_B.linear() * prior.T_C_B.linear().transpose()));
  Eigen::Matrix<double, 6, 1> x;
  x << aa.angle() * aa.axis(), now.T_C_B.translation() - prior.T_C_B.translation();
  return x;
}

// The ball rotated by w about its centre and moved by t (camera frame).
CameraModel Moved(const CameraModel& cam, const Eigen::Vector3d& w, const Eigen::Vector3d& t) {
  CameraModel m = cam;
  m.T_C_B.linear() = Rotation(w) * cam.T_C_B.linear();
  m.T_C_B.translation() = cam.T_C_B.translation() + t;
  return m;
}

}  // namespace

absl::Status GrooveModel::Validate() const {
  if (!(radius_mm > 0 && radius_mm < 1e4) ||
      !(groove_width_mm > 0 && groove_width_mm < radius_mm)) {
    return absl::InvalidArgumentError(
        absl::StrCat("groove model: radius_mm ", radius_mm, " and groove_width_mm ",
                     groove_width_mm, " must be positive, the width below the radius"));
  }
  if (centrelines_B.empty() || closed.size() != centrelines_B.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat("groove model: ", centrelines_B.size(), " centrelines and ", closed.size(),
                     " closed flags (need at least one centreline and a flag each)"));
  }
  for (std::size_t c = 0; c < centrelines_B.size(); ++c) {
    if (centrelines_B[c].size() < 2) {
      return absl::InvalidArgumentError(
          absl::StrCat("groove model: centreline ", c, " has fewer than 2 points"));
    }
    for (const Eigen::Vector3d& p : centrelines_B[c]) {
      if (!p.allFinite() || std::abs(p.norm() - radius_mm) > 0.1 * radius_mm) {
        return absl::InvalidArgumentError(absl::StrFormat(
            "groove model: centreline %zu has a point (%g, %g, %g) not within 10 %% of the "
            "sphere of radius %g mm (frame B is centred on the ball)",
            c, p.x(), p.y(), p.z(), radius_mm));
      }
    }
  }
  return absl::OkStatus();
}

namespace {

// The pinhole's own checks, shared by the camera model and the station's calibration.
absl::Status IntrinsicsStatus(absl::string_view what, double fx, double fy, double cx, double cy) {
  if (!(fx > 0 && fy > 0 && fx < 1e6 && fy < 1e6) || !std::isfinite(cx) || !std::isfinite(cy)) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": fx ", fx, ", fy ", fy, ", cx ", cx,
                                                   ", cy ", cy,
                                                   ": need finite intrinsics, fx and fy > 0"));
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status CameraModel::Validate() const {
  INKCELL_RETURN_IF_ERROR(IntrinsicsStatus("camera model", fx, fy, cx, cy));
  if (!T_C_B.matrix().allFinite()) {
    return absl::InvalidArgumentError("camera model: T_C_B is not finite");
  }
  if (!IsProperRotation(T_C_B.linear())) {
    return absl::InvalidArgumentError("camera model: T_C_B's rotation is not a rotation");
  }
  if (!(T_C_B.translation().z() > 0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("camera model: the ball's centre is not in front of the camera (z ",
                     T_C_B.translation().z(), " mm)"));
  }
  return absl::OkStatus();
}

absl::Status CameraCalibration::Validate() const {
  if (width < 16 || height < 16 || width > 20000 || height > 20000) {
    return absl::InvalidArgumentError(absl::StrCat("camera calibration: image size ", width, " x ",
                                                   height, " px: need 16..20000 each way"));
  }
  INKCELL_RETURN_IF_ERROR(IntrinsicsStatus("camera calibration", fx, fy, cx, cy));
  if (!T_W_C.matrix().allFinite() || !IsProperRotation(T_W_C.linear())) {
    return absl::InvalidArgumentError("camera calibration: T_W_C is not a finite rigid transform");
  }
  return absl::OkStatus();
}

absl::StatusOr<CameraModel> CameraCalibration::ModelFor(const Eigen::Isometry3d& T_W_B) const {
  // The model's own checks cover the intrinsics, the rotation and the ball in front.
  CameraModel m{.fx = fx, .fy = fy, .cx = cx, .cy = cy, .T_C_B = T_W_C.inverse() * T_W_B};
  if (absl::Status s = m.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("the ball at T_W_B seen from the calibrated camera: ", s.message()));
  }
  return m;
}

absl::StatusOr<GrooveModel> GrooveModelFromCurves(
    const std::vector<std::vector<Eigen::Vector3d>>& points_B, const std::vector<bool>& closed,
    double radius_mm, double groove_width_mm, double spacing_mm) {
  if (closed.size() != points_B.size()) {
    return absl::InvalidArgumentError("groove model from curves: one closed flag per curve");
  }
  if (!(spacing_mm > 0 && spacing_mm <= 2)) {
    return absl::InvalidArgumentError(
        absl::StrCat("groove model from curves: spacing ", spacing_mm, " mm: need (0, 2]"));
  }
  GrooveModel m;
  m.radius_mm = radius_mm;
  m.groove_width_mm = groove_width_mm;
  for (std::size_t c = 0; c < points_B.size(); ++c) {
    std::vector<Eigen::Vector3d> on;  // groove floor → the sphere
    on.reserve(points_B[c].size());
    for (std::size_t i = 0; i < points_B[c].size(); ++i) {
      const Eigen::Vector3d& p = points_B[c][i];
      if (!p.allFinite() || p.norm() < 1e-9) {
        return absl::InvalidArgumentError(
            absl::StrCat("groove model from curves: curve ", c, " point ", i, " is not finite"));
      }
      on.push_back(p * (radius_mm / p.norm()));
    }
    // Thinned, but never past spacing_mm: a point is kept when the next would be too far; the
    // first and the last always.
    std::vector<Eigen::Vector3d> line;
    for (std::size_t i = 0; i < on.size(); ++i) {
      if (line.empty() || i + 1 == on.size() || (on[i + 1] - line.back()).norm() > spacing_mm) {
        line.push_back(on[i]);
      }
    }
    m.centrelines_B.push_back(std::move(line));
    m.closed.push_back(closed[c]);
  }
  if (absl::Status s = m.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("groove model from curves: ", s.message()));
  }
  return m;
}

absl::Status GroovePoseOptions::Validate() const {
  if (!(sample_mm > 0.1 && sample_mm <= 20) || iterations < 1 || iterations > 100 ||
      !(max_view_deg > 0 && max_view_deg < 90) || !(junction_widths >= 0) ||
      !(max_rotation_deg > 0) || !(max_shift_mm > 0) || min_samples < 6 ||
      !(min_seen_share >= 0 && min_seen_share <= 1) ||
      !(max_rms_widths > 0 && max_rms_widths < 1) || !(prior_rotation_deg > 0) ||
      !(prior_shift_mm > 0) || !(residual_px > 0) ||
      !(edge_check_view_deg > 0 && edge_check_view_deg <= 90)) {
    return absl::InvalidArgumentError(
        "groove pose options: need 0.1 < sample_mm ≤ 20, 1 ≤ iterations ≤ 100, 0 < max_view_deg "
        "< 90, junction_widths ≥ 0, positive bounds, min_samples ≥ 6, min_seen_share in [0, 1], "
        "0 < max_rms_widths < 1, positive prior errors and residual_px, edge_check_view_deg in "
        "(0, 90]");
  }
  return absl::OkStatus();
}

namespace {

// The file at `path` read whole and parsed; a parse error with the file's path in front.
template <typename Parse>
auto ReadFile(const std::string& path, Parse parse) -> decltype(parse(std::string())) {
  INKCELL_ASSIGN_OR_RETURN(const std::string text, ReadFileToString(path));
  auto parsed = parse(text);
  if (!parsed.ok()) {
    return absl::Status(parsed.status().code(),
                        absl::StrCat(path, ": ", parsed.status().message()));
  }
  return parsed;
}

absl::StatusOr<GrooveModel> GrooveModelFromJson(const nlohmann::json& j) {
  if (!j.is_object()) return absl::InvalidArgumentError("not a JSON object");
  GrooveModel m;
  INKCELL_ASSIGN_OR_RETURN(m.radius_mm, JsonNumber(j, "radius_mm", ""));
  INKCELL_ASSIGN_OR_RETURN(m.groove_width_mm, JsonNumber(j, "groove_width_mm", ""));
  INKCELL_ASSIGN_OR_RETURN(const nlohmann::json* lines, JsonMember(j, "centrelines_B", ""));
  if (!lines->is_array()) return absl::InvalidArgumentError("centrelines_B: not an array");
  for (std::size_t c = 0; c < lines->size(); ++c) {
    const nlohmann::json& line = (*lines)[c];
    if (!line.is_array()) {
      return absl::InvalidArgumentError(absl::StrCat("centrelines_B[", c, "]: not an array"));
    }
    std::vector<Eigen::Vector3d> pts;
    for (const nlohmann::json& p : line) {
      INKCELL_ASSIGN_OR_RETURN(const Eigen::Vector3d v,
                               Vector3FromJson(p, absl::StrCat("centrelines_B[", c, "]")));
      pts.push_back(v);
    }
    m.centrelines_B.push_back(std::move(pts));
  }
  INKCELL_ASSIGN_OR_RETURN(const nlohmann::json* closed, JsonMember(j, "closed", ""));
  if (!closed->is_array()) return absl::InvalidArgumentError("closed: not an array");
  for (const nlohmann::json& c : *closed) {
    if (!c.is_boolean()) return absl::InvalidArgumentError("closed: not true or false");
    m.closed.push_back(c.get<bool>());
  }
  INKCELL_RETURN_IF_ERROR(m.Validate());
  return m;
}

// fx, fy, cx, cy of a camera file into `c` (a CameraModel or a CameraCalibration).
template <typename Camera>
absl::Status ReadIntrinsics(const nlohmann::json& j, Camera& c) {
  INKCELL_ASSIGN_OR_RETURN(c.fx, JsonNumber(j, "fx", ""));
  INKCELL_ASSIGN_OR_RETURN(c.fy, JsonNumber(j, "fy", ""));
  INKCELL_ASSIGN_OR_RETURN(c.cx, JsonNumber(j, "cx", ""));
  INKCELL_ASSIGN_OR_RETURN(c.cy, JsonNumber(j, "cy", ""));
  return absl::OkStatus();
}

absl::StatusOr<CameraModel> CameraModelFromJson(const nlohmann::json& j) {
  if (!j.is_object()) return absl::InvalidArgumentError("not a JSON object");
  CameraModel c;
  INKCELL_RETURN_IF_ERROR(ReadIntrinsics(j, c));
  INKCELL_ASSIGN_OR_RETURN(const nlohmann::json* T, JsonMember(j, "T_C_B", ""));
  INKCELL_ASSIGN_OR_RETURN(c.T_C_B, IsometryFromJson(*T, "T_C_B"));
  INKCELL_RETURN_IF_ERROR(c.Validate());
  return c;
}

}  // namespace

absl::StatusOr<GrooveModel> ParseGrooveModel(absl::string_view json) {
  return GrooveModelFromJson(nlohmann::json::parse(json, nullptr, false));
}

absl::StatusOr<CameraModel> ParseCameraModel(absl::string_view json) {
  return CameraModelFromJson(nlohmann::json::parse(json, nullptr, false));
}

absl::StatusOr<CameraCalibration> ParseCameraCalibration(absl::string_view json) {
  const nlohmann::json j = nlohmann::json::parse(json, nullptr, false);
  if (!j.is_object()) return absl::InvalidArgumentError("not a JSON object");
  CameraCalibration c;
  for (auto [key, out] : {std::pair{"width", &c.width}, std::pair{"height", &c.height}}) {
    INKCELL_ASSIGN_OR_RETURN(const std::uint64_t n, JsonCount(j, key, ""));
    if (n > 20000) return absl::InvalidArgumentError(absl::StrCat(key, ": ", n, " px"));
    *out = static_cast<int>(n);
  }
  INKCELL_RETURN_IF_ERROR(ReadIntrinsics(j, c));
  INKCELL_ASSIGN_OR_RETURN(const nlohmann::json* T, JsonMember(j, "T_W_C", ""));
  INKCELL_ASSIGN_OR_RETURN(c.T_W_C, IsometryFromJson(*T, "T_W_C"));
  INKCELL_RETURN_IF_ERROR(
      JsonOnlyKeys(j, {"width", "height", "fx", "fy", "cx", "cy", "T_W_C"}, ""));
  INKCELL_RETURN_IF_ERROR(c.Validate());
  return c;
}

absl::StatusOr<CameraCalibration> ReadCameraCalibration(const std::string& path) {
  return ReadFile(path, [](const std::string& text) { return ParseCameraCalibration(text); });
}

std::string CameraCalibrationJson(const CameraCalibration& c) {
  return nlohmann::json{{"width", c.width},
                        {"height", c.height},
                        {"fx", c.fx},
                        {"fy", c.fy},
                        {"cx", c.cx},
                        {"cy", c.cy},
                        {"T_W_C", ToJson(c.T_W_C)}}
             .dump(1) +
         "\n";
}

absl::StatusOr<GrooveModel> ReadGrooveModel(const std::string& path) {
  return ReadFile(path, [](const std::string& text) { return ParseGrooveModel(text); });
}

absl::StatusOr<CameraModel> ReadCameraModel(const std::string& path) {
  return ReadFile(path, [](const std::string& text) { return ParseCameraModel(text); });
}

std::string GrooveModelJson(const GrooveModel& m) {
  nlohmann::json lines = nlohmann::json::array();
  for (const auto& line : m.centrelines_B) {
    nlohmann::json pts = nlohmann::json::array();
    for (const Eigen::Vector3d& p : line) pts.push_back(ToJson(p));
    lines.push_back(std::move(pts));
  }
  return nlohmann::json{{"radius_mm", m.radius_mm},
                        {"groove_width_mm", m.groove_width_mm},
                        {"centrelines_B", std::move(lines)},
                        {"closed", m.closed}}
             .dump() +
         "\n";
}

std::string CameraModelJson(const CameraModel& c) {
  return nlohmann::json{
             {"fx", c.fx}, {"fy", c.fy}, {"cx", c.cx}, {"cy", c.cy}, {"T_C_B", ToJson(c.T_C_B)}}
             .dump(1) +
         "\n";
}

absl::StatusOr<GroovePose> FitGroovePose(const GreyImage& fraction, const PixelBox& box,
                                         const Mask& inspected, const GrooveModel& model,
                                         const CameraModel& prior, const GroovePoseOptions& o) {
  if (absl::Status s = model.Validate(); !s.ok()) return s;
  if (absl::Status s = prior.Validate(); !s.ok()) return s;
  if (absl::Status s = o.Validate(); !s.ok()) return s;
  if (fraction.width != box.width || fraction.height != box.height ||
      inspected.width != box.width || inspected.height != box.height) {
    return absl::InvalidArgumentError("groove pose: the fraction, the mask and the box differ");
  }
  const double w = model.groove_width_mm;
  const std::vector<Sample> samples = Samples(model, o.sample_mm, o.junction_widths * w);
  const double min_cos = std::cos(o.max_view_deg * std::numbers::pi / 180);
  auto inside = [&](const Eigen::Vector2d& u) {
    const int x = static_cast<int>(std::lround(u.x())) - box.x0,
              y = static_cast<int>(std::lround(u.y())) - box.y0;
    return x >= 0 && y >= 0 && x < box.width && y < box.height && inspected.at(x, y);
  };
  GroovePose pose;
  pose.camera = prior;
  const double fd_rot = 1e-5, fd_mm = 1e-3;
  std::vector<double> residuals;
  for (int it = 0; it < o.iterations; ++it) {
    Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Zero();
    Eigen::Matrix<double, 6, 1> b = Eigen::Matrix<double, 6, 1>::Zero();
    residuals.clear();
    double width_sum = 0;
    int in_view = 0;
    CameraModel moved[6];
    for (int k = 0; k < 6; ++k) {
      Eigen::Vector3d dw = Eigen::Vector3d::Zero(), dt = Eigen::Vector3d::Zero();
      (k < 3 ? dw : dt)[k % 3] = k < 3 ? fd_rot : fd_mm;
      moved[k] = Moved(pose.camera, dw, dt);
    }
    for (const Sample& s : samples) {
      const Seen v = See(s, pose.camera, 0.5 * w, min_cos);
      if (!v.ok) continue;
      // The observed band's centre across: the centroid of its profile over ±1.25 widths.
      const double half = 1.25 * v.width_px, step = std::max(0.25, v.width_px / 40);
      if (!inside(v.u + half * v.across) || !inside(v.u - half * v.across)) continue;
      ++in_view;
      double sum = 0, moment = 0, ends = 0;
      const int steps = static_cast<int>(std::ceil(half / step));
      for (int k = -steps; k <= steps; ++k) {  // symmetric about u
        const Eigen::Vector2d p = v.u + k * step * v.across;
        const double f = Bilinear(fraction, p.x() - box.x0, p.y() - box.y0);
        sum += f, moment += f * k * step;
        if (std::abs(k) >= steps - 1) ends = std::max(ends, f);
      }
      const double observed_px = sum * step;
      // A profile that is no one band: an unseen groove, a panel taken for groove, the holder,
      // or another groove reaching into the window (its ends are not clear panel).
      if (observed_px < 0.5 * v.width_px || observed_px > 1.2 * v.width_px || ends > 0.05) {
        continue;
      }
      const double r = moment / sum;
      Eigen::Matrix<double, 6, 1> J;
      for (int k = 0; k < 6; ++k) {
        const Seen m = See(s, moved[k], 0.5 * w, 0.0);
        J[k] = m.ok ? v.across.dot(m.u - v.u) / (k < 3 ? fd_rot : fd_mm) : 0.0;
      }
      // Huber weights: a sample off by more than a tenth of a width counts as that.
      const double k_huber = std::max(0.5, 0.1 * v.width_px);
      const double wt = std::abs(r) <= k_huber ? 1.0 : k_huber / std::abs(r);
      A += wt * J * J.transpose();
      b += wt * J * r;
      residuals.push_back(r);
      width_sum += v.width_px;
    }
    pose.samples = static_cast<int>(residuals.size());
    pose.seen_share = in_view > 0 ? static_cast<double>(pose.samples) / in_view : 0.0;
    if (pose.samples < o.min_samples) break;
    pose.groove_width_px = width_sum / pose.samples;
    // The camera model is a measurement too (MAP, not least squares alone): the correction so
    // far, x, is held to the calibration's error. It matters only where the image cannot tell
    // poses apart — a turn of the ball about an axis across the view and a shift that undoes
    // it move a front patch of grooves alike — and keeps the fit from sliding along that valley.
    const Eigen::Matrix<double, 6, 1> x = Correction(prior, pose.camera);
    const double s2 = o.residual_px * o.residual_px;
    const double w_rot = s2 / std::pow(o.prior_rotation_deg * std::numbers::pi / 180, 2),
                 w_shift = s2 / (o.prior_shift_mm * o.prior_shift_mm);
    for (int k = 0; k < 6; ++k) {
      const double wk = k < 3 ? w_rot : w_shift;
      A(k, k) += wk + 1e-9 * A.trace() + 1e-12;
      b[k] -= wk * x[k];
    }
    const Eigen::Matrix<double, 6, 1> d = A.ldlt().solve(b);
    if (!d.allFinite()) break;
    pose.camera = Moved(pose.camera, d.head<3>(), d.tail<3>());
    pose.iterations = it + 1;
    if (d.head<3>().norm() < 1e-7 && d.tail<3>().norm() < 1e-4) break;
  }
  if (pose.samples < o.min_samples) {
    return absl::FailedPreconditionError(absl::StrFormat(
        "the scan's grooves are seen as bands at %d places in the image, need %d: the camera "
        "model or the ball's pose is wrong, or the grooves are not visible",
        pose.samples, o.min_samples));
  }
  if (pose.seen_share < o.min_seen_share) {
    return absl::FailedPreconditionError(absl::StrFormat(
        "of the scan's grooves in view on the inspected disc, %.0f %% are grooves in the image "
        "(need %.0f %%): another ball's grooves, or a wrong camera model",
        100 * pose.seen_share, 100 * o.min_seen_share));
  }
  double ss = 0;
  for (double r : residuals) ss += r * r;
  pose.rms_px = std::sqrt(ss / residuals.size());
  const Eigen::Matrix<double, 6, 1> correction = Correction(prior, pose.camera);
  pose.rotation_deg = correction.head<3>().norm() * 180 / std::numbers::pi;
  pose.shift_mm = correction.tail<3>().norm();
  if (pose.rotation_deg > o.max_rotation_deg || pose.shift_mm > o.max_shift_mm) {
    return absl::FailedPreconditionError(absl::StrFormat(
        "the scan's grooves fit the image only with the ball turned %.2f deg and moved %.1f mm "
        "from the camera model's pose (at most %.1f deg, %.1f mm): another ball, or a wrong "
        "camera model",
        pose.rotation_deg, pose.shift_mm, o.max_rotation_deg, o.max_shift_mm));
  }
  if (pose.rms_px > o.max_rms_widths * pose.groove_width_px) {
    return absl::FailedPreconditionError(absl::StrFormat(
        "the scan's grooves lie %.2f px (rms) from the grooves in the image after the fit, more "
        "than %.0f %% of their %.1f px width: another ball's grooves, or a wrong camera model",
        pose.rms_px, 100 * o.max_rms_widths, pose.groove_width_px));
  }
  return pose;
}

GreyImage PhysicalGrooveFraction(const GrooveModel& model, const CameraModel& cam,
                                 const PixelBox& box) {
  GreyImage out{box.width, box.height,
                std::vector<float>(static_cast<std::size_t>(box.width) * box.height, 0.0f)};
  const SegmentGrid grid(model);
  const Eigen::Isometry3d T_B_C = cam.T_C_B.inverse();
  const double R = model.radius_mm, half = 0.5 * model.groove_width_mm;
  // The point of the ball a line of sight through (x, y) meets first, frame B; false: none.
  auto hit = [&](double x, double y, Eigen::Vector3d* p_B, double* depth, double* cos_view) {
    const std::optional<SphereHit> h = HitSphere(cam, R, x, y);
    if (!h) return false;
    *p_B = T_B_C * h->p_C;
    *depth = h->depth;
    *cos_view = std::max(h->cos_view, 1e-3);
    return true;
  };
  constexpr int kSub = 4;
  auto pixel = [&](int x, int y) {
    const double X = x + box.x0, Y = y + box.y0;
    Eigen::Vector3d p;
    double depth, cos_view;
    if (!hit(X, Y, &p, &depth, &cos_view)) return;
    const double d = grid.Distance(p);
    // The pixel's reach on the surface: half its diagonal, stretched by the obliquity.
    const double reach = 0.71 * depth / std::min(cam.fx, cam.fy) / cos_view;
    float& f = out.data[static_cast<std::size_t>(y) * box.width + x];
    if (d + reach <= half) {
      f = 1;
    } else if (d - reach >= half) {
      f = 0;
    } else {
      int in = 0;
      for (int sy = 0; sy < kSub; ++sy)
        for (int sx = 0; sx < kSub; ++sx) {
          Eigen::Vector3d q;
          double dq, cq;
          if (hit(X - 0.5 + (sx + 0.5) / kSub, Y - 0.5 + (sy + 0.5) / kSub, &q, &dq, &cq) &&
              grid.Distance(q) <= half) {
            ++in;
          }
        }
      f = static_cast<float>(in) / (kSub * kSub);
    }
  };
  // Blocks of 8 × 8 pixels wholly on the ball and farther from every centreline than the block
  // reaches on the surface (the distance is 1-Lipschitz; the block's reach is its corners' farthest
  // hit from its centre's, with a margin for the sphere's curvature) are panel: most of the
  // ball at a station's resolution. Grid distances are capped at a groove width, so a block that
  // reaches more than half a width is never skipped.
  constexpr int kBlock = 8;
  for (int by = 0; by < box.height; by += kBlock) {
    for (int bx = 0; bx < box.width; bx += kBlock) {
      const int x1 = std::min(bx + kBlock, box.width), y1 = std::min(by + kBlock, box.height);
      const double cx = 0.5 * (bx + x1 - 1) + box.x0, cy = 0.5 * (by + y1 - 1) + box.y0;
      Eigen::Vector3d centre = Eigen::Vector3d::Zero(), corner = Eigen::Vector3d::Zero();
      double depth, cos_view;
      bool panel = hit(cx, cy, &centre, &depth, &cos_view);
      double reach = 0;
      for (int k = 0; k < 4 && panel; ++k) {
        const double X = (k & 1 ? x1 - 1 : bx) + box.x0 + (k & 1 ? 0.5 : -0.5);
        const double Y = (k & 2 ? y1 - 1 : by) + box.y0 + (k & 2 ? 0.5 : -0.5);
        panel = hit(X, Y, &corner, &depth, &cos_view);
        reach = std::max(reach, (corner - centre).norm());
      }
      if (panel && grid.Distance(centre) - 1.1 * reach >= half) continue;  // all 0
      for (int y = by; y < y1; ++y)
        for (int x = bx; x < x1; ++x) pixel(x, y);
    }
  }
  return out;
}

Mask SeenWithin(const CameraModel& cam, double radius_mm, int width, int height,
                const PixelBox& box, double max_view_deg) {
  Mask m = MakeMask(width, height);
  const double min_cos = std::cos(max_view_deg * std::numbers::pi / 180);
  for (int y = std::max(0, box.y0); y < std::min(height, box.y0 + box.height); ++y) {
    for (int x = std::max(0, box.x0); x < std::min(width, box.x0 + box.width); ++x) {
      const std::optional<SphereHit> h = HitSphere(cam, radius_mm, x, y);
      if (h) m.Set(x, y, h->cos_view >= min_cos);
    }
  }
  return m;
}

}  // namespace inkcell::inspection
