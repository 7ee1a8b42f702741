// Tests of the scan simulator against its model (scan_simulator.h). The checks are black-box: the
// groove circles are recovered from the truth centrelines and holes are found in the cloud, so
// the truth and the cloud are checked against each other rather than against the implementation.
#include "sim/scan/scan_simulator.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <numbers>
#include <string>
#include <vector>

#include "Eigen/Eigenvalues"
#include "absl/status/status.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"

namespace inkcell::sim {
namespace {

using ::testing::HasSubstr;

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;
// The pebble texture is A/√8 · Σ of 8 sines, so its peak is √8·A (its RMS is A/√2).
const double kPebblePeakFactor = std::sqrt(8.0);

SimulatedScan Simulate(const ScanSimOptions& options) {
  absl::StatusOr<SimulatedScan> scan = SimulateScan(options);
  EXPECT_TRUE(scan.ok()) << scan.status();
  return scan.ok() ? *std::move(scan) : SimulatedScan{};
}

// A groove circle recovered from its truth centreline, frame S.
struct Circle {
  Eigen::Vector3d axis;
  double rho = 0;  // angular radius about the ball centre, rad
};

Circle CircleFromCentreline(const TrueCentreline& line, const Eigen::Vector3d& centre) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : line.points) mean += p;
  mean /= static_cast<double>(line.points.size());
  const Eigen::Vector3d a = line.points[0] - mean;
  const Eigen::Vector3d b = line.points[line.points.size() / 4] - mean;
  Circle c;
  c.axis = a.cross(b).normalized();
  c.rho = std::acos(std::clamp(c.axis.dot((line.points[0] - centre).normalized()), -1.0, 1.0));
  return c;
}

std::vector<Circle> Circles(const ScanTruth& truth) {
  std::vector<Circle> circles;
  for (const TrueCentreline& line : truth.centrelines) {
    circles.push_back(CircleFromCentreline(line, truth.center_mm));
  }
  return circles;
}

// Surface distance (mm, along the sphere of radius R) from direction v to the circle.
double GrooveDistance(const Circle& c, const Eigen::Vector3d& v, double radius) {
  return radius * std::abs(std::acos(std::clamp(v.dot(c.axis), -1.0, 1.0)) - c.rho);
}

// The model's profiles, written out independently of the implementation.
double ExpectedDepth(GrooveProfile profile, double d, double w, double depth) {
  if (d >= w / 2) return 0;
  switch (profile) {
    case GrooveProfile::kU:
      return depth * std::pow(std::cos(kPi * d / w), 2);
    case GrooveProfile::kV:
      return depth * (1 - 2 * d / w);
    case GrooveProfile::kFlat:
      return d <= w / 4 ? depth : depth * std::pow(std::cos(kPi * (d - w / 4) / (w / 2)), 2);
  }
  return 0;
}

Eigen::Vector3d Centroid(const PointCloud& cloud) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3f& p : cloud.points) sum += p.cast<double>();
  return sum / static_cast<double>(cloud.size());
}

// Largest empty cap near `start`: maximises over the centre h the smallest angle from h to a
// point direction (pattern search). Returns the centre and that angle (rad).
std::pair<Eigen::Vector3d, double> LargestEmptyCap(const PointCloud& cloud,
                                                   const Eigen::Vector3d& centre,
                                                   Eigen::Vector3d start, double search_rad) {
  std::vector<Eigen::Vector3d> dirs;
  const double cos_search = std::cos(search_rad);
  for (const Eigen::Vector3f& p : cloud.points) {
    const Eigen::Vector3d v = (p.cast<double>() - centre).normalized();
    if (v.dot(start) > cos_search) dirs.push_back(v);
  }
  auto min_angle = [&](const Eigen::Vector3d& h) {
    double best_dot = -1;
    for (const Eigen::Vector3d& v : dirs) best_dot = std::max(best_dot, v.dot(h));
    return std::acos(std::clamp(best_dot, -1.0, 1.0));
  };
  Eigen::Vector3d h = start.normalized();
  double value = min_angle(h);
  for (double step = 2 * kDeg; step > 1e-4 * kDeg;) {
    const Eigen::Vector3d e1 = h.unitOrthogonal();
    const Eigen::Vector3d e2 = h.cross(e1);
    bool improved = false;
    for (int k = 0; k < 12 && !improved; ++k) {
      const Eigen::Vector3d c =
          (h + step * (std::cos(k * kPi / 6) * e1 + std::sin(k * kPi / 6) * e2)).normalized();
      const double v = min_angle(c);
      if (v > value) {
        value = v;
        h = c;
        improved = true;
      }
    }
    if (!improved) step /= 2;
  }
  return {h, value};
}

// Shift of the centroid of a uniform sphere surface with one cap of angular radius alpha removed.
double CapCentroidShift(double radius, double alpha) {
  const double f = (1 - std::cos(alpha)) / 2;  // area fraction of the cap
  return f / (1 - f) * radius * (1 + std::cos(alpha)) / 2;
}

