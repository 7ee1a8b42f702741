#include "services/planning/core/preview.h"

#include <cmath>
#include <filesystem>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "gtest/gtest.h"

namespace inkcell::planning {
namespace {

constexpr double kRadius = 110.0;
constexpr double kDeg = M_PI / 180.0;
constexpr double kGrooveDepth = 2.0;

// Direction (frame B) of polar angle θ and azimuth φ, degrees, at distance `r`.
Eigen::Vector3d At(double theta_deg, double phi_deg, double r = kRadius) {
  const double t = theta_deg * kDeg, p = phi_deg * kDeg;
  return r * Eigen::Vector3d(std::cos(t), std::sin(t) * std::cos(p), std::sin(t) * std::sin(p));
}

// A sphere of ~70 k points (Fibonacci lattice, frame B) with a groove along the great circle
// x = 0 (θ = 90°): points with |x| < 3 mm lie kGrooveDepth below the radius. A scan hole (no
// points) around θ = 130°, φ = 100°.
std::vector<Eigen::Vector3f> GroovedSphere() {
  std::vector<Eigen::Vector3f> cloud;
  const int n = 70000;
  const double golden = M_PI * (3.0 - std::sqrt(5.0));
  const Eigen::Vector3d hole = At(130, 100, 1.0);
  for (int i = 0; i < n; ++i) {
    const double x = 1.0 - 2.0 * (i + 0.5) / n;
    const double rho = std::sqrt(1.0 - x * x);
    const Eigen::Vector3d u(x, rho * std::cos(golden * i), rho * std::sin(golden * i));
    if (std::acos(u.dot(hole)) < 12 * kDeg) continue;
    const double r = std::abs(kRadius * x) < 3.0 ? kRadius - kGrooveDepth : kRadius;
    cloud.push_back((r * u).cast<float>());
  }
  return cloud;
}

// A curve through the given (θ, φ) samples, ≤ 1 mm apart, on the sphere.
InkCurve MakeCurve(const std::string& name, bool closed, int samples,
                   const std::function<Eigen::Vector3d(double)>& at) {
  InkCurve curve;
  curve.name = name;
  curve.closed = closed;
  for (int i = 0; i < samples; ++i) {
    curve.points.push_back(at(static_cast<double>(i) / (closed ? samples : samples - 1)));
  }
  for (std::size_t i = 0; i < curve.points.size(); ++i) {
    curve.normals.push_back(curve.points[i].normalized());
    const Eigen::Vector3d& next = curve.points[(i + 1) % curve.points.size()];
    curve.tangents.push_back((next - curve.points[i]).normalized());
    if (i + 1 < curve.points.size() || closed) curve.length_mm += (next - curve.points[i]).norm();
  }
  return curve;
}

PreviewInput MakeInput() {
  PreviewInput in;
  in.cloud_B = GroovedSphere();
  in.radius_mm = kRadius;
  // Ring in the plane z = 0: through both poles, along φ = 0 and φ = 180°. Starts at the +X pole.
  in.curves.push_back(MakeCurve("ring-1", true, 720, [](double t) {
    return Eigen::Vector3d(kRadius * std::cos(2 * M_PI * t), kRadius * std::sin(2 * M_PI * t), 0);
  }));
  // An open arc on the cone θ = 45°, φ from −120° to −30°.
  in.curves.push_back(MakeCurve("arc", false, 200, [](double t) { return At(45, -120 + 90 * t); }));
  // An open arc on θ = 135° across the φ = ±180° seam, from 150° to 210° (= −150°).
  in.curves.push_back(
      MakeCurve("seam", false, 120, [](double t) { return At(135, 150 + 60 * t); }));
  Transition tr;
  tr.from = "ring-1";
  tr.to = "arc";
  tr.kind = TransitionKind::kRetract;
  tr.points = {At(0, 0, kRadius + 20), At(45, -120, kRadius + 20)};
  tr.length_mm = (tr.points[1] - tr.points[0]).norm();
  in.transitions.push_back(tr);
  in.title = "synthetic ball: 3 curves";
  return in;
}

PreviewOptions SmallOptions() {
  PreviewOptions options;
  options.width = 720;
  options.height = 360;
  return options;
}

Rgb PixelAt(const Image& image, const PreviewLayout& layout, double theta, double phi) {
  const Eigen::Vector2d p = layout.ImagePixel(At(theta, phi));
  return GetPixel(image, static_cast<int>(std::lround(p.x())),
                  static_cast<int>(std::lround(p.y())));
}

bool Bluish(Rgb c) { return c.b > c.r + 60 && c.b > c.g + 20; }
bool Yellowish(Rgb c) { return c.r > 200 && c.g > 200 && c.b < 110; }

class PreviewTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    input_ = new PreviewInput(MakeInput());
    absl::StatusOr<Image> image = RenderPlanPreview(*input_, SmallOptions());
    ASSERT_TRUE(image.ok()) << image.status();
    image_ = new Image(*std::move(image));
  }
  static void TearDownTestSuite() {
    delete input_;
    delete image_;
  }
  static PreviewInput* input_;
  static Image* image_;
};
PreviewInput* PreviewTest::input_ = nullptr;
Image* PreviewTest::image_ = nullptr;

