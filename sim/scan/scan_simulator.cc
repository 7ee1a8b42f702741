#include "sim/scan/scan_simulator.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "common/json_util.h"
#include "common/random.h"
#include "common/status_macros.h"
#include "nlohmann/json.hpp"
#include "sim/scan/seam_layout.h"

namespace inkcell::sim {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDegToRad = kPi / 180.0;

// Fixed pose: the sphere centre the seed paper fitted (mm, frame S).
constexpr double kPaperCentreMm[3] = {145.15, -11.8859, -326.682};
// Random pose: centre uniform in this box (mm, frame S).
constexpr double kPoseXyHalfRangeMm = 200.0;
constexpr double kPoseZMinMm = 300.0;
constexpr double kPoseZMaxMm = 600.0;

constexpr int kPebbleWaves = 8;
constexpr int kBlobPoints = 300;
constexpr double kBlobSigmaMm = 2.0;
constexpr double kBlobMinOffsetMm = 10.0;
constexpr double kBlobMaxOffsetMm = 40.0;
constexpr double kOutlierBoxMarginMm = 30.0;
// One-sided view: the scanner looks from +Z of S and sees directions with z_S above this.
constexpr double kOneSidedMinZ = 0.05;
constexpr double kCentrelineSpacingMm = 0.25;
// Random candidate centres tried per logo before giving up.
constexpr int kLogoCandidates = 200'000;
// Lattice used to find panel centres (the direction farthest from every groove).
constexpr int kPanelLattice = 10'000;

// Independent random streams, so that e.g. changing `points` does not move the ball or its logos.
enum class Stream : std::uint64_t {
  kPose = 1,
  kPebble,
  kLogos,
  kDirections,
  kNoise,
  kOutliers,
  kBlobs,
  kShuffle,
  kPillow,
};

// The simulator's random streams: one per part, so changing e.g. the point count does not move
// the ball, its pose, its texture or its logos.
class Rng : public inkcell::Rng {
 public:
  Rng(std::uint64_t seed, Stream stream) : inkcell::Rng(seed, static_cast<std::uint64_t>(stream)) {}
};

double ClampedAcos(double c) { return std::acos(std::clamp(c, -1.0, 1.0)); }

// Distance (angle, rad) at which a point is out of every groove: half a width and a margin.
double GrooveReach(double radius_mm, double width_mm) { return 0.5 * width_mm / radius_mm + 0.01; }

double ProfileDepth(GrooveProfile profile, double d, double width, double depth) {
  if (d >= 0.5 * width) return 0.0;
  switch (profile) {
    case GrooveProfile::kU: {
      const double c = std::cos(kPi * d / width);
      return depth * c * c;
    }
    case GrooveProfile::kV:
      return depth * (1.0 - 2.0 * d / width);
    case GrooveProfile::kFlat: {
      if (d <= 0.25 * width) return depth;
      // cos² wall from the flat bottom (d = w/4) to the surface (d = w/2), zero slope at both ends.
      const double c = std::cos(kPi * (d - 0.25 * width) / (0.5 * width));
      return depth * c * c;
    }
  }
  return 0.0;
}

// The direction farthest from every groove (a panel centre) and its clearance (rad); with
// `antipodal`, the direction whose point and opposite point are both farthest (a gripper's two
// cups on one axis): the clearance is the smaller of the two. A fixed Fibonacci lattice (ties:
// first lattice point) then a pattern search, so it is deterministic.
std::pair<Eigen::Vector3d, double> FindPanelCentre(const SeamField& grooves,
                                                   bool antipodal = false) {
  auto clearance = [&](const Eigen::Vector3d& u) {
    return antipodal ? std::min(grooves.Clearance(u), grooves.Clearance(-u)) : grooves.Clearance(u);
  };
  const double golden_angle = kPi * (3.0 - std::sqrt(5.0));
  Eigen::Vector3d best(1, 0, 0);
  double best_clearance = -1;
  for (int i = 0; i < kPanelLattice; ++i) {
    const double z = 1.0 - (2.0 * i + 1.0) / kPanelLattice;
    const double s = std::sqrt(std::max(0.0, 1.0 - z * z));
    const double phi = golden_angle * i;
    const Eigen::Vector3d u(s * std::cos(phi), s * std::sin(phi), z);
    const double c = clearance(u);
    if (c > best_clearance) {
      best_clearance = c;
      best = u;
    }
  }
  // The clearance is a min of distances (ridges), so probe many directions per step.
  constexpr int kDirections = 24;
  for (double step = 1.0 * kDegToRad; step > 1e-7;) {
    const Eigen::Vector3d e1 = best.unitOrthogonal();
    const Eigen::Vector3d e2 = best.cross(e1);
    bool improved = false;
    for (int k = 0; k < kDirections; ++k) {
      const double a = 2.0 * kPi * k / kDirections;
      const Eigen::Vector3d u = (best + step * (std::cos(a) * e1 + std::sin(a) * e2)).normalized();
      const double c = clearance(u);
      if (c > best_clearance) {
        best_clearance = c;
        best = u;
        improved = true;
        break;
      }
    }
    if (!improved) step *= 0.5;
  }
  return {best, best_clearance};
}

// A hidden spherical cap, frame B.
struct Cap {
  Eigen::Vector3d centre;
  double radius_rad = 0;
  double cos_radius = 1;
};

Cap MakeCap(const Eigen::Vector3d& centre, double radius_rad) {
  return {centre, radius_rad, std::cos(radius_rad)};
}

// Logos: random candidate centres (seeded), first that fits. A logo fits when every point of it
// is at least groove_width from every groove centreline and from every other hidden cap.
absl::StatusOr<std::vector<Cap>> PlaceLogos(const ScanSimOptions& o, const SeamField& grooves,
                                            const std::vector<Cap>& fixed_caps) {
  std::vector<Cap> logos;
  if (o.logos == 0) return logos;
  const double alpha = o.logo_radius_deg * kDegToRad;
  const double margin = o.groove_width_mm / o.radius_mm;  // groove_width as an angle on the ball
  Rng rng(o.seed, Stream::kLogos);
  for (int k = 0; k < o.logos; ++k) {
    bool placed = false;
    for (int t = 0; t < kLogoCandidates && !placed; ++t) {
      const Eigen::Vector3d c = rng.UnitVector();
      if (grooves.Clearance(c) - alpha < margin) continue;
      bool apart = true;
      const std::vector<Cap>& placed_logos = logos;
      for (const std::vector<Cap>* caps : {&fixed_caps, &placed_logos}) {
        for (const Cap& other : *caps) {
          if (ClampedAcos(c.dot(other.centre)) < alpha + other.radius_rad + margin) apart = false;
        }
      }
      if (!apart) continue;
      logos.push_back(MakeCap(c, alpha));
      placed = true;
    }
    if (!placed) {
      const double max_single = (FindPanelCentre(grooves).second - margin) / kDegToRad;
      return absl::InvalidArgumentError(absl::StrCat(
          "logo_radius_deg = ", o.logo_radius_deg, ": logo ", k + 1, " of logos = ", o.logos,
          " does not fit in the panels of pattern '", GroovePatternName(o.pattern),
          "' (each logo must stay groove_width_mm = ", o.groove_width_mm,
          " away from every groove, other logo and the holder cap); a single logo fits up to ",
          std::max(0.0, max_single), " deg"));
    }
  }
  return logos;
}

// A plane wave of the pebble texture.
struct PebbleWave {
  Eigen::Vector3d k;  // wave vector, rad/mm, frame B
  double phase = 0;
};

// Whether the ball is clamped in a gripper (ScanSimOptions::clamp_axis_S).
bool Clamped(const ScanSimOptions& o) { return !o.random_pose && o.clamp_axis_S.squaredNorm() > 0; }

// `clamp_B`: the clamped panel pair's axis in B (Clamped only).
Eigen::Isometry3d MakePose(const ScanSimOptions& o, const Eigen::Vector3d& clamp_B) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  if (!o.random_pose && !o.random_rotation) {
    T.translation() = Eigen::Vector3d(kPaperCentreMm[0], kPaperCentreMm[1], kPaperCentreMm[2]);
    return T;
  }
  Rng rng(o.seed, Stream::kPose);
  // Shoemake's uniform random unit quaternion.
  const double u1 = rng.Uniform();
  const double a2 = 2.0 * kPi * rng.Uniform();
  const double a3 = 2.0 * kPi * rng.Uniform();
  const double s1 = std::sqrt(1.0 - u1);
  const double s2 = std::sqrt(u1);
  const Eigen::Quaterniond q(s2 * std::cos(a3), s1 * std::sin(a2), s1 * std::cos(a2),
                             s2 * std::sin(a3));
  T.linear() = q.normalized().toRotationMatrix();
  if (Clamped(o)) {
    // Clamped on the panel pair farthest from every groove: that axis of B along the gripper's,
    // turned about it by the random quaternion's angle a2.
    const Eigen::Matrix3d onto =
        Eigen::Quaterniond::FromTwoVectors(clamp_B, o.clamp_axis_S.normalized()).toRotationMatrix();
    T.linear() = Eigen::AngleAxisd(a2, o.clamp_axis_S.normalized()).toRotationMatrix() * onto;
  }
  if (!o.random_pose) {  // random orientation at the fixed position (a ball on a fixed holder)
    T.translation() = Eigen::Vector3d(kPaperCentreMm[0], kPaperCentreMm[1], kPaperCentreMm[2]);
    return T;
  }
  T.translation() = Eigen::Vector3d(rng.Uniform(-kPoseXyHalfRangeMm, kPoseXyHalfRangeMm),
                                    rng.Uniform(-kPoseXyHalfRangeMm, kPoseXyHalfRangeMm),
                                    rng.Uniform(kPoseZMinMm, kPoseZMaxMm));
  return T;
}