TEST(PatternTest, NamesRoundTrip) {
  for (GroovePattern p :
       {GroovePattern::kPaper, GroovePattern::kEightPanel, GroovePattern::kTwelvePanel}) {
    absl::StatusOr<GroovePattern> parsed = ParseGroovePattern(GroovePatternName(p));
    ASSERT_TRUE(parsed.ok()) << parsed.status();
    EXPECT_EQ(*parsed, p);
  }
  absl::StatusOr<GroovePattern> bad = ParseGroovePattern("9panel");
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(bad.status().message(), HasSubstr("9panel"));
  EXPECT_EQ(*ParseGrooveProfile("u"), GrooveProfile::kU);
  EXPECT_EQ(*ParseGrooveProfile("v"), GrooveProfile::kV);
  EXPECT_EQ(*ParseGrooveProfile("flat"), GrooveProfile::kFlat);
  EXPECT_EQ(ParseGrooveProfile("w").status().code(), absl::StatusCode::kInvalidArgument);
}

// The curved seam of kCurvedShallowCrossing crosses ring-1 (z = 0) only at ±Y, at the angle
// asked for (measured from the samples), and is no circle: its points fit no plane.
TEST(PatternTest, CurvedShallowCrossingCrossesRingOneAtTheAngle) {
  EXPECT_EQ(*ParseGroovePattern("curved-shallow"), GroovePattern::kCurvedShallowCrossing);
  const std::vector<Seam> seams =
      PatternSeams(GroovePattern::kCurvedShallowCrossing, 5.0, 0.5 / 110.25);
  ASSERT_EQ(seams.size(), 3u);
  const std::vector<Eigen::Vector3d>& d = seams[2].dirs;
  int crossings = 0;
  for (std::size_t i = 0; i < d.size(); ++i) {
    const Eigen::Vector3d& a = d[i];
    const Eigen::Vector3d& b = d[(i + 1) % d.size()];
    if ((a.z() < 0) == (b.z() < 0)) continue;
    ++crossings;
    EXPECT_GT(std::abs(a.y()), 0.999) << a.transpose();
    // Angle between the chord and ring-1's direction (±X at ±Y) in the tangent plane.
    const Eigen::Vector3d t = (b - a).normalized();
    EXPECT_NEAR(std::atan2(std::abs(t.z()), std::abs(t.x())) / kDeg, 5.0, 0.05);
  }
  EXPECT_EQ(crossings, 2);
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& u : d) mean += u;
  mean /= static_cast<double>(d.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& u : d) cov += (u - mean) * (u - mean).transpose();
  const double smallest =
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov / d.size()).eigenvalues().minCoeff();
  EXPECT_GT(std::sqrt(smallest) * 110.25, 3.0);  // mm out of its best plane, RMS
  ScanSimOptions o;
  o.pattern = GroovePattern::kCurvedShallowCrossing;
  o.crossing_deg = 31;
  EXPECT_THAT(o.Validate().message(), HasSubstr("crossing_deg"));
}

TEST(PatternTest, Circles) {
  const std::vector<GrooveCircle> paper = PatternCircles(GroovePattern::kPaper);
  ASSERT_EQ(paper.size(), 3u);
  EXPECT_EQ(paper[0].name, "ring-1");
  EXPECT_TRUE(paper[0].axis.isApprox(Eigen::Vector3d::UnitZ()));
  EXPECT_EQ(paper[1].name, "ring-2");
  EXPECT_TRUE(paper[1].axis.isApprox(Eigen::Vector3d::UnitY()));
  EXPECT_EQ(paper[2].name, "loop-1");
  EXPECT_TRUE(paper[2].axis.isApprox(Eigen::Vector3d(0, 1, 1).normalized()));
  EXPECT_NEAR(paper[2].angular_radius_rad, 60 * kDeg, 1e-12);
  EXPECT_EQ(PatternCircles(GroovePattern::kEightPanel).size(), 4u);
  const std::vector<GrooveCircle> twelve = PatternCircles(GroovePattern::kTwelvePanel);
  ASSERT_EQ(twelve.size(), 6u);
  EXPECT_EQ(twelve[5].name, "loop-4");
  EXPECT_NEAR(twelve[5].angular_radius_rad, 40 * kDeg, 1e-12);
}

TEST(ValidateTest, DefaultsAreValid) { EXPECT_TRUE(ScanSimOptions{}.Validate().ok()); }