TEST_F(PreviewTest, SizeFollowsTheLayout) {
  const PreviewLayout layout = ComputePreviewLayout(SmallOptions());
  EXPECT_EQ(layout.map_width, 720);
  EXPECT_EQ(layout.map_height, 360);
  EXPECT_EQ(image_->width, layout.image_width);
  EXPECT_EQ(image_->height, layout.image_height);
  EXPECT_GE(layout.image_width, layout.map_x + layout.map_width);
  EXPECT_GE(layout.image_height, layout.map_y + layout.map_height);
  // The map's corners: (θ, φ) = (0, −180°) top-left, (180°, 180°) bottom-right.
  EXPECT_NEAR(layout.MapPixel(At(1e-9, -180 + 1e-9)).x(), -0.5, 1e-3);
  EXPECT_NEAR(layout.MapPixel(At(90, 0)).x(), 359.5, 1e-9);
  EXPECT_NEAR(layout.MapPixel(At(90, 0)).y(), 179.5, 1e-9);
}

TEST_F(PreviewTest, GrooveIsBlueAndSurfaceYellow) {
  const PreviewLayout layout = ComputePreviewLayout(SmallOptions());
  for (double phi : {-170.0, -100.0, -50.0, 20.0, 75.0, 130.0}) {
    const Rgb groove = PixelAt(*image_, layout, 90, phi);
    EXPECT_TRUE(Bluish(groove)) << "groove at φ " << phi << ": " << int(groove.r) << ","
                                << int(groove.g) << "," << int(groove.b);
  }
  for (double theta : {15.0, 70.0, 110.0, 160.0}) {
    for (double phi : {-160.0, -80.0, 50.0, 160.0}) {
      const Rgb surface = PixelAt(*image_, layout, theta, phi);
      EXPECT_TRUE(Yellowish(surface))
          << "surface at θ " << theta << " φ " << phi << ": " << int(surface.r) << ","
          << int(surface.g) << "," << int(surface.b);
    }
  }
}

TEST_F(PreviewTest, ScanHoleIsGrey) {
  const PreviewLayout layout = ComputePreviewLayout(SmallOptions());
  const Rgb hole = PixelAt(*image_, layout, 130, 100);
  EXPECT_LT(std::abs(hole.r - hole.b), 10);
  EXPECT_LT(std::abs(hole.g - hole.b), 10);
  EXPECT_GT(hole.r, 70);
  EXPECT_LT(hole.r, 120);
}

