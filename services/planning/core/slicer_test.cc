#include "services/planning/core/slicer.h"

#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <numbers>
#include <random>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace inkcell::planning {
namespace {

using ::testing::HasSubstr;

constexpr double kBallRadius = 119.0;  // mm, a size-7 ball

std::unique_ptr<Slicer> Conical(double step_deg) {
  absl::StatusOr<std::unique_ptr<Slicer>> s = MakeConicalSlicer(step_deg);
  EXPECT_TRUE(s.ok()) << s.status();
  return s.ok() ? *std::move(s) : nullptr;
}

std::unique_ptr<Slicer> Planar(int layers) {
  absl::StatusOr<std::unique_ptr<Slicer>> s = MakePlanarSlicer(layers);
  EXPECT_TRUE(s.ok()) << s.status();
  return s.ok() ? *std::move(s) : nullptr;
}

// Point on the sphere of radius r at polar angle theta from +X and azimuth phi about X.
Eigen::Vector3f PointOnSphere(double r, double theta, double phi) {
  return Eigen::Vector3d(r * std::cos(theta), r * std::sin(theta) * std::cos(phi),
                         r * std::sin(theta) * std::sin(phi))
      .cast<float>();
}

// Layer of every point (-1 when in none); fails the test when a point is in two layers.
std::vector<int> LayerOf(const std::vector<Layer>& layers, std::size_t n) {
  std::vector<int> of(n, -1);
  for (const Layer& l : layers) {
    for (std::uint32_t i : l.points) {
      EXPECT_LT(i, n);
      if (i >= n) continue;
      EXPECT_EQ(of[i], -1) << "point " << i << " in layers " << of[i] << " and " << l.index;
      of[i] = l.index;
    }
  }
  return of;
}

std::vector<Eigen::Vector3f> RandomSpherePoints(int n, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g;
  std::uniform_real_distribution<double> shell(kBallRadius - 3.0,
                                               kBallRadius + 1.0);  // groove depth
  std::vector<Eigen::Vector3f> pts;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d d = Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
    pts.push_back((shell(rng) * d).cast<float>());
  }
  return pts;
}

double Theta(const Eigen::Vector3f& p) { return std::atan2(std::hypot(p.y(), p.z()), p.x()); }

TEST(SlicerTest, ConicalLayersAndBoundsFromTheStep) {
  std::unique_ptr<Slicer> s = Conical(3.6);
  ASSERT_NE(s, nullptr);
  EXPECT_EQ(s->name(), "conical");
  EXPECT_EQ(s->layers(), 50);  // the paper: 49 cones, 50 layers
  EXPECT_NEAR(s->EquatorLayerWidth(kBallRadius), kBallRadius * std::numbers::pi / 50, 1e-12);
  const std::vector<Layer> layers = s->Slice({}, kBallRadius);
  ASSERT_EQ(layers.size(), 50u);
  for (int k = 0; k < 50; ++k) {
    EXPECT_EQ(layers[k].index, k);
    EXPECT_NEAR(layers[k].lower, k * std::numbers::pi / 50, 1e-12) << k;
    EXPECT_NEAR(layers[k].upper, (k + 1) * std::numbers::pi / 50, 1e-12) << k;
    EXPECT_TRUE(layers[k].points.empty()) << k;
  }
  EXPECT_EQ(Conical(45.0)->layers(), 4);
  EXPECT_EQ(Conical(0.05)->layers(), 3600);
}

TEST(SlicerTest, PlanarLayersAndBoundsOverTheDiameter) {
  std::unique_ptr<Slicer> s = Planar(50);
  ASSERT_NE(s, nullptr);
  EXPECT_EQ(s->name(), "planar");
  EXPECT_EQ(s->layers(), 50);
  EXPECT_NEAR(s->EquatorLayerWidth(kBallRadius), 2 * kBallRadius / 50, 1e-12);
  const std::vector<Layer> layers = s->Slice({}, kBallRadius);
  ASSERT_EQ(layers.size(), 50u);
  for (int k = 0; k < 50; ++k) {
    EXPECT_EQ(layers[k].index, k);
    EXPECT_NEAR(layers[k].lower, k * 2 * kBallRadius / 50, 1e-9) << k;
    EXPECT_NEAR(layers[k].upper, (k + 1) * 2 * kBallRadius / 50, 1e-9) << k;
    EXPECT_TRUE(layers[k].points.empty()) << k;
  }
}

TEST(SlicerTest, EveryPointInExactlyOneLayerWithinItsBounds) {
  const std::vector<Eigen::Vector3f> pts = RandomSpherePoints(20000, 7);
  for (const std::unique_ptr<Slicer>& s : {Conical(3.6), Planar(50), Conical(15.0), Planar(7)}) {
    ASSERT_NE(s, nullptr);
    const std::vector<Layer> layers = s->Slice(pts, kBallRadius);
    ASSERT_EQ(static_cast<int>(layers.size()), s->layers()) << s->name();
    std::size_t total = 0;
    for (const Layer& l : layers) total += l.points.size();
    EXPECT_EQ(total, pts.size()) << s->name();
    const std::vector<int> of = LayerOf(layers, pts.size());
    int non_empty = 0;
    for (const Layer& l : layers) non_empty += l.points.empty() ? 0 : 1;
    EXPECT_EQ(non_empty, s->layers()) << s->name() << ": 20000 points leave no layer empty";
    for (std::size_t i = 0; i < pts.size(); ++i) {
      ASSERT_GE(of[i], 0) << s->name() << " point " << i << " in no layer";
      const Layer& l = layers[of[i]];
      // The sliced quantity: polar angle (conical) or distance from the +X pole along −X.
      const double q = s->name() == "conical" ? Theta(pts[i]) : kBallRadius - pts[i].x();
      const bool outer = of[i] == 0 || of[i] == s->layers() - 1;  // clamped beyond ±R (planar)
      if (!outer) {
        EXPECT_GE(q, l.lower - 1e-9) << s->name() << " point " << i;
        EXPECT_LT(q, l.upper + 1e-9) << s->name() << " point " << i;
      }
    }
  }
}

