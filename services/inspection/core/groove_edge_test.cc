// The grooves' width on the ball and the widening to the recipe's width (groove_edge.h), against
// bands drawn on a sphere through a pinhole camera with exact pixel areas (8 × 8 samples).
#include "services/inspection/core/groove_edge.h"

#include <cmath>
#include <numbers>

#include "Eigen/Geometry"
#include "gtest/gtest.h"

namespace inkcell::inspection {
namespace {

constexpr double kRadiusMm = 110.25;

struct Scene {
  int size = 400;
  double focal_px = 1100;
  double outline_px = 150;  // the ball's radius in the image
  double distance_mm() const { return kRadiusMm / std::sin(std::atan(outline_px / focal_px)); }
};

// Groove fraction of every pixel: the share of it whose ray meets the ball within `half_mm` of
// one of the great circles with unit normals `normals` (frame: camera, z along the view).
GreyImage Bands(const Scene& s, const std::vector<Eigen::Vector3d>& normals, double half_mm) {
  GreyImage g{s.size, s.size, std::vector<float>(static_cast<std::size_t>(s.size) * s.size, 0)};
  const double c = 0.5 * (s.size - 1), d = s.distance_mm();
  constexpr int kSub = 8;
  for (int y = 0; y < s.size; ++y) {
    for (int x = 0; x < s.size; ++x) {
      if (std::hypot(x - c, y - c) > s.outline_px + 2) continue;
      int in = 0;
      for (int j = 0; j < kSub; ++j) {
        for (int i = 0; i < kSub; ++i) {
          const Eigen::Vector3d ray = Eigen::Vector3d(x - c - 0.5 + (i + 0.5) / kSub,
                                                      y - c - 0.5 + (j + 0.5) / kSub, s.focal_px)
                                          .normalized();
          const double b = d * ray.z(), disc = b * b - (d * d - kRadiusMm * kRadiusMm);
          if (disc < 0) continue;
          const Eigen::Vector3d p = (b - std::sqrt(disc)) * ray - Eigen::Vector3d(0, 0, d);
          // Lateral distance on the surface from the circle: R · asin(|n · p| / R).
          for (const Eigen::Vector3d& n : normals) {
            if (kRadiusMm * std::asin(std::abs(n.dot(p)) / kRadiusMm) < half_mm) {
              ++in;
              break;
            }
          }
        }
      }
      g.data[static_cast<std::size_t>(y) * s.size + x] = static_cast<float>(in) / (kSub * kSub);
    }
  }
  return g;
}

// The inspected disc: within 0.92 of the outline.
Mask Disc(const Scene& s) {
  Mask m = MakeMask(s.size, s.size);
  const double c = 0.5 * (s.size - 1);
  for (int y = 0; y < s.size; ++y)
    for (int x = 0; x < s.size; ++x) m.Set(x, y, std::hypot(x - c, y - c) < 0.92 * s.outline_px);
  return m;
}

double Sum(const GreyImage& g, const Mask& m) {
  double a = 0;
  for (std::size_t i = 0; i < g.data.size(); ++i) a += m.data[i] ? g.data[i] : 0;
  return a;
}

std::vector<Eigen::Vector3d> Circles() {
  // Three great circles at various tilts to the view, crossing in the disc.
  return {Eigen::Vector3d(1, 0.2, 0.3).normalized(), Eigen::Vector3d(0.1, 1, -0.4).normalized(),
          Eigen::Vector3d(0.6, -0.6, 0.5).normalized()};
}

TEST(BallProjection, ScalesAtTheCentreAndTowardsTheOutline) {
  const Scene s;
  absl::StatusOr<BallProjection> p =
      BallProjection::FromOutline(199.5, 199.5, s.outline_px, s.focal_px, kRadiusMm);
  ASSERT_TRUE(p.ok()) << p.status();
  double st, sr, ux, uy;
  ASSERT_TRUE(p->Scales(199.5, 199.5, &st, &sr, &ux, &uy));
  EXPECT_NEAR(st, s.focal_px / (s.distance_mm() - kRadiusMm), 1e-9);
  EXPECT_NEAR(sr, st, 1e-9);
  // Towards the outline the radial scale falls to 0 (the surface turns away), the tangential
  // one to f / distance of the tangent point.
  ASSERT_TRUE(p->Scales(199.5 + 0.99 * s.outline_px, 199.5, &st, &sr, &ux, &uy));
  EXPECT_LT(sr, 0.35 * st);
  EXPECT_NEAR(ux, 1, 1e-12);
  EXPECT_FALSE(p->Scales(199.5 + 1.01 * s.outline_px, 199.5, &st, &sr, &ux, &uy));
  EXPECT_FALSE(BallProjection::FromOutline(0, 0, 200, 150, kRadiusMm).ok());
  EXPECT_FALSE(BallProjection::FromOutline(0, 0, 200, 1000, 0).ok());
}

TEST(GrooveWidthOnBall, ReadsTheBandsWidthOnTheBall) {
  for (double focal : {700.0, 1100.0, 5000.0}) {
    for (double width : {4.0, 6.0}) {
      Scene s;
      s.focal_px = focal;
      const GreyImage g = Bands(s, Circles(), 0.5 * width);
      absl::StatusOr<BallProjection> p =
          BallProjection::FromOutline(199.5, 199.5, s.outline_px, s.focal_px, kRadiusMm);
      ASSERT_TRUE(p.ok());
      absl::StatusOr<GrooveWidth> w =
          GrooveWidthOnBall(g, PixelBox{0, 0, s.size, s.size}, Disc(s), *p);
      ASSERT_TRUE(w.ok()) << w.status();
      EXPECT_NEAR(w->median_mm, width, 0.005 * width) << "focal " << focal;
      EXPECT_LT(w->quartile3_mm - w->quartile1_mm, 0.05 * width) << "focal " << focal;
    }
  }
}

TEST(WidenOnBall, MovesEveryEdgeByTheLengthOnTheBall) {
  const Scene s;
  const GreyImage narrow = Bands(s, Circles(), 2.4), wide = Bands(s, Circles(), 3.0);
  absl::StatusOr<BallProjection> p =
      BallProjection::FromOutline(199.5, 199.5, s.outline_px, s.focal_px, kRadiusMm);
  ASSERT_TRUE(p.ok());
  const GreyImage widened = WidenOnBall(narrow, PixelBox{0, 0, s.size, s.size}, *p, 0.6);
  const Mask disc = Disc(s);
  EXPECT_NEAR(Sum(widened, disc), Sum(wide, disc), 0.01 * Sum(wide, disc));
  // Pixel by pixel: the widened grooves' half contour is the wide bands' (pixels on the other side
  // of it: a few of the edge pixels, where the two read within a fraction of each other).
  int edge = 0, other_side = 0;
  for (std::size_t i = 0; i < wide.data.size(); ++i) {
    if (!disc.data[i]) continue;
    edge += wide.data[i] > 0 && wide.data[i] < 1;
    other_side += (widened.data[i] >= 0.5f) != (wide.data[i] >= 0.5f);
  }
  EXPECT_LT(other_side, 0.05 * edge) << other_side << " of " << edge;
  // No widening: a copy.
  const GreyImage same = WidenOnBall(narrow, PixelBox{0, 0, s.size, s.size}, *p, 0);
  EXPECT_EQ(same.data, narrow.data);
}

}  // namespace
}  // namespace inkcell::inspection