TEST_F(PreviewTest, CurvesCarryTheirColours) {
  const PreviewLayout layout = ComputePreviewLayout(SmallOptions());
  // ring-1 along φ = 0 (going down from the +X pole) and φ = 180° (coming back up), away from its
  // arrowheads (every 60 mm from 30 mm: at θ = 15.6°, 46.9°, 78.1°, ...).
  EXPECT_EQ(PixelAt(*image_, layout, 62.5, 0), PreviewCurveColor(0));
  EXPECT_EQ(PixelAt(*image_, layout, 120, 0), PreviewCurveColor(0));
  // The arc's middle.
  EXPECT_EQ(PixelAt(*image_, layout, 45, -75), PreviewCurveColor(1));
  // The seam arc on both sides of φ = ±180°, and nowhere across the middle of the map.
  EXPECT_EQ(PixelAt(*image_, layout, 135, 165), PreviewCurveColor(2));
  EXPECT_EQ(PixelAt(*image_, layout, 135, -165), PreviewCurveColor(2));
  for (double phi = -140; phi <= 140; phi += 5) {
    if (std::abs(phi) < 5) continue;  // ring-1
    EXPECT_NE(PixelAt(*image_, layout, 135, phi), PreviewCurveColor(2)) << phi;
  }
  // ring-1 passes over the poles: it must not be drawn along the top or bottom edge.
  for (double phi : {-120.0, -60.0, 60.0, 120.0}) {
    EXPECT_NE(PixelAt(*image_, layout, 0.5, phi), PreviewCurveColor(0)) << phi;
    EXPECT_NE(PixelAt(*image_, layout, 179.5, phi), PreviewCurveColor(0)) << phi;
  }
  // Some of each colour is on the map (curves, arrowheads, legend samples).
  for (std::size_t c = 0; c < 3; ++c) {
    int count = 0;
    for (int y = 0; y < image_->height; ++y) {
      for (int x = 0; x < image_->width; ++x)
        count += GetPixel(*image_, x, y) == PreviewCurveColor(c);
    }
    EXPECT_GT(count, 200) << c;
  }
}

TEST_F(PreviewTest, TransitionIsDrawnWhite) {
  const PreviewLayout layout = ComputePreviewLayout(SmallOptions());
  // Along the transition's projected path some pixels are white (dashes) and some are not.
  int white = 0, other = 0;
  const Eigen::Vector3d a = input_->transitions[0].points[0], b = input_->transitions[0].points[1];
  for (int k = 20; k <= 80; ++k) {
    const Eigen::Vector2d p = layout.ImagePixel(a + (b - a) * (k / 100.0));
    const Rgb c = GetPixel(*image_, static_cast<int>(std::lround(p.x())),
                           static_cast<int>(std::lround(p.y())));
    (c == Rgb{255, 255, 255} ? white : other)++;
  }
  EXPECT_GT(white, 10);
  EXPECT_GT(other, 5);
}

TEST_F(PreviewTest, WrittenPngReadsBackIdentical) {
  const std::string path =
      (std::filesystem::path(::testing::TempDir()) / "planning_preview_test.png").string();
  ASSERT_TRUE(WritePlanPreview(path, *input_, SmallOptions()).ok());
  absl::StatusOr<Image> back = ReadPng(path);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->width, image_->width);
  EXPECT_EQ(back->height, image_->height);
  EXPECT_TRUE(back->rgb == image_->rgb);
  std::filesystem::remove(path);
}

TEST_F(PreviewTest, RenderingIsDeterministic) {
  absl::StatusOr<Image> again = RenderPlanPreview(*input_, SmallOptions());
  ASSERT_TRUE(again.ok());
  EXPECT_TRUE(again->rgb == image_->rgb);
}