TEST(ValidateTest, NamesFieldAndValue) {
  struct Case {
    void (*mutate)(ScanSimOptions&);
    const char* field;
    const char* value;
  };
  const Case cases[] = {
      {[](ScanSimOptions& o) { o.radius_mm = 5; }, "radius_mm", "= 5"},
      {[](ScanSimOptions& o) { o.radius_mm = 1000; }, "radius_mm", "= 1000"},
      {[](ScanSimOptions& o) { o.radius_mm = std::nan(""); }, "radius_mm", "nan"},
      {[](ScanSimOptions& o) { o.groove_width_mm = 30; }, "groove_width_mm", "= 30"},
      {[](ScanSimOptions& o) { o.groove_width_mm = 0; }, "groove_width_mm", "= 0"},
      {[](ScanSimOptions& o) { o.groove_depth_mm = 6; }, "groove_depth_mm", "= 6"},
      {[](ScanSimOptions& o) { o.pebble_amplitude_mm = -0.1; }, "pebble_amplitude_mm", "-0.1"},
      {[](ScanSimOptions& o) { o.pebble_size_mm = 0; }, "pebble_size_mm", "= 0"},
      {[](ScanSimOptions& o) { o.noise_sigma_mm = 6; }, "noise_sigma_mm", "= 6"},
      {[](ScanSimOptions& o) { o.outlier_fraction = 0.6; }, "outlier_fraction", "0.6"},
      {[](ScanSimOptions& o) { o.floating_blobs = -1; }, "floating_blobs", "-1"},
      {[](ScanSimOptions& o) { o.logos = 7; }, "logos", "= 7"},
      {[](ScanSimOptions& o) { o.logo_radius_deg = 61; }, "logo_radius_deg", "= 61"},
      {[](ScanSimOptions& o) { o.holder_cap_deg = -1; }, "holder_cap_deg", "= -1"},
      {[](ScanSimOptions& o) { o.points = 999; }, "points", "= 999"},
      {[](ScanSimOptions& o) { o.points = 20'000'001; }, "points", "= 20000001"},
      {[](ScanSimOptions& o) {
         o.points = 1000;
         o.floating_blobs = 2;
       },
       "floating_blobs", "= 2"},
  };
  for (const Case& c : cases) {
    ScanSimOptions o;
    c.mutate(o);
    const absl::Status s = o.Validate();
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << c.field;
    EXPECT_THAT(s.message(), HasSubstr(c.field));
    EXPECT_THAT(s.message(), HasSubstr(c.value));
    // SimulateScan refuses the same options with the same error.
    EXPECT_EQ(SimulateScan(o).status(), s);
  }
}

TEST(SimulateScanTest, SurfaceBandAndTruth) {
  ScanSimOptions o;
  o.points = 200'000;
  const SimulatedScan scan = Simulate(o);
  const ScanTruth& t = scan.truth;
  ASSERT_EQ(scan.cloud.size(), o.points);
  EXPECT_EQ(t.points, o.points);
  EXPECT_EQ(t.outliers, 0u);
  EXPECT_EQ(t.radius_mm, o.radius_mm);
  EXPECT_EQ(t.pattern, "paper");
  EXPECT_EQ(t.file_units, "mm");
  EXPECT_EQ(t.seed, o.seed);
  EXPECT_TRUE(t.T_S_B.translation().isApprox(t.center_mm));
  EXPECT_TRUE(t.T_S_B.linear().isUnitary(1e-12));
  EXPECT_GT(t.T_S_B.linear().determinant(), 0);

  const double sigma = o.noise_sigma_mm;
  const double pebble = kPebblePeakFactor * o.pebble_amplitude_mm;
  const double lo = -o.groove_depth_mm - 5 * sigma - pebble;
  const double hi = pebble + 5 * sigma;
  double min_dev = 1e9;
  double sum_dev = 0;
  for (const Eigen::Vector3f& p : scan.cloud.points) {
    const double dev = (p.cast<double>() - t.center_mm).norm() - t.radius_mm;
    ASSERT_GT(dev, lo);
    ASSERT_LT(dev, hi);
    min_dev = std::min(min_dev, dev);
    sum_dev += dev;
  }
  EXPECT_LT(min_dev, -o.groove_depth_mm + pebble);  // the grooves are there
  EXPECT_NEAR(sum_dev / o.points, 0.0, 0.2);        // the mean surface is at R

  ASSERT_EQ(t.centrelines.size(), 3u);
  for (const TrueCentreline& line : t.centrelines) {
    EXPECT_TRUE(line.closed);
    ASSERT_GT(line.points.size(), 100u);
    for (std::size_t i = 0; i < line.points.size(); ++i) {
      EXPECT_NEAR((line.points[i] - t.center_mm).norm(), t.radius_mm - t.groove_depth_mm, 1e-9);
      const Eigen::Vector3d& next = line.points[(i + 1) % line.points.size()];
      EXPECT_LE((next - line.points[i]).norm(), 0.25);
    }
  }
}