TrueCentreline SampleCentreline(const Seam& seam, double radius_mm, const Eigen::Vector3d& axes,
                                const Eigen::Isometry3d& T_S_B) {
  TrueCentreline line;
  line.name = seam.name;
  line.closed = seam.closed;
  line.points.reserve(seam.dirs.size());
  for (const Eigen::Vector3d& u : seam.dirs) {
    line.points.push_back(T_S_B * (radius_mm * axes.cwiseProduct(u)));
  }
  return line;
}

// A circle (axis, angular radius) as a closed seam starting at the point nearest +X (the pole
// for the rings), so the samples have a fixed origin.
Seam CircleSeam(const GrooveCircle& c, double spacing_rad) {
  const Eigen::Vector3d a = c.axis.normalized();
  Eigen::Vector3d e1 = Eigen::Vector3d::UnitX() - a.x() * a;
  e1 = e1.norm() > 1e-6 ? e1.normalized() : a.unitOrthogonal();
  const Eigen::Vector3d e2 = a.cross(e1);
  const double rho = c.angular_radius_rad;
  Seam s;
  s.name = c.name;
  s.closed = true;
  const int n = std::max(8, static_cast<int>(std::ceil(2.0 * kPi * std::sin(rho) / spacing_rad)));
  for (int i = 0; i < n; ++i) {
    const double t = 2.0 * kPi * i / n;
    s.dirs.push_back(std::cos(rho) * a + std::sin(rho) * (std::cos(t) * e1 + std::sin(t) * e2));
  }
  return s;
}

// A closed seam through the unit vectors f(t), t ∈ [0, 1).
template <typename F>
Seam ClosedSeam(std::string name, F&& f, double spacing_rad) {
  Seam s;
  s.name = std::move(name);
  s.closed = true;
  s.dirs = SampleClosedCurve(std::forward<F>(f), spacing_rad);
  return s;
}