TEST_F(PreviewTest, LayersAndNodesChangeThePicture) {
  PreviewInput in = *input_;
  PreviewOptions options = SmallOptions();
  options.draw_layers = true;
  absl::StatusOr<Image> layered = RenderPlanPreview(in, options);
  ASSERT_TRUE(layered.ok());
  const PreviewLayout layout = ComputePreviewLayout(options);
  // A layer boundary through yellow surface is darker.
  const Eigen::Vector2d p = layout.ImagePixel(At(10 * 3.6 + 0.01, -160));
  const int x = static_cast<int>(std::lround(p.x())), y = static_cast<int>(std::lround(p.y()));
  EXPECT_LT(GetPixel(*layered, x, y).g + 20, GetPixel(*image_, x, y).g);
  EXPECT_FALSE(layered->rgb == image_->rgb);

  LayerNode node;
  node.layer = 10;
  node.point = At(100, -40);
  node.centroid = node.point * 0.99;
  in.nodes.push_back(node);
  node.crossing = true;
  node.point = At(100, -30);
  in.nodes.push_back(node);
  absl::StatusOr<Image> with_nodes = RenderPlanPreview(in, SmallOptions());
  ASSERT_TRUE(with_nodes.ok());
  const Eigen::Vector2d q = layout.ImagePixel(At(100, -40));
  EXPECT_EQ(GetPixel(*with_nodes, static_cast<int>(std::lround(q.x())),
                     static_cast<int>(std::lround(q.y()))),
            (Rgb{255, 255, 255}));
}

// Pixels of exactly `color` inside the map, and how many of them lie within `radius_px` of the
// projection of one of `near` (points in frame B).
struct ColourCount {
  int total = 0, near = 0;
};
ColourCount CountOnMap(const Image& image, const PreviewLayout& layout, Rgb color,
                       const std::vector<Eigen::Vector3d>& near, double radius_px) {
  std::vector<Eigen::Vector2d> anchors;
  for (const Eigen::Vector3d& p : near) anchors.push_back(layout.ImagePixel(p));
  ColourCount c;
  for (int y = layout.map_y; y < layout.map_y + layout.map_height; ++y) {
    for (int x = layout.map_x; x < layout.map_x + layout.map_width; ++x) {
      if (!(GetPixel(image, x, y) == color)) continue;
      ++c.total;
      for (const Eigen::Vector2d& a : anchors) {
        if ((a - Eigen::Vector2d(x, y)).norm() <= radius_px) {
          ++c.near;
          break;
        }
      }
    }
  }
  return c;
}

TEST_F(PreviewTest, UncoveredStretchesAreRedThereAndNowhereElse) {
  const PreviewLayout layout = ComputePreviewLayout(SmallOptions());
  // Without a self-check finding, no pixel of the whole preview is the uncovered red.
  int red = 0;
  for (int y = 0; y < image_->height; ++y) {
    for (int x = 0; x < image_->width; ++x)
      red += GetPixel(*image_, x, y) == kPreviewUncoveredColor;
  }
  EXPECT_EQ(red, 0);

  PreviewInput in = *input_;
  UncoveredStretch groove;  // 28 mm along the cone θ = 60°, φ 80° → 100°, away from every curve
  groove.start = At(60, 80);
  groove.centre = At(60, 90);
  groove.end = At(60, 100);
  groove.length_mm = 28;
  groove.kind = "groove";
  in.uncovered.push_back(groove);
  UncoveredStretch gap;  // a groove end that faces nothing: a ring
  gap.start = gap.end = gap.centre = At(110, -100);
  gap.kind = "gap";
  in.uncovered.push_back(gap);
  absl::StatusOr<Image> image = RenderPlanPreview(in, SmallOptions());
  ASSERT_TRUE(image.ok()) << image.status();

  EXPECT_EQ(PixelAt(*image, layout, 60, 85), kPreviewUncoveredColor);
  EXPECT_EQ(PixelAt(*image, layout, 60, 95), kPreviewUncoveredColor);
  // Every red pixel of the map is on the stretch (points every 1° along it) or on the ring.
  std::vector<Eigen::Vector3d> along;
  for (double phi = 80; phi <= 100; phi += 1) along.push_back(At(60, phi));
  along.push_back(gap.start);
  const ColourCount c = CountOnMap(*image, layout, kPreviewUncoveredColor, along, 16);
  EXPECT_GT(c.total, 100);
  EXPECT_EQ(c.near, c.total);
  // The gap's ring: red around the end, not at its middle.
  const ColourCount ring = CountOnMap(*image, layout, kPreviewUncoveredColor, {gap.start}, 16);
  EXPECT_GT(ring.near, 40);
  EXPECT_NE(PixelAt(*image, layout, 110, -100), kPreviewUncoveredColor);
  // The legend says it in red ("uncovered: 2 stretches, 28 mm").
  int legend_red = 0;
  for (int y = 0; y < image->height; ++y) {
    for (int x = layout.map_x + layout.map_width + 1; x < image->width; ++x) {
      legend_red += GetPixel(*image, x, y) == kPreviewUncoveredColor;
    }
  }
  EXPECT_GT(legend_red, 50);
}