// With no noise and no pebble every surface point lies exactly at R − max_i profile(d_i), where
// d_i is measured from the circles recovered from the truth centrelines.
void CheckProfile(GroovePattern pattern, GrooveProfile profile) {
  ScanSimOptions o;
  o.pattern = pattern;
  o.profile = profile;
  o.points = 100'000;
  o.noise_sigma_mm = 0;
  o.pebble_amplitude_mm = 0;
  o.seed = 11;
  const SimulatedScan scan = Simulate(o);
  const ScanTruth& t = scan.truth;
  const std::vector<Circle> circles = Circles(t);
  ASSERT_EQ(circles.size(), PatternCircles(pattern).size());
  int at_bottom = 0;
  for (const Eigen::Vector3f& pf : scan.cloud.points) {
    const Eigen::Vector3d q = pf.cast<double>() - t.center_mm;
    const Eigen::Vector3d v = q.normalized();
    double depth = 0;
    double nearest = 1e9;
    for (const Circle& c : circles) {
      const double d = GrooveDistance(c, v, t.radius_mm);
      nearest = std::min(nearest, d);
      depth = std::max(depth, ExpectedDepth(profile, d, t.groove_width_mm, t.groove_depth_mm));
    }
    ASSERT_NEAR(q.norm(), t.radius_mm - depth, 2e-3) << "d = " << nearest;
    if (nearest < 0.05) {
      // On the centreline direction: the groove bottom (the V profile is 0.025 mm higher at
      // 0.05 mm from it).
      ASSERT_NEAR(q.norm(), t.radius_mm - t.groove_depth_mm,
                  profile == GrooveProfile::kV ? 0.027 : 3e-3);
      ++at_bottom;
    }
  }
  EXPECT_GT(at_bottom, 20);
}

TEST(SimulateScanTest, ProfileU) { CheckProfile(GroovePattern::kPaper, GrooveProfile::kU); }
TEST(SimulateScanTest, ProfileV) { CheckProfile(GroovePattern::kEightPanel, GrooveProfile::kV); }
TEST(SimulateScanTest, ProfileFlat) {
  CheckProfile(GroovePattern::kTwelvePanel, GrooveProfile::kFlat);
}

TEST(SimulateScanTest, GrooveBottomWithNoise) {
  ScanSimOptions o;
  o.points = 200'000;
  const SimulatedScan scan = Simulate(o);
  const ScanTruth& t = scan.truth;
  const std::vector<Circle> circles = Circles(t);
  const double tol = kPebblePeakFactor * o.pebble_amplitude_mm + 5 * o.noise_sigma_mm + 0.01;
  int at_bottom = 0;
  for (const Eigen::Vector3f& pf : scan.cloud.points) {
    const Eigen::Vector3d q = pf.cast<double>() - t.center_mm;
    for (const Circle& c : circles) {
      if (GrooveDistance(c, q.normalized(), t.radius_mm) < 0.1) {
        ASSERT_NEAR(q.norm(), t.radius_mm - t.groove_depth_mm, tol);
        ++at_bottom;
        break;
      }
    }
  }
  EXPECT_GT(at_bottom, 100);
}

TEST(SimulateScanTest, FixedPose) {
  ScanSimOptions o;
  o.points = 1000;
  o.random_pose = false;
  const ScanTruth t = Simulate(o).truth;
  EXPECT_TRUE(t.T_S_B.linear().isIdentity(0));
  EXPECT_EQ(t.center_mm, Eigen::Vector3d(145.15, -11.8859, -326.682));
  // Ring-1 is the great circle in the XY plane of B (= S here), starting at the +X pole.
  const TrueCentreline& ring1 = t.centrelines[0];
  EXPECT_EQ(ring1.name, "ring-1");
  EXPECT_TRUE((ring1.points[0] - t.center_mm)
                  .isApprox(Eigen::Vector3d(t.radius_mm - t.groove_depth_mm, 0, 0)));
  for (const Eigen::Vector3d& p : ring1.points) EXPECT_NEAR(p.z(), t.center_mm.z(), 1e-9);
}

TEST(SimulateScanTest, RandomPoseRange) {
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    ScanSimOptions o;
    o.points = 1000;
    o.seed = seed;
    const ScanTruth t = Simulate(o).truth;
    EXPECT_LE(std::abs(t.center_mm.x()), 200);
    EXPECT_LE(std::abs(t.center_mm.y()), 200);
    EXPECT_GE(t.center_mm.z(), 300);
    EXPECT_LE(t.center_mm.z(), 600);
  }
}