// A seam at latitude lat(φ) above ring-1 (the XY great circle), φ the longitude from +X.
template <typename Lat>
Seam LatitudeSeam(std::string name, Lat lat, double spacing_rad) {
  return ClosedSeam(
      std::move(name),
      [&](double t) {
        const double phi = 2.0 * kPi * t, th = lat(phi);
        return Eigen::Vector3d(std::cos(th) * std::cos(phi), std::cos(th) * std::sin(phi),
                               std::sin(th));
      },
      spacing_rad);
}

// A loop about `axis` whose angular radius varies with the azimuth ψ about it: rho(ψ).
template <typename Rho>
Seam WavyLoop(std::string name, const Eigen::Vector3d& axis, Rho rho, double spacing_rad) {
  const Eigen::Vector3d a = axis.normalized();
  Eigen::Vector3d e1 = Eigen::Vector3d::UnitX() - a.x() * a;
  e1 = e1.norm() > 1e-6 ? e1.normalized() : a.unitOrthogonal();
  const Eigen::Vector3d e2 = a.cross(e1);
  return ClosedSeam(
      std::move(name),
      [&](double t) {
        const double psi = 2.0 * kPi * t, r = rho(psi);
        return Eigen::Vector3d(std::cos(r) * a +
                               std::sin(r) * (std::cos(psi) * e1 + std::sin(psi) * e2));
      },
      spacing_rad);
}