TEST_F(PreviewTest, JunctionsAreSmallWhiteCircles) {
  const PreviewLayout layout = ComputePreviewLayout(SmallOptions());
  PreviewInput in = *input_;
  Junction j;
  j.position = At(100, 60);  // on the yellow surface, away from curves and transitions
  j.grooves = 2;
  j.resolution = "crossing: 2 grooves continued straight through";
  in.junctions.push_back(j);
  absl::StatusOr<Image> image = RenderPlanPreview(in, SmallOptions());
  ASSERT_TRUE(image.ok()) << image.status();
  const Rgb white{255, 255, 255};
  const ColourCount before = CountOnMap(*image_, layout, white, {j.position}, 12);
  const ColourCount after = CountOnMap(*image, layout, white, {j.position}, 12);
  EXPECT_EQ(before.near, 0);
  EXPECT_GT(after.near, 15);
  EXPECT_EQ(after.total - after.near, before.total);   // nothing else changed colour to white
  EXPECT_NE(PixelAt(*image, layout, 100, 60), white);  // a circle, not a disc
}

TEST(PreviewEdgeTest, EmptyCloudAndManyCurvesRender) {
  PreviewInput in;
  in.radius_mm = kRadius;
  for (int c = 0; c < 30; ++c) {
    in.curves.push_back(MakeCurve(absl::StrCat("curve-with-a-long-name-", c), c % 2 == 0, 100,
                                  [c](double t) { return At(10 + 5 * c, -180 + 360 * t); }));
  }
  PreviewOptions options = SmallOptions();
  absl::StatusOr<Image> image = RenderPlanPreview(in, options);
  ASSERT_TRUE(image.ok()) << image.status();
  const PreviewLayout layout = ComputePreviewLayout(options);
  const Rgb hole = PixelAt(*image, layout, 102.5, 123);  // no cloud: all "no data"
  EXPECT_LT(std::abs(hole.r - hole.b), 10);
  // A curve with one point or none, and a curve through the exact pole: no crash.
  in.curves.clear();
  InkCurve one;
  one.name = "dot";
  one.points = {At(50, 50)};
  in.curves.push_back(one);
  in.curves.push_back(InkCurve{});
  in.curves.push_back(MakeCurve("pole", false, 50, [](double t) { return At(-20 + 40 * t, 30); }));
  EXPECT_TRUE(RenderPlanPreview(in, options).ok());
}

TEST(PreviewEdgeTest, CurveNearThePoleIsNotDrawnAlongTheEdge) {
  // A great circle tilted 1° off the X axis: it passes 1.9 mm from each pole, where its azimuth
  // sweeps through 180° in a few millimetres. It must read as one vertical line over the pole, not
  // as a line along the map's top and bottom edges.
  PreviewInput in;
  in.radius_mm = kRadius;
  const double tilt = 1.0 * kDeg;
  in.curves.push_back(MakeCurve("tilted", true, 720, [tilt](double t) {
    const double a = 2 * M_PI * t + 0.3;
    return Eigen::Vector3d(kRadius * std::cos(a), kRadius * std::sin(a) * std::cos(tilt),
                           kRadius * std::sin(a) * std::sin(tilt));
  }));
  const PreviewOptions options = SmallOptions();
  absl::StatusOr<Image> image = RenderPlanPreview(in, options);
  ASSERT_TRUE(image.ok()) << image.status();
  const PreviewLayout layout = ComputePreviewLayout(options);
  const Rgb color = PreviewCurveColor(0);
  EXPECT_EQ(PixelAt(*image, layout, 75, 1), color);      // the descending half, φ = 1°
  EXPECT_EQ(PixelAt(*image, layout, 120, -179), color);  // the ascending half, φ = −179°
  for (double phi = -170; phi <= 170; phi += 10) {
    if (std::abs(phi) < 15) continue;  // the curve itself and its start marker
    EXPECT_NE(PixelAt(*image, layout, 1.0, phi), color) << phi;
    EXPECT_NE(PixelAt(*image, layout, 179.0, phi), color) << phi;
  }
}