TEST(TruthJsonTest, RoundTrip) {
  ScanSimOptions o;
  o.points = 5000;
  o.outlier_fraction = 0.01;
  o.seed = 0xFFFF'FFFF'FFFF'FFF0ULL;  // above 2^63: must stay an unsigned integer
  o.metres = true;
  const ScanTruth t = Simulate(o).truth;
  const std::string json = TruthToJson(t);
  absl::StatusOr<ScanTruth> back = TruthFromJson(json);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->center_mm, t.center_mm);
  EXPECT_EQ(back->radius_mm, t.radius_mm);
  EXPECT_EQ(back->T_S_B.matrix(), t.T_S_B.matrix());
  EXPECT_EQ(back->groove_width_mm, t.groove_width_mm);
  EXPECT_EQ(back->groove_depth_mm, t.groove_depth_mm);
  EXPECT_EQ(back->pattern, t.pattern);
  EXPECT_EQ(back->file_units, "m");
  EXPECT_EQ(back->seed, t.seed);
  EXPECT_EQ(back->points, t.points);
  EXPECT_EQ(back->outliers, t.outliers);
  ASSERT_EQ(back->centrelines.size(), t.centrelines.size());
  for (std::size_t i = 0; i < t.centrelines.size(); ++i) {
    EXPECT_EQ(back->centrelines[i].name, t.centrelines[i].name);
    EXPECT_EQ(back->centrelines[i].closed, t.centrelines[i].closed);
    EXPECT_EQ(back->centrelines[i].points, t.centrelines[i].points);
  }
  // And the text itself is stable.
  EXPECT_EQ(TruthToJson(*back), json);
}