// Barycentric descent through an icosphere: the triangle of the level-`levels` subdivision
// whose spherical triangle contains a direction, and the surface as flat facets over it.
class Icosphere {
 public:
  explicit Icosphere(int levels) {
    const double t = (1.0 + std::sqrt(5.0)) / 2.0;
    const double base[12][3] = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0},
                                {0, -1, t}, {0, 1, t}, {0, -1, -t}, {0, 1, -t},
                                {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
    for (const auto& v : base) verts_.push_back(Eigen::Vector3d(v[0], v[1], v[2]).normalized());
    const int f0[20][3] = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                           {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                           {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                           {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
    for (const auto& f : f0) faces_.push_back({{f[0], f[1], f[2]}, -1});
    std::vector<int> level = {};
    for (int i = 0; i < 20; ++i) level.push_back(i);
    absl::flat_hash_map<std::uint64_t, int> mid;
    auto midpoint = [&](int a, int b) {
      const std::uint64_t key = (static_cast<std::uint64_t>(std::min(a, b)) << 32) |
                                static_cast<std::uint32_t>(std::max(a, b));
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      verts_.push_back((verts_[a] + verts_[b]).normalized());
      const int id = static_cast<int>(verts_.size()) - 1;
      mid.emplace(key, id);
      return id;
    };
    for (int l = 0; l < levels; ++l) {
      std::vector<int> next;
      for (int fi : level) {
        const auto v = faces_[fi].v;
        const int ab = midpoint(v[0], v[1]), bc = midpoint(v[1], v[2]), ca = midpoint(v[2], v[0]);
        faces_[fi].child = static_cast<int>(faces_.size());
        for (const auto& c : {std::array<int, 3>{v[0], ab, ca}, std::array<int, 3>{ab, v[1], bc},
                              std::array<int, 3>{ca, bc, v[2]}, std::array<int, 3>{ab, bc, ca}}) {
          faces_.push_back({c, -1});
          next.push_back(static_cast<int>(faces_.size()) - 1);
        }
      }
      level = std::move(next);
    }
  }
  const std::vector<Eigen::Vector3d>& vertices() const { return verts_; }
  /// Vertex indices of the finest triangle containing direction u.
  std::array<int, 3> Locate(const Eigen::Vector3d& u) const {
    int f = 0;
    for (int i = 0; i < 20; ++i) {
      if (Inside(i, u)) {
        f = i;
        break;
      }
    }
    while (faces_[f].child >= 0) {
      int next = faces_[f].child + 3;  // the middle child when no corner child holds u
      for (int k = 0; k < 3; ++k) {
        if (Inside(faces_[f].child + k, u)) {
          next = faces_[f].child + k;
          break;
        }
      }
      f = next;
    }
    return faces_[f].v;
  }

 private:
  struct Face {
    std::array<int, 3> v;
    int child;
  };
  bool Inside(int f, const Eigen::Vector3d& u) const {
    const auto& v = faces_[f].v;
    const Eigen::Vector3d &a = verts_[v[0]], &b = verts_[v[1]], &c = verts_[v[2]];
    if (u.dot(a + b + c) <= 0) return false;
    const double s1 = u.dot(a.cross(b)), s2 = u.dot(b.cross(c)), s3 = u.dot(c.cross(a));
    constexpr double kEps = 1e-12;
    return (s1 >= -kEps && s2 >= -kEps && s3 >= -kEps) || (s1 <= kEps && s2 <= kEps && s3 <= kEps);
  }
  std::vector<Eigen::Vector3d> verts_;
  std::vector<Face> faces_;
};

template <typename T>
absl::Status OutOfRange(absl::string_view field, T value, absl::string_view range) {
  return absl::InvalidArgumentError(
      absl::StrCat(field, " = ", value, " is out of range: must be in ", range));
}

// NaN-safe range checks (a NaN fails every comparison, so these reject it).
bool InClosed(double v, double lo, double hi) { return v >= lo && v <= hi; }
bool InOpen(double v, double lo, double hi) { return v > lo && v < hi; }

// JSON field readers for TruthFromJson.
absl::StatusOr<const nlohmann::json*> Field(const nlohmann::json& j, const char* name,
                                            absl::string_view path) {
  auto it = j.find(name);
  if (it == j.end()) {
    return absl::InvalidArgumentError(absl::StrCat("truth JSON: missing '", path, "'"));
  }
  return &*it;
}

absl::StatusOr<double> NumberField(const nlohmann::json& j, const char* name,
                                   absl::string_view path) {
  INKCELL_ASSIGN_OR_RETURN(const nlohmann::json* v, Field(j, name, path));
  if (!v->is_number() || !std::isfinite(v->get<double>())) {
    return absl::InvalidArgumentError(
        absl::StrCat("truth JSON: '", path, "' must be a finite number"));
  }
  return v->get<double>();
}

absl::StatusOr<std::uint64_t> CountField(const nlohmann::json& j, const char* name,
                                         absl::string_view path) {
  INKCELL_ASSIGN_OR_RETURN(const nlohmann::json* v, Field(j, name, path));
  if (!v->is_number_unsigned()) {
    return absl::InvalidArgumentError(
        absl::StrCat("truth JSON: '", path, "' must be a non-negative integer"));
  }
  return v->get<std::uint64_t>();
}

absl::StatusOr<std::string> StringField(const nlohmann::json& j, const char* name,
                                        absl::string_view path) {
  INKCELL_ASSIGN_OR_RETURN(const nlohmann::json* v, Field(j, name, path));
  if (!v->is_string()) {
    return absl::InvalidArgumentError(absl::StrCat("truth JSON: '", path, "' must be a string"));
  }
  return v->get<std::string>();
}

}  // namespace

absl::StatusOr<GroovePattern> ParseGroovePattern(absl::string_view name) {
  if (name == "paper") return GroovePattern::kPaper;
  if (name == "8panel") return GroovePattern::kEightPanel;
  if (name == "12panel") return GroovePattern::kTwelvePanel;
  if (name == "classic8") return GroovePattern::kClassicEight;
  if (name == "classic8-gap") return GroovePattern::kClassicEightGap;
  if (name == "12curved") return GroovePattern::kTwelveCurved;
  if (name == "shallow") return GroovePattern::kShallowCrossing;
  if (name == "side-by-side") return GroovePattern::kSideBySide;
  if (name == "curved-shallow") return GroovePattern::kCurvedShallowCrossing;
  return absl::InvalidArgumentError(
      absl::StrCat("pattern = '", name,
                   "' is unknown: use paper, 8panel, 12panel, classic8, classic8-gap, 12curved, "
                   "shallow, side-by-side or curved-shallow"));
}

std::string GroovePatternTestName(GroovePattern pattern) {
  switch (pattern) {
    case GroovePattern::kPaper:
      return "paper";
    case GroovePattern::kEightPanel:
      return "eight_panel";
    case GroovePattern::kTwelvePanel:
      return "twelve_panel";
    case GroovePattern::kClassicEight:
      return "classic_eight";
    case GroovePattern::kClassicEightGap:
      return "classic_eight_gap";
    case GroovePattern::kTwelveCurved:
      return "twelve_curved";
    case GroovePattern::kShallowCrossing:
      return "shallow_crossing";
    case GroovePattern::kSideBySide:
      return "side_by_side";
    case GroovePattern::kCurvedShallowCrossing:
      return "curved_shallow_crossing";
  }
  return "unknown";
}

absl::string_view GroovePatternName(GroovePattern pattern) {
  switch (pattern) {
    case GroovePattern::kPaper:
      return "paper";
    case GroovePattern::kEightPanel:
      return "8panel";
    case GroovePattern::kTwelvePanel:
      return "12panel";
    case GroovePattern::kClassicEight:
      return "classic8";
    case GroovePattern::kClassicEightGap:
      return "classic8-gap";
    case GroovePattern::kTwelveCurved:
      return "12curved";
    case GroovePattern::kShallowCrossing:
      return "shallow";
    case GroovePattern::kSideBySide:
      return "side-by-side";
    case GroovePattern::kCurvedShallowCrossing:
      return "curved-shallow";
  }
  return "unknown";
}

std::vector<GrooveCircle> PatternCircles(GroovePattern pattern) {
  const double great = 0.5 * kPi;
  std::vector<GrooveCircle> circles = {
      {"ring-1", Eigen::Vector3d::UnitZ(), great},
      {"ring-2", Eigen::Vector3d::UnitY(), great},
  };
  switch (pattern) {
    case GroovePattern::kPaper:
      circles.push_back({"loop-1", Eigen::Vector3d(0, 1, 1).normalized(), 60.0 * kDegToRad});
      break;
    case GroovePattern::kEightPanel:
      circles.push_back({"loop-1", Eigen::Vector3d::UnitZ(), 50.0 * kDegToRad});
      circles.push_back({"loop-2", -Eigen::Vector3d::UnitZ(), 50.0 * kDegToRad});
      break;
    case GroovePattern::kTwelvePanel:
      circles.push_back({"loop-1", Eigen::Vector3d::UnitY(), 40.0 * kDegToRad});
      circles.push_back({"loop-2", -Eigen::Vector3d::UnitY(), 40.0 * kDegToRad});
      circles.push_back({"loop-3", Eigen::Vector3d::UnitZ(), 40.0 * kDegToRad});
      circles.push_back({"loop-4", -Eigen::Vector3d::UnitZ(), 40.0 * kDegToRad});
      break;
    default:
      return {};
  }
  return circles;
}

std::vector<Seam> PatternSeams(GroovePattern pattern, double crossing_deg, double spacing_rad) {
  std::vector<Seam> seams;
  const std::vector<GrooveCircle> circles = PatternCircles(pattern);
  if (!circles.empty()) {
    for (const GrooveCircle& c : circles) seams.push_back(CircleSeam(c, spacing_rad));
    return seams;
  }
  const double great = 0.5 * kPi;
  seams.push_back(CircleSeam({"ring-1", Eigen::Vector3d::UnitZ(), great}, spacing_rad));
  seams.push_back(CircleSeam({"ring-2", Eigen::Vector3d::UnitY(), great}, spacing_rad));
  switch (pattern) {
    case GroovePattern::kClassicEight:
    case GroovePattern::kClassicEightGap: {
      const double gap = pattern == GroovePattern::kClassicEightGap ? 2.5 * kDegToRad : 0.0;
      const double amp = 45.0 * kDegToRad;
      for (int side : {1, -1}) {
        seams.push_back(LatitudeSeam(
            absl::StrCat("curved-", side > 0 ? 1 : 2),
            [&](double phi) { return side * (gap + amp * std::pow(std::sin(phi), 2)); },
            spacing_rad));
      }
      break;
    }
    case GroovePattern::kTwelveCurved: {
      const Eigen::Vector3d axes[4] = {Eigen::Vector3d::UnitY(), -Eigen::Vector3d::UnitY(),
                                       Eigen::Vector3d::UnitZ(), -Eigen::Vector3d::UnitZ()};
      for (int k = 0; k < 4; ++k) {
        seams.push_back(WavyLoop(
            absl::StrCat("loop-", k + 1), axes[k],
            [](double psi) { return (36.0 + 4.0 * std::sin(3.0 * psi)) * kDegToRad; },
            spacing_rad));
      }
      break;
    }
    case GroovePattern::kShallowCrossing: {
      // ring-1 (axis Z) tilted about Y: crosses ring-1 at ±Y at crossing_deg.
      const double a = crossing_deg * kDegToRad;
      seams.push_back(CircleSeam({"ring-3", Eigen::Vector3d(std::sin(a), 0.0, std::cos(a)), great},
                                 spacing_rad));
      break;
    }
    case GroovePattern::kSideBySide: {
      // A small circle about Z tilted 15.3° about X, 70° in radius: 4.7° (9 mm) above ring-1 at
      // its lowest, crossing ring-2 twice.
      const double tilt = 15.3 * kDegToRad;
      seams.push_back(CircleSeam(
          {"loop-1", Eigen::Vector3d(0.0, -std::sin(tilt), std::cos(tilt)), 70.0 * kDegToRad},
          spacing_rad));
      break;
    }
    case GroovePattern::kCurvedShallowCrossing: {
      // Latitude above ring-1 against the longitude ψ from +Y: zero at ψ = 0 and π only (the
      // sin 3ψ term never cancels the larger sin ψ one elsewhere), slope a − 0.18 = tan(crossing)
      // there, so it crosses ring-1 at exactly crossing_deg; the sin 3ψ term curves it.
      const double b = -0.06, a = std::tan(crossing_deg * kDegToRad) - 3.0 * b;
      Seam s = ClosedSeam(
          "ring-3",
          [&](double t) {
            const double psi = 2.0 * kPi * t;
            const double th = a * std::sin(psi) + b * std::sin(3.0 * psi);
            return Eigen::Vector3d(-std::cos(th) * std::sin(psi), std::cos(th) * std::cos(psi),
                                   std::sin(th));
          },
          spacing_rad);
      seams.push_back(std::move(s));
      break;
    }
    default:
      break;
  }
  return seams;
}

absl::StatusOr<GrooveProfile> ParseGrooveProfile(absl::string_view name) {
  if (name == "u") return GrooveProfile::kU;
  if (name == "v") return GrooveProfile::kV;
  if (name == "flat") return GrooveProfile::kFlat;
  return absl::InvalidArgumentError(
      absl::StrCat("profile = '", name, "' is unknown: use u, v or flat"));
}

absl::Status ScanSimOptions::Validate() const {
  if (!InOpen(radius_mm, 10.0, 1000.0)) return OutOfRange("radius_mm", radius_mm, "(10, 1000)");
  if (!InOpen(groove_width_mm, 0.0, radius_mm / 4.0)) {
    return OutOfRange("groove_width_mm", groove_width_mm,
                      absl::StrCat("(0, radius_mm / 4 = ", radius_mm / 4.0, ")"));
  }
  if (!InOpen(groove_depth_mm, 0.0, groove_width_mm)) {
    return OutOfRange("groove_depth_mm", groove_depth_mm,
                      absl::StrCat("(0, groove_width_mm = ", groove_width_mm, ")"));
  }
  if (!InClosed(pebble_amplitude_mm, 0.0, 2.0)) {
    return OutOfRange("pebble_amplitude_mm", pebble_amplitude_mm, "[0, 2]");
  }
  if (!InClosed(pebble_size_mm, 0.5, 100.0)) {
    return OutOfRange("pebble_size_mm", pebble_size_mm, "[0.5, 100]");
  }
  if (!InClosed(noise_sigma_mm, 0.0, 5.0)) {
    return OutOfRange("noise_sigma_mm", noise_sigma_mm, "[0, 5]");
  }
  if (!InClosed(outlier_fraction, 0.0, 0.5)) {
    return OutOfRange("outlier_fraction", outlier_fraction, "[0, 0.5]");
  }
  if (floating_blobs < 0 || floating_blobs > 100) {
    return OutOfRange("floating_blobs", floating_blobs, "[0, 100]");
  }
  if (logos < 0 || logos > 6) return OutOfRange("logos", logos, "[0, 6]");
  if (!InClosed(logo_radius_deg, 0.0, 60.0)) {
    return OutOfRange("logo_radius_deg", logo_radius_deg, "[0, 60]");
  }
  if (!InClosed(holder_cap_deg, 0.0, 60.0)) {
    return OutOfRange("holder_cap_deg", holder_cap_deg, "[0, 60]");
  }
  if (!InClosed(crossing_deg, 1.0, 60.0)) {
    return OutOfRange("crossing_deg", crossing_deg, "[1, 60]");
  }
  if (pattern == GroovePattern::kCurvedShallowCrossing && crossing_deg > 30.0) {
    return OutOfRange("crossing_deg", crossing_deg, "[1, 30] for the curved-shallow pattern");
  }
  if (!InClosed(pillow_mm, 0.0, 5.0)) return OutOfRange("pillow_mm", pillow_mm, "[0, 5]");
  if (!InClosed(pillow_round_mm, 1.0, 50.0)) {
    return OutOfRange("pillow_round_mm", pillow_round_mm, "[1, 50]");
  }
  if (!InClosed(out_of_round, 0.0, 0.02)) {
    return OutOfRange("out_of_round", out_of_round, "[0, 0.02]");
  }
  if (!(facet_mm == 0.0 || InClosed(facet_mm, 0.5, 20.0))) {
    return OutOfRange("facet_mm", facet_mm, "0 (smooth) or [0.5, 20]");
  }
  if (points < 1000 || points > 20'000'000) {
    return OutOfRange("points", points, "[1000, 20000000]");
  }
  const auto outliers = static_cast<std::size_t>(std::llround(outlier_fraction * points));
  const std::size_t off_surface = outliers + static_cast<std::size_t>(floating_blobs) * kBlobPoints;
  if (2 * off_surface > points) {
    return absl::InvalidArgumentError(absl::StrCat(
        "outlier_fraction = ", outlier_fraction, " and floating_blobs = ", floating_blobs, " make ",
        off_surface, " of points = ", points,
        " off the surface; at most half the points may be outliers"));
  }
  return absl::OkStatus();
}

ScanSimOptions CellBallScanOptions(std::uint64_t run_seed, int index) {
  ScanSimOptions so;
  so.seed = run_seed * 1000 + static_cast<std::uint64_t>(index);
  so.pattern = static_cast<GroovePattern>(index % 3);
  so.noise_sigma_mm = 0.05;
  so.outlier_fraction = 0.01;
  so.random_pose = false;  // in the gripper
  so.random_rotation = true;
  so.clamp_axis_S = kCellClampAxisS;
  return so;
}

absl::StatusOr<SimulatedScan> SimulateScan(const ScanSimOptions& o) {
  INKCELL_RETURN_IF_ERROR(o.Validate());
  const double R = o.radius_mm;
  const double W = o.groove_width_mm;
  const double D = o.groove_depth_mm;
  // Centrelines every 0.25 mm for the truth; the distance fields use every 2nd (depth) and
  // every 8th sample (the pillow ramp, which reaches farther and needs less precision).
  const std::vector<Seam> seams = PatternSeams(o.pattern, o.crossing_deg, kCentrelineSpacingMm / R);
  auto decimate = [&](int step) {
    std::vector<Seam> out = seams;
    for (Seam& sm : out) {
      std::vector<Eigen::Vector3d> d;
      for (std::size_t i = 0; i < sm.dirs.size(); i += step) d.push_back(sm.dirs[i]);
      sm.dirs = std::move(d);
    }
    return out;
  };
  const SeamField grooves(decimate(2), GrooveReach(R, W));
  const double pillow_reach = (0.5 * W + o.pillow_round_mm) / R + 0.01;
  const SeamField far(decimate(8), pillow_reach);
  const Eigen::Vector3d axes(1.0 + o.out_of_round, 1.0 - o.out_of_round,
                             1.0 + 0.3 * o.out_of_round);
  const Eigen::Vector3d clamp_B =
      Clamped(o) ? FindPanelCentre(grooves, /*antipodal=*/true).first : Eigen::Vector3d::Zero();
  const Eigen::Isometry3d T_S_B = MakePose(o, clamp_B);
  const Eigen::Matrix3d R_S_B = T_S_B.linear();
  const Eigen::Vector3d centre = T_S_B.translation();

  // Hidden regions, frame B. The holder sits on the panel centre farthest from every groove; a
  // gripper's two cups on the clamped pair.
  std::vector<Cap> holder;
  if (o.holder_cap_deg > 0 && Clamped(o)) {
    holder.push_back(MakeCap(clamp_B, o.holder_cap_deg * kDegToRad));
    holder.push_back(MakeCap(-clamp_B, o.holder_cap_deg * kDegToRad));
  } else if (o.holder_cap_deg > 0) {
    holder.push_back(MakeCap(FindPanelCentre(grooves).first, o.holder_cap_deg * kDegToRad));
  }
  INKCELL_ASSIGN_OR_RETURN(const std::vector<Cap> logos, PlaceLogos(o, grooves, holder));
  std::vector<Cap> hidden = holder;
  hidden.insert(hidden.end(), logos.begin(), logos.end());
  // z_S of direction u is this row times u.
  const Eigen::Vector3d view_row = R_S_B.row(2).transpose();

  std::array<PebbleWave, kPebbleWaves> waves;
  {
    Rng rng(o.seed, Stream::kPebble);
    const double k = 2.0 * kPi / o.pebble_size_mm;
    for (PebbleWave& w : waves) {
      w.k = k * rng.UnitVector();
      w.phase = 2.0 * kPi * rng.Uniform();
    }
  }
  const double pebble_scale = o.pebble_amplitude_mm / std::sqrt(static_cast<double>(kPebbleWaves));
  // Pillowing: a smooth field with a wavelength of about a panel, ±pillow_mm at most.
  constexpr int kPillowWaves = 6;
  constexpr double kPillowWavelengthMm = 150.0;
  std::array<PebbleWave, kPillowWaves> pillow_waves;
  {
    Rng rng(o.seed, Stream::kPillow);
    for (PebbleWave& w : pillow_waves) {
      w.k = (2.0 * kPi / kPillowWavelengthMm) * rng.UnitVector();
      w.phase = 2.0 * kPi * rng.Uniform();
    }
  }
  // The surface's distance from the centre along u (before the out-of-round scaling), mm:
  // sphere, pillowed panels rounding into the grooves, pebble texture, groove profile.
  auto surface_radius = [&](const Eigen::Vector3d& u) {
    const double d = R * grooves.Distance(u);
    const double depth = ProfileDepth(o.profile, d, W, D);
    double r = R - depth;
    if (pebble_scale > 0) {
      const Eigen::Vector3d x = R * u;
      double pebble = 0.0;
      for (const PebbleWave& w : waves) pebble += std::sin(w.k.dot(x) + w.phase);
      // Channels are moulded smooth: the texture fades out towards the groove bottom.
      r += pebble * pebble_scale * (1.0 - depth / o.groove_depth_mm);
    }
    if (o.pillow_mm > 0) {
      const double dp = R * far.Distance(u) - 0.5 * W;
      if (dp > 0) {
        const double x = std::min(1.0, dp / o.pillow_round_mm);
        const double ramp = x * x * (3.0 - 2.0 * x);  // smoothstep: flat at both ends
        double field = 0.0;
        for (const PebbleWave& w : pillow_waves) field += std::sin(w.k.dot(R * u) + w.phase);
        field = std::clamp(field / std::sqrt(0.5 * kPillowWaves), -1.0, 1.0);
        r += o.pillow_mm * field * ramp;
      }
    }
    return r;
  };
  // Faceted: the same surface through the vertices of an icosphere, flat in between.
  std::optional<Icosphere> mesh;
  std::vector<Eigen::Vector3d> mesh_points;
  if (o.facet_mm > 0) {
    const int levels =
        std::clamp(static_cast<int>(std::ceil(std::log2(1.1071 * R / o.facet_mm))), 1, 8);
    mesh.emplace(levels);
    mesh_points.reserve(mesh->vertices().size());
    for (const Eigen::Vector3d& v : mesh->vertices()) {
      mesh_points.push_back(surface_radius(v) * axes.cwiseProduct(v));
    }
  }

  const std::size_t n_outliers =
      static_cast<std::size_t>(std::llround(o.outlier_fraction * o.points));
  const std::size_t n_blob_points = static_cast<std::size_t>(o.floating_blobs) * kBlobPoints;
  const std::size_t n_surface = o.points - n_outliers - n_blob_points;
  const double scale = o.metres ? 0.001 : 1.0;

  SimulatedScan scan;
  std::vector<Eigen::Vector3f>& out = scan.cloud.points;
  out.resize(o.points);

  // Surface points.
  {
    Rng directions(o.seed, Stream::kDirections);
    Rng noise(o.seed, Stream::kNoise);
    // Every configuration Validate() accepts leaves well over 1% of the sphere visible; this
    // bound only turns an unforeseen empty view into an error instead of a hang.
    const std::size_t max_draws = 1000 * n_surface + 1'000'000;
    std::size_t draws = 0;
    std::size_t n = 0;
    while (n < n_surface) {
      if (++draws > max_draws) {
        return absl::InternalError(absl::StrCat("scan simulator: only ", n, " of ", n_surface,
                                                " surface points visible after ", max_draws,
                                                " draws"));
      }
      const Eigen::Vector3d u = directions.UnitVector();
      if (o.one_sided && view_row.dot(u) <= kOneSidedMinZ) continue;
      bool is_hidden = false;
      for (const Cap& cap : hidden) is_hidden |= u.dot(cap.centre) > cap.cos_radius;
      if (is_hidden) continue;

      Eigen::Vector3d p_B;
      if (mesh) {
        const std::array<int, 3> tri = mesh->Locate(u);
        const Eigen::Vector3d &a = mesh_points[tri[0]], &b = mesh_points[tri[1]],
                              &c = mesh_points[tri[2]];
        const Eigen::Vector3d nrm = (b - a).cross(c - a);
        p_B = (nrm.dot(a) / nrm.dot(u)) * u;
      } else {
        p_B = surface_radius(u) * axes.cwiseProduct(u);
      }
      if (o.noise_sigma_mm > 0) {
        const double gx = noise.Gaussian();
        const double gy = noise.Gaussian();
        const double gz = noise.Gaussian();
        p_B += o.noise_sigma_mm * Eigen::Vector3d(gx, gy, gz);
      }
      out[n++] = (scale * (T_S_B * p_B)).cast<float>();
    }
  }

  // Uniform outliers in the ball's axis-aligned box (frame S) grown by 30 mm.
  {
    Rng rng(o.seed, Stream::kOutliers);
    const double h = R + kOutlierBoxMarginMm;
    for (std::size_t i = 0; i < n_outliers; ++i) {
      const double x = rng.Uniform(-h, h);
      const double y = rng.Uniform(-h, h);
      const double z = rng.Uniform(-h, h);
      out[n_surface + i] = (scale * (centre + Eigen::Vector3d(x, y, z))).cast<float>();
    }
  }

  // Floating blobs: Gaussian clusters 10–40 mm off the surface along a random direction of S.
  {
    Rng rng(o.seed, Stream::kBlobs);
    std::size_t i = n_surface + n_outliers;
    for (int b = 0; b < o.floating_blobs; ++b) {
      const Eigen::Vector3d dir = rng.UnitVector();
      const double offset = rng.Uniform(kBlobMinOffsetMm, kBlobMaxOffsetMm);
      const Eigen::Vector3d blob_centre = centre + (R + offset) * dir;
      for (int k = 0; k < kBlobPoints; ++k) {
        const double gx = rng.Gaussian();
        const double gy = rng.Gaussian();
        const double gz = rng.Gaussian();
        out[i++] =
            (scale * (blob_centre + kBlobSigmaMm * Eigen::Vector3d(gx, gy, gz))).cast<float>();
      }
    }
  }

  // Shuffle so that outliers and blobs are not grouped at the end of the file (a reader that
  // subsamples by index must not see a biased cloud). Fisher–Yates on our own generator.
  {
    Rng rng(o.seed, Stream::kShuffle);
    for (std::size_t i = out.size() - 1; i > 0; --i) {
      std::swap(out[i], out[rng.Index(i + 1)]);
    }
  }

  ScanTruth& truth = scan.truth;
  truth.center_mm = centre;
  truth.radius_mm = R;
  truth.T_S_B = T_S_B;
  truth.groove_width_mm = W;
  truth.groove_depth_mm = D;
  truth.pattern = std::string(GroovePatternName(o.pattern));
  truth.file_units = o.metres ? "m" : "mm";
  truth.seed = o.seed;
  truth.points = out.size();
  truth.outliers = n_outliers + n_blob_points;
  truth.centrelines.reserve(seams.size());
  for (const Seam& seam : seams) {
    truth.centrelines.push_back(SampleCentreline(seam, R - D, axes, T_S_B));
  }
  return scan;
}

std::string TruthToJson(const ScanTruth& truth) {
  nlohmann::json j;
  j["units"] = "mm";
  j["frame"] = "scan";
  j["sphere"] = {{"center", ToJson(truth.center_mm)}, {"radius", truth.radius_mm}};
  j["T_S_B"] = ToJson(truth.T_S_B);
  j["groove"] = {{"width", truth.groove_width_mm}, {"depth", truth.groove_depth_mm}};
  j["pattern"] = truth.pattern;
  j["file_units"] = truth.file_units;
  j["seed"] = truth.seed;
  j["points"] = static_cast<std::uint64_t>(truth.points);
  j["outliers"] = static_cast<std::uint64_t>(truth.outliers);
  nlohmann::json lines = nlohmann::json::array();
  for (const TrueCentreline& line : truth.centrelines) {
    nlohmann::json pts = nlohmann::json::array();
    for (const Eigen::Vector3d& p : line.points) pts.push_back(ToJson(p));
    lines.push_back({{"name", line.name}, {"closed", line.closed}, {"points", std::move(pts)}});
  }
  j["centrelines"] = std::move(lines);
  return j.dump();
}

absl::StatusOr<ScanTruth> TruthFromJson(absl::string_view json_text) {
  const nlohmann::json j = nlohmann::json::parse(json_text.begin(), json_text.end(), nullptr,
                                                 /*allow_exceptions=*/false);
  if (j.is_discarded()) return absl::InvalidArgumentError("truth JSON: not valid JSON");
  if (!j.is_object()) return absl::InvalidArgumentError("truth JSON: must be an object");
  ScanTruth t;
  INKCELL_ASSIGN_OR_RETURN(const std::string units, StringField(j, "units", "units"));
  if (units != "mm") {
    return absl::InvalidArgumentError(absl::StrCat("truth JSON: units = '", units, "', need 'mm'"));
  }
  INKCELL_ASSIGN_OR_RETURN(const std::string frame, StringField(j, "frame", "frame"));
  if (frame != "scan") {
    return absl::InvalidArgumentError(
        absl::StrCat("truth JSON: frame = '", frame, "', need 'scan'"));
  }
  INKCELL_ASSIGN_OR_RETURN(const nlohmann::json* sphere, Field(j, "sphere", "sphere"));
  INKCELL_ASSIGN_OR_RETURN(const nlohmann::json* center, Field(*sphere, "center", "sphere.center"));
  INKCELL_ASSIGN_OR_RETURN(t.center_mm, Vector3FromJson(*center, "sphere.center"));
  INKCELL_ASSIGN_OR_RETURN(t.radius_mm, NumberField(*sphere, "radius", "sphere.radius"));
  if (!(t.radius_mm > 0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("truth JSON: sphere.radius = ", t.radius_mm, " must be positive"));
  }
  INKCELL_ASSIGN_OR_RETURN(const nlohmann::json* pose, Field(j, "T_S_B", "T_S_B"));
  INKCELL_ASSIGN_OR_RETURN(t.T_S_B, IsometryFromJson(*pose, "T_S_B"));
  INKCELL_ASSIGN_OR_RETURN(const nlohmann::json* groove, Field(j, "groove", "groove"));
  INKCELL_ASSIGN_OR_RETURN(t.groove_width_mm, NumberField(*groove, "width", "groove.width"));
  INKCELL_ASSIGN_OR_RETURN(t.groove_depth_mm, NumberField(*groove, "depth", "groove.depth"));
  INKCELL_ASSIGN_OR_RETURN(t.pattern, StringField(j, "pattern", "pattern"));
  INKCELL_ASSIGN_OR_RETURN(t.file_units, StringField(j, "file_units", "file_units"));
  if (t.file_units != "mm" && t.file_units != "m") {
    return absl::InvalidArgumentError(
        absl::StrCat("truth JSON: file_units = '", t.file_units, "', need 'mm' or 'm'"));
  }
  INKCELL_ASSIGN_OR_RETURN(t.seed, CountField(j, "seed", "seed"));
  INKCELL_ASSIGN_OR_RETURN(t.points, CountField(j, "points", "points"));
  INKCELL_ASSIGN_OR_RETURN(t.outliers, CountField(j, "outliers", "outliers"));
  if (t.outliers > t.points) {
    return absl::InvalidArgumentError(
        absl::StrCat("truth JSON: outliers = ", t.outliers, " exceeds points = ", t.points));
  }
  INKCELL_ASSIGN_OR_RETURN(const nlohmann::json* lines, Field(j, "centrelines", "centrelines"));
  if (!lines->is_array()) {
    return absl::InvalidArgumentError("truth JSON: 'centrelines' must be an array");
  }
  for (std::size_t i = 0; i < lines->size(); ++i) {
    const nlohmann::json& l = (*lines)[i];
    const std::string path = absl::StrCat("centrelines[", i, "]");
    if (!l.is_object()) {
      return absl::InvalidArgumentError(absl::StrCat("truth JSON: '", path, "' must be an object"));
    }
    TrueCentreline line;
    INKCELL_ASSIGN_OR_RETURN(line.name, StringField(l, "name", absl::StrCat(path, ".name")));
    INKCELL_ASSIGN_OR_RETURN(const nlohmann::json* closed,
                             Field(l, "closed", absl::StrCat(path, ".closed")));
    if (!closed->is_boolean()) {
      return absl::InvalidArgumentError(
          absl::StrCat("truth JSON: '", path, ".closed' must be true or false"));
    }
    line.closed = closed->get<bool>();
    INKCELL_ASSIGN_OR_RETURN(const nlohmann::json* pts,
                             Field(l, "points", absl::StrCat(path, ".points")));
    if (!pts->is_array()) {
      return absl::InvalidArgumentError(
          absl::StrCat("truth JSON: '", path, ".points' must be an array"));
    }
    line.points.reserve(pts->size());
    for (std::size_t k = 0; k < pts->size(); ++k) {
      INKCELL_ASSIGN_OR_RETURN(Eigen::Vector3d p,
                               Vector3FromJson((*pts)[k], absl::StrCat(path, ".points[", k, "]")));
      line.points.push_back(p);
    }
    t.centrelines.push_back(std::move(line));
  }
  return t;
}

}  // namespace inkcell::sim