TEST(PreviewEdgeTest, Errors) {
  PreviewInput in;
  in.cloud_B = {Eigen::Vector3f(kRadius, 0, 0)};
  in.radius_mm = 0;
  EXPECT_EQ(RenderPlanPreview(in, {}).status().code(), absl::StatusCode::kInvalidArgument);
  in.radius_mm = -3;
  EXPECT_EQ(RenderPlanPreview(in, {}).status().code(), absl::StatusCode::kInvalidArgument);
  in.radius_mm = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(RenderPlanPreview(in, {}).status().code(), absl::StatusCode::kInvalidArgument);
  in.radius_mm = kRadius;

  const std::string missing =
      (std::filesystem::path(::testing::TempDir()) / "planning_preview_no_such_dir" / "plan.png")
          .string();
  EXPECT_FALSE(WritePlanPreview(missing, in, SmallOptions()).ok());
  EXPECT_FALSE(std::filesystem::exists(missing));
  EXPECT_EQ(WritePlanPreview("", in, SmallOptions()).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(WritePlanPreview(missing, PreviewInput{}, SmallOptions()).code(),
            absl::StatusCode::kInvalidArgument);  // zero radius is reported first

  PreviewOptions bad = SmallOptions();
  bad.width = 10;
  EXPECT_EQ(RenderPlanPreview(in, bad).status().code(), absl::StatusCode::kInvalidArgument);
  bad = SmallOptions();
  bad.depth_range_mm = 0;
  EXPECT_EQ(RenderPlanPreview(in, bad).status().code(), absl::StatusCode::kInvalidArgument);
  bad = SmallOptions();
  bad.layer_step_deg = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(RenderPlanPreview(in, bad).status().code(), absl::StatusCode::kInvalidArgument);

  in.cloud_B.push_back(Eigen::Vector3f(std::numeric_limits<float>::infinity(), 0, 0));
  const absl::Status inf = RenderPlanPreview(in, SmallOptions()).status();
  EXPECT_EQ(inf.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(inf.message().find("cloud_B[1]"), std::string::npos) << inf;
  in.cloud_B.pop_back();
  InkCurve curve;
  curve.name = "broken";
  curve.points = {At(10, 10), Eigen::Vector3d(0, std::nan(""), 0)};
  in.curves.push_back(curve);
  const absl::Status nan = RenderPlanPreview(in, SmallOptions()).status();
  EXPECT_EQ(nan.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(nan.message().find("broken"), std::string::npos) << nan;
  in.curves.clear();
  UncoveredStretch u;
  u.centre = Eigen::Vector3d(std::nan(""), 0, 0);
  in.uncovered.push_back(u);
  const absl::Status bad_stretch = RenderPlanPreview(in, SmallOptions()).status();
  EXPECT_EQ(bad_stretch.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(bad_stretch.message().find("uncovered[0].centre"), std::string::npos) << bad_stretch;
  in.uncovered.clear();
  Junction j;
  j.position = Eigen::Vector3d(0, std::numeric_limits<double>::infinity(), 0);
  in.junctions.push_back(j);
  const absl::Status bad_junction = RenderPlanPreview(in, SmallOptions()).status();
  EXPECT_EQ(bad_junction.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(bad_junction.message().find("junctions[0]"), std::string::npos) << bad_junction;
}

}  // namespace
}  // namespace inkcell::planning