TEST(TruthJsonTest, Errors) {
  EXPECT_EQ(TruthFromJson("{").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(TruthFromJson("[]").status().code(), absl::StatusCode::kInvalidArgument);
  ScanSimOptions o;
  o.points = 1000;
  const std::string good = TruthToJson(Simulate(o).truth);
  auto with = [&](const char* key, nlohmann::json value) {
    nlohmann::json j = nlohmann::json::parse(good);
    if (value.is_null()) {
      j.erase(key);
    } else {
      j[key] = value;
    }
    return TruthFromJson(j.dump()).status();
  };
  EXPECT_THAT(with("units", "m").message(), HasSubstr("units"));
  EXPECT_THAT(with("sphere", nullptr).message(), HasSubstr("sphere"));
  EXPECT_THAT(with("seed", -1).message(), HasSubstr("seed"));
  EXPECT_THAT(with("file_units", "inch").message(), HasSubstr("file_units"));
  EXPECT_THAT(with("T_S_B", nlohmann::json::array({1, 2})).message(), HasSubstr("T_S_B"));
  EXPECT_THAT(with("centrelines", nlohmann::json::array({{{"name", "x"}}})).message(),
              HasSubstr("centrelines[0].closed"));
}

TEST(SimulateScanTest, Deterministic) {
  ScanSimOptions o;
  o.points = 50'000;
  o.outlier_fraction = 0.02;
  o.floating_blobs = 2;
  o.logos = 2;
  o.holder_cap_deg = 15;
  const SimulatedScan a = Simulate(o);
  const SimulatedScan b = Simulate(o);
  ASSERT_EQ(a.cloud.size(), b.cloud.size());
  EXPECT_EQ(std::memcmp(a.cloud.points.data(), b.cloud.points.data(),
                        a.cloud.size() * sizeof(Eigen::Vector3f)),
            0);
  EXPECT_EQ(TruthToJson(a.truth), TruthToJson(b.truth));

  o.seed = 2;
  const SimulatedScan c = Simulate(o);
  EXPECT_NE(std::memcmp(a.cloud.points.data(), c.cloud.points.data(),
                        a.cloud.size() * sizeof(Eigen::Vector3f)),
            0);
  EXPECT_NE(a.truth.center_mm, c.truth.center_mm);

  // The ball (pose) depends on the seed only, not on the number of points.
  o.seed = 1;
  o.points = 20'000;
  EXPECT_EQ(Simulate(o).truth.T_S_B.matrix(), a.truth.T_S_B.matrix());
}

TEST(SimulateScanTest, Metres) {
  ScanSimOptions o;
  o.points = 20'000;
  o.outlier_fraction = 0.05;
  const SimulatedScan mm = Simulate(o);
  o.metres = true;
  const SimulatedScan m = Simulate(o);
  EXPECT_EQ(m.truth.file_units, "m");
  EXPECT_EQ(m.truth.center_mm, mm.truth.center_mm);  // truth stays in mm
  EXPECT_EQ(m.truth.radius_mm, mm.truth.radius_mm);
  ASSERT_EQ(m.cloud.size(), mm.cloud.size());
  for (std::size_t i = 0; i < m.cloud.size(); ++i) {
    ASSERT_LT((m.cloud.points[i] * 1000.f - mm.cloud.points[i]).norm(), 1e-3);
  }
}

TEST(SimulateScanTest, OneSidedSeesOnlyTheFront) {
  ScanSimOptions o;
  o.points = 100'000;
  o.one_sided = true;
  o.seed = 5;
  const SimulatedScan scan = Simulate(o);
  ASSERT_EQ(scan.cloud.size(), o.points);
  double min_z = 1;
  double max_z = -1;
  for (const Eigen::Vector3f& p : scan.cloud.points) {
    const Eigen::Vector3d v = (p.cast<double>() - scan.truth.center_mm).normalized();
    min_z = std::min(min_z, v.z());
    max_z = std::max(max_z, v.z());
  }
  // Directions with z_S ≤ 0.05 are not seen (noise moves a direction by < 0.002).
  EXPECT_GT(min_z, 0.05 - 0.002);
  EXPECT_LT(min_z, 0.06);
  EXPECT_GT(max_z, 0.999);
}

// A logo leaves a hole of exactly its angular radius, placed inside a panel, and drags the
// centroid away from it: the effect the seed paper measured (5.43 mm).
void CheckLogoHole(double logo_deg, double expected_shift_mm) {
  ScanSimOptions o;
  o.points = 500'000;
  o.logos = 1;
  o.logo_radius_deg = logo_deg;
  o.noise_sigma_mm = 0;  // noise would move points across the hole's rim by up to ~0.1°
  o.seed = 3;
  const SimulatedScan scan = Simulate(o);
  const ScanTruth& t = scan.truth;
  const Eigen::Vector3d shift = Centroid(scan.cloud) - t.center_mm;
  EXPECT_NEAR(shift.norm(), expected_shift_mm, 0.35);
  EXPECT_NEAR(shift.norm(), CapCentroidShift(t.radius_mm, logo_deg * kDeg), 0.35);

  // The hole: the largest empty cap opposite the shift.
  const auto [h, empty] =
      LargestEmptyCap(scan.cloud, t.center_mm, -shift.normalized(), (logo_deg + 10) * kDeg);
  EXPECT_GE(empty, logo_deg * kDeg - 2e-4);
  EXPECT_LT(empty, (logo_deg + 0.5) * kDeg);
  // Every point of the logo is at least groove_width from every groove centreline.
  const double width_rad = t.groove_width_mm / t.radius_mm;
  for (const Circle& c : Circles(t)) {
    const double clearance = std::abs(std::acos(std::clamp(h.dot(c.axis), -1.0, 1.0)) - c.rho);
    EXPECT_GE(clearance - logo_deg * kDeg, width_rad - 0.5 * kDeg);
  }
}

TEST(SimulateScanTest, LogoHoleDefaultRadius) { CheckLogoHole(22.0, 4.02); }
TEST(SimulateScanTest, LogoHoleReproducesPaperDrift) { CheckLogoHole(25.65, 5.43); }

TEST(SimulateScanTest, HolderCapIsAnEmptyPanelCap) {
  ScanSimOptions o;
  o.points = 300'000;
  o.holder_cap_deg = 30;
  o.pattern = GroovePattern::kTwelvePanel;
  o.noise_sigma_mm = 0;
  const SimulatedScan scan = Simulate(o);
  const ScanTruth& t = scan.truth;
  const Eigen::Vector3d shift = Centroid(scan.cloud) - t.center_mm;
  const auto [h, empty] = LargestEmptyCap(scan.cloud, t.center_mm, -shift.normalized(), 40 * kDeg);
  EXPECT_GE(empty, 30 * kDeg - 2e-4);
  EXPECT_LT(empty, 30.5 * kDeg);
  // Centred on a panel centre: as far from the nearest groove as any direction can be, 25° on
  // the 12-panel ball.
  double clearance = kPi;
  for (const Circle& c : Circles(t)) {
    clearance =
        std::min(clearance, std::abs(std::acos(std::clamp(h.dot(c.axis), -1.0, 1.0)) - c.rho));
  }
  EXPECT_NEAR(clearance, 25 * kDeg, 0.1 * kDeg);
}

// Every hole in the cloud (empty cap wider than min_rad), found without the simulator's logo list:
// a Fibonacci lattice of directions is scored by its angle to the nearest point, and the best
// lattice direction left is refined into a hole until none is wider than min_rad.
std::vector<std::pair<Eigen::Vector3d, double>> Holes(const PointCloud& cloud,
                                                      const Eigen::Vector3d& centre,
                                                      double min_rad) {
  std::vector<Eigen::Vector3d> dirs;
  for (std::size_t i = 0; i < cloud.size(); i += 3) {  // a third of the points: 0.6° spacing
    dirs.push_back((cloud.points[i].cast<double>() - centre).normalized());
  }
  const int n = 4000;  // lattice spacing about 3.2°
  std::vector<std::pair<Eigen::Vector3d, double>> lattice;
  for (int k = 0; k < n; ++k) {
    const double z = 1 - (2 * k + 1.0) / n;
    const double phi = k * kPi * (3 - std::sqrt(5.0));
    const double rxy = std::sqrt(1 - z * z);
    const Eigen::Vector3d u(rxy * std::cos(phi), rxy * std::sin(phi), z);
    double best_dot = -1;
    for (const Eigen::Vector3d& v : dirs) best_dot = std::max(best_dot, v.dot(u));
    const double clearance = std::acos(std::clamp(best_dot, -1.0, 1.0));
    if (clearance > min_rad) lattice.emplace_back(u, clearance);
  }
  std::vector<std::pair<Eigen::Vector3d, double>> holes;
  while (!lattice.empty() && holes.size() < 50) {
    const auto widest =
        std::max_element(lattice.begin(), lattice.end(),
                         [](const auto& a, const auto& b) { return a.second < b.second; });
    const auto hole = LargestEmptyCap(cloud, centre, widest->first, widest->second + 5 * kDeg);
    holes.push_back(hole);
    std::erase_if(lattice, [&](const auto& l) {
      return std::acos(std::clamp(l.first.dot(hole.first), -1.0, 1.0)) < hole.second + 2 * kDeg;
    });
  }
  return holes;
}

TEST(SimulateScanTest, ManyLogosStayApart) {
  ScanSimOptions o;
  o.points = 300'000;
  o.logos = 6;
  o.logo_radius_deg = 10;
  o.holder_cap_deg = 20;
  o.noise_sigma_mm = 0;  // noise would move points across the holes' rims
  const SimulatedScan scan = Simulate(o);
  const ScanTruth& t = scan.truth;
  ASSERT_EQ(scan.cloud.size(), o.points);
  const std::vector<std::pair<Eigen::Vector3d, double>> holes =
      Holes(scan.cloud, t.center_mm, 5 * kDeg);
  // Six logos and the holder cap, each a hole of its own radius: no two merged or overlapping.
  ASSERT_EQ(holes.size(), 7u);
  int caps = 0, logos = 0;
  for (const auto& [h, r] : holes) {
    if (r > 15 * kDeg) {
      ++caps;
      EXPECT_GE(r, 20 * kDeg - 2e-4);
      EXPECT_LT(r, 20.5 * kDeg);
    } else {
      ++logos;
      EXPECT_GE(r, 10 * kDeg - 2e-4);
      EXPECT_LT(r, 10.5 * kDeg);
    }
  }
  EXPECT_EQ(caps, 1);
  EXPECT_EQ(logos, 6);
  // At least groove_width between any two holes' rims, and from every logo to every groove
  // centreline (the 0.5° allow for the rims found in a finite cloud).
  const double width_rad = t.groove_width_mm / t.radius_mm;
  for (std::size_t i = 0; i < holes.size(); ++i) {
    for (std::size_t j = i + 1; j < holes.size(); ++j) {
      const double apart = std::acos(std::clamp(holes[i].first.dot(holes[j].first), -1.0, 1.0));
      EXPECT_GE(apart - holes[i].second - holes[j].second, width_rad - 0.5 * kDeg)
          << "holes " << i << " and " << j;
    }
    if (holes[i].second > 15 * kDeg) continue;  // the holder cap may cross grooves
    for (const Circle& c : Circles(t)) {
      const double clearance =
          std::abs(std::acos(std::clamp(holes[i].first.dot(c.axis), -1.0, 1.0)) - c.rho);
      EXPECT_GE(clearance - holes[i].second, width_rad - 0.5 * kDeg) << "logo hole " << i;
    }
  }
}

TEST(SimulateScanTest, LogoThatCannotFitIsAnError) {
  // The 8-panel ball's largest panel is a half-disc whose in-circle has a 25° radius, so a 22°
  // logo kept 6 mm (3.1°) from the grooves does not fit; 21° does.
  ScanSimOptions o;
  o.points = 2000;
  o.pattern = GroovePattern::kEightPanel;
  o.logos = 1;
  o.logo_radius_deg = 22;
  const absl::Status s = SimulateScan(o).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("logo_radius_deg = 22"));
  EXPECT_THAT(s.message(), HasSubstr("fits up to 21.8"));
  o.logo_radius_deg = 21;
  EXPECT_TRUE(SimulateScan(o).ok());
}