TEST(SlicerTest, LayerIndexIsMonotoneInTheAngleFromThePlusXPole) {
  // A meridian from the +X pole to the −X pole, and a second one at another azimuth.
  std::vector<Eigen::Vector3f> pts;
  std::vector<double> theta;
  for (double phi : {0.3, 2.5}) {
    for (int i = 0; i <= 3000; ++i) {
      theta.push_back(std::numbers::pi * i / 3000.0);
      pts.push_back(PointOnSphere(kBallRadius, theta.back(), phi));
    }
  }
  for (const std::unique_ptr<Slicer>& s : {Conical(3.6), Planar(50)}) {
    ASSERT_NE(s, nullptr);
    const std::vector<int> of = LayerOf(s->Slice(pts, kBallRadius), pts.size());
    for (std::size_t m = 0; m < 2; ++m) {
      const std::size_t begin = m * 3001;
      EXPECT_EQ(of[begin], 0) << s->name() << ": the +X pole is layer 0";
      EXPECT_EQ(of[begin + 3000], s->layers() - 1) << s->name() << ": the −X pole is the last";
      for (std::size_t i = begin + 1; i <= begin + 3000; ++i) {
        ASSERT_GE(of[i], of[i - 1]) << s->name() << " at theta " << theta[i];
        ASSERT_LE(of[i], of[i - 1] + 1) << s->name() << ": no layer skipped at " << theta[i];
      }
    }
  }
  // Conical: away from the boundaries, the layer is floor(θ / Δθ) for either meridian.
  std::unique_ptr<Slicer> c = Conical(3.6);
  for (int k = 0; k < 50; ++k) {
    const double mid = (k + 0.5) * std::numbers::pi / 50;
    const std::vector<int> of =
        LayerOf(c->Slice({PointOnSphere(kBallRadius, mid, 0.0), PointOnSphere(40.0, mid, 4.0)},
                         kBallRadius),
                2);
    EXPECT_EQ(of[0], k);
    EXPECT_EQ(of[1], k) << "the conical layer does not depend on the distance from the centre";
  }
}

TEST(SlicerTest, PointOnABoundaryBelongsToTheLayerAbove) {
  // Bounds that are exact in floating point: 45° cones, 4 slabs of 2R / 4.
  std::unique_ptr<Slicer> c = Conical(45.0);
  ASSERT_NE(c, nullptr);
  const std::vector<Eigen::Vector3f> on_cones = {
      {1, 0, 0},    // θ = 0: +X pole
      {1, 1, 0},    // θ = 45°: boundary of layers 0 | 1
      {0, 0, 5},    // θ = 90°: the equator, boundary 1 | 2
      {-1, 0, 1},   // θ = 135°: boundary 2 | 3
      {-1, 0, 0}};  // θ = 180°: −X pole, clamped into the last layer
  EXPECT_EQ(LayerOf(c->Slice(on_cones, 1.0), on_cones.size()), (std::vector<int>{0, 1, 2, 3, 3}));

  std::unique_ptr<Slicer> p = Planar(4);
  ASSERT_NE(p, nullptr);
  const float r = 10.0f;  // slabs of 5 mm: x in (5, 10], (0, 5], (−5, 0], [−10, −5]
  const std::vector<Eigen::Vector3f> on_planes = {{10, 0, 0},  {5, 3, 0},  {0, 0, 10}, {-5, 1, 1},
                                                  {-10, 0, 0}, {12, 0, 0}, {-12, 0, 0}};
  EXPECT_EQ(LayerOf(p->Slice(on_planes, r), on_planes.size()),
            (std::vector<int>{0, 1, 2, 3, 3, 0, 3}));
}

TEST(SlicerTest, EmptyInputGivesEveryLayerEmpty) {
  for (const std::unique_ptr<Slicer>& s : {Conical(3.6), Planar(12)}) {
    ASSERT_NE(s, nullptr);
    const std::vector<Layer> layers = s->Slice({}, kBallRadius);
    ASSERT_EQ(static_cast<int>(layers.size()), s->layers());
    for (const Layer& l : layers) EXPECT_TRUE(l.points.empty()) << s->name() << " " << l.index;
  }
}

TEST(SlicerTest, BadOptionsAreInvalidArgument) {
  for (double step :
       {0.0, -3.6, 7.0, 3.7, 90.0, 180.0, 0.01, std::numeric_limits<double>::quiet_NaN(),
        std::numeric_limits<double>::infinity()}) {
    const absl::StatusOr<std::unique_ptr<Slicer>> s = MakeConicalSlicer(step);
    ASSERT_FALSE(s.ok()) << "step " << step;
    EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument) << step;
    EXPECT_THAT(std::string(s.status().message()), HasSubstr("conical slicing step")) << step;
  }
  for (int layers : {-1, 0, 3, 3601}) {
    const absl::StatusOr<std::unique_ptr<Slicer>> s = MakePlanarSlicer(layers);
    ASSERT_FALSE(s.ok()) << layers;
    EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument) << layers;
    EXPECT_THAT(std::string(s.status().message()), HasSubstr(std::to_string(layers)));
  }
  EXPECT_TRUE(MakeConicalSlicer(45.0).ok());
  EXPECT_TRUE(MakePlanarSlicer(4).ok());
  EXPECT_TRUE(MakePlanarSlicer(3600).ok());
}

}  // namespace
}  // namespace inkcell::planning