TEST(SimulateScanTest, ExactCountWithOutliersAndBlobs) {
  ScanSimOptions o;
  o.points = 100'000;
  o.outlier_fraction = 0.1;
  o.floating_blobs = 3;
  const SimulatedScan scan = Simulate(o);
  const ScanTruth& t = scan.truth;
  ASSERT_EQ(scan.cloud.size(), o.points);
  EXPECT_EQ(t.points, o.points);
  EXPECT_EQ(t.outliers, 10'000u + 3u * 300u);
  const double box = t.radius_mm + 30;
  int far = 0;
  int outside_box = 0;
  for (const Eigen::Vector3f& pf : scan.cloud.points) {
    const Eigen::Vector3d q = pf.cast<double>() - t.center_mm;
    if (std::abs(q.norm() - t.radius_mm) > 5) ++far;
    if (q.cwiseAbs().maxCoeff() > box + 1e-3) ++outside_box;
  }
  // Uniform outliers: ~7% of the box lies within ±5 mm of the surface; blobs are 10–40 mm off.
  EXPECT_GT(far, 8000);
  EXPECT_LE(far, 10'900);
  // Only blob points (up to 40 mm + a few σ off the surface) can leave the grown box.
  EXPECT_LE(outside_box, 900);
}

TEST(SimulateScanTest, FiveHundredThousandPointsQuickly) {
  ScanSimOptions o;  // 500k points
  const auto start = std::chrono::steady_clock::now();
  const SimulatedScan scan = Simulate(o);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_EQ(scan.cloud.size(), 500'000u);
  RecordProperty("seconds", std::to_string(seconds));
  std::printf("500k points in %.3f s\n", seconds);
#ifdef NDEBUG
  EXPECT_LT(seconds, 2.0);  // generous: the target is well under 1 s on one core
#endif
}

}  // namespace
}  // namespace inkcell::sim

namespace inkcell::sim {
namespace {

// The smallest angle (deg) between the gripper axis (either way) and the directions from the
// ball centre to the grooves' centrelines.
double GrooveAngleFromAxisDeg(const ScanTruth& t, const Eigen::Vector3d& axis) {
  double best = 180;
  for (const TrueCentreline& c : t.centrelines) {
    for (const Eigen::Vector3d& p : c.points) {
      const double cosine = std::abs((p - t.center_mm).normalized().dot(axis.normalized()));
      best = std::min(best, std::acos(std::min(1.0, cosine)) * 180 / std::numbers::pi);
    }
  }
  return best;
}

// Clamped in the gripper: B's panel pair farthest from every groove lies on the gripper axis,
// whatever the random turn about it; the grooves keep that pair's clearance (paper 45°, 8-panel
// 25°, 12-panel 20°), where a random orientation brings one within a few degrees of the axis.
TEST(ClampTest, TheGrooveFreePanelPairIsOnTheGripperAxis) {
  const std::pair<GroovePattern, double> cases[] = {{GroovePattern::kPaper, 44.0},
                                                    {GroovePattern::kEightPanel, 24.0},
                                                    {GroovePattern::kTwelvePanel, 19.0}};
  for (const auto& [pattern, min_deg] : cases) {
    double random_min = 180;
    for (std::uint64_t seed = 1; seed <= 3; ++seed) {
      ScanSimOptions o;
      o.seed = seed;
      o.pattern = pattern;
      o.points = 20'000;
      o.random_pose = false;
      o.random_rotation = true;
      auto loose = SimulateScan(o);
      ASSERT_TRUE(loose.ok()) << loose.status();
      random_min = std::min(random_min, GrooveAngleFromAxisDeg(loose->truth, kCellClampAxisS));
      o.clamp_axis_S = kCellClampAxisS;
      auto clamped = SimulateScan(o);
      ASSERT_TRUE(clamped.ok()) << clamped.status();
      EXPECT_GE(GrooveAngleFromAxisDeg(clamped->truth, kCellClampAxisS), min_deg)
          << GroovePatternName(pattern) << " seed " << seed;
      // The centre stays where the cell holds the ball; the turn about the axis is the seed's.
      EXPECT_LT((clamped->truth.center_mm - loose->truth.center_mm).norm(), 1e-9);
    }
    EXPECT_LT(random_min, min_deg) << GroovePatternName(pattern);
  }
}

// A clamped ball's holder cap is the gripper's two cups: nothing is scanned within the cap's
// radius of either end of the clamp axis, and points are scanned just outside it.
TEST(ClampTest, TheHolderCapIsOneCupOnEachClampedPanel) {
  ScanSimOptions o;
  o.seed = 5;
  o.pattern = GroovePattern::kTwelvePanel;
  o.points = 100'000;
  o.noise_sigma_mm = 0;
  o.random_pose = false;
  o.random_rotation = true;
  o.clamp_axis_S = kCellClampAxisS;
  o.holder_cap_deg = 15;
  auto scan = SimulateScan(o);
  ASSERT_TRUE(scan.ok()) << scan.status();
  int near_plus = 0, near_minus = 0, inside = 0;
  for (const Eigen::Vector3f& p : scan->cloud.points) {
    const Eigen::Vector3d u = (p.cast<double>() - scan->truth.center_mm).normalized();
    const double deg =
        std::acos(std::clamp(u.dot(kCellClampAxisS), -1.0, 1.0)) * 180 / std::numbers::pi;
    inside += deg < 14.5 || deg > 165.5;
    near_plus += deg >= 15.5 && deg < 20;
    near_minus += deg > 160 && deg <= 164.5;
  }
  EXPECT_EQ(inside, 0);
  EXPECT_GT(near_plus, 100);
  EXPECT_GT(near_minus, 100);
}

}  // namespace
}  // namespace inkcell::sim
