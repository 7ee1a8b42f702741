// groove_model.h against the renderer's truth: the projected band is the renderer's groove mask,
// and a pose off by a degree and a few mm is recovered from the grooves in the image.
#include "services/inspection/core/groove_model.h"

#include <cstdio>
#include <limits>
#include <numbers>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/file_util.h"
#include "common/test_util.h"
#include "gtest/gtest.h"
#include "services/inspection/core/inspection.h"
#include "sim/render/renderer.h"

namespace inkcell::inspection {
namespace {

struct Scene {
  render::BallModel ball = render::BallFromPattern(sim::GroovePattern::kPaper);
  render::Camera camera;
  Mask groove;  // the renderer's truth (pixel centres)
};

Scene Render(int width, int height) {
  Scene s;
  render::PairOptions o;
  o.camera.width = width;
  o.camera.height = height;
  absl::StatusOr<render::RenderedView> v = render::RenderBefore(s.ball, o);
  EXPECT_TRUE(v.ok()) << v.status();
  s.camera = render::MakeCamera(o.camera, s.ball.radius_mm);
  if (v.ok()) s.groove = v->groove;
  return s;
}

const Scene& Small() {
  static const Scene s = Render(480, 360);
  return s;
}

GreyImage AsFraction(const Mask& m) {
  GreyImage g{m.width, m.height, std::vector<float>(m.data.size())};
  for (std::size_t i = 0; i < m.data.size(); ++i) g.data[i] = m.data[i] ? 1.0f : 0.0f;
  return g;
}

Mask All(int w, int h) {
  Mask m = MakeMask(w, h);
  std::fill(m.data.begin(), m.data.end(), 1);
  return m;
}

// Pixels where the fraction's half contour and a mask disagree, and both areas.
struct Agreement {
  double fraction_area = 0, mask_area = 0, disagree = 0;
};
Agreement Compare(const GreyImage& f, const Mask& m) {
  Agreement a;
  for (std::size_t i = 0; i < m.data.size(); ++i) {
    a.fraction_area += f.data[i];
    a.mask_area += m.data[i];
    a.disagree += (f.data[i] > 0.5f) != (m.data[i] != 0);
  }
  return a;
}

CameraModel Perturbed(const CameraModel& c, const Eigen::Vector3d& rot_deg,
                      const Eigen::Vector3d& shift_mm) {
  CameraModel p = c;
  const Eigen::Vector3d w = rot_deg * std::numbers::pi / 180;
  p.T_C_B.linear() =
      Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix() * c.T_C_B.linear();
  p.T_C_B.translation() += shift_mm;
  return p;
}

double AngleDeg(const CameraModel& a, const CameraModel& b) {
  return Eigen::AngleAxisd(a.T_C_B.linear() * b.T_C_B.linear().transpose()).angle() * 180 /
         std::numbers::pi;
}

TEST(PhysicalGrooveFraction, IsTheRenderersGrooveMask) {
  for (const auto& [w, h] : {std::pair{480, 360}, std::pair{1296, 972}}) {
    SCOPED_TRACE(absl::StrCat(w, " x ", h));
    const Scene s = w == 480 ? Small() : Render(w, h);
    const GreyImage f = PhysicalGrooveFraction(render::GrooveModelOf(s.ball),
                                               render::CameraModelOf(s.camera), {0, 0, w, h});
    const Agreement a = Compare(f, s.groove);
    std::printf("%d x %d: band %.1f px, truth %.0f px, half contours differ on %.0f px\n", w, h,
                a.fraction_area, a.mask_area, a.disagree);
    EXPECT_NEAR(a.fraction_area / a.mask_area, 1.0, 0.005);
    // The truth tests pixel centres: pixels whose centre is within a hair of the edge differ
    // (1.2 % of the groove's pixels at 480 × 360, 0.6 % at 1296 × 972).
    EXPECT_LT(a.disagree / a.mask_area, 0.015);
  }
}

TEST(FitGroovePose, RecoversAPoseOffByADegreeAndMillimetres) {
  const Scene& s = Small();
  const GrooveModel model = render::GrooveModelOf(s.ball);
  const CameraModel truth = render::CameraModelOf(s.camera);
  const PixelBox box{0, 0, s.groove.width, s.groove.height};
  // The observed grooves: the truth, and the truth narrowed by a pixel on each side (a soft
  // shoulder's mask: its centre stays).
  Mask narrow = s.groove;
  for (int y = 1; y + 1 < narrow.height; ++y)
    for (int x = 1; x + 1 < narrow.width; ++x) {
      bool edge = false;
      for (int d = 0; d < 4; ++d)
        edge |= !s.groove.at(x + (d == 0) - (d == 1), y + (d == 2) - (d == 3));
      narrow.Set(x, y, s.groove.at(x, y) && !edge);
    }
  for (const Mask* observed : {&s.groove, static_cast<const Mask*>(&narrow)}) {
    for (const auto& [rot, shift] :
         {std::pair{Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0, 0, 0)},
          std::pair{Eigen::Vector3d(1.0, -0.8, 0.6), Eigen::Vector3d(1.5, -1.0, 3.0)},
          std::pair{Eigen::Vector3d(-0.5, 0.3, -1.5), Eigen::Vector3d(-2.0, 0.5, -4.0)}}) {
      const CameraModel prior = Perturbed(truth, rot, shift);
      absl::StatusOr<GroovePose> pose =
          FitGroovePose(AsFraction(*observed), box, All(box.width, box.height), model, prior, {});
      ASSERT_TRUE(pose.ok()) << pose.status();
      const double rot_err = AngleDeg(pose->camera, truth);
      const double shift_err =
          (pose->camera.T_C_B.translation() - truth.T_C_B.translation()).norm();
      const GreyImage fitted = PhysicalGrooveFraction(model, pose->camera, box);
      const Agreement a = Compare(fitted, s.groove);
      // What matters for coverage: how much of the band moved, on the inspected disc.
      const GreyImage exact = PhysicalGrooveFraction(model, truth, box);
      double moved = 0, area = 0;
      const double cx = 0.5 * (box.width - 1), cy = 0.5 * (box.height - 1),
                   rr = 0.92 * 0.75 * 0.5 * box.height;
      for (int y = 0; y < box.height; ++y)
        for (int x = 0; x < box.width; ++x) {
          if ((x - cx) * (x - cx) + (y - cy) * (y - cy) > rr * rr) continue;
          const std::size_t i = static_cast<std::size_t>(y) * box.width + x;
          moved += std::abs(fitted.data[i] - exact.data[i]);
          area += exact.data[i];
        }
      const Eigen::Vector3d dt = pose->camera.T_C_B.translation() - truth.T_C_B.translation();
      std::printf(
          "  moved band %.2f %% of the inspected groove; centre off (%.3f, %.3f, %.3f) mm\n",
          100 * moved / area, dt.x(), dt.y(), dt.z());
      std::printf(
          "%s: prior %.2f deg %.2f mm off -> %.3f deg %.3f mm; rms %.2f px over %d "
          "samples (%d steps); band %.0f px vs %.0f, differ %.0f\n",
          observed == &narrow ? "narrowed" : "truth", AngleDeg(prior, truth), shift.norm(), rot_err,
          shift_err, pose->rms_px, pose->samples, pose->iterations, a.fraction_area, a.mask_area,
          a.disagree);
      // The same pose from every prior; within 0.05° and 0.35 mm of the truth (mostly along the
      // view, where a millimetre scales the image by 0.1 %): the band moves by 1.2-1.3 % of its
      // area (Σ|Δfraction|), its edges by ~0.04 px.
      EXPECT_LT(rot_err, 0.1);
      EXPECT_LT(shift_err, 1.0);
      EXPECT_LT(moved / area, 0.02);
      EXPECT_NEAR(pose->rotation_deg, AngleDeg(prior, truth), 0.1);
    }
  }
}

// A calibration off by up to 4° about any axis still lands on the same pose (the profiles reach
// 1.25 widths either side and the steps bring the rest in).
TEST(FitGroovePose, CapturesAPoseUpToFourDegreesOff) {
  const Scene& s = Small();
  const GrooveModel model = render::GrooveModelOf(s.ball);
  const CameraModel truth = render::CameraModelOf(s.camera);
  const PixelBox box{0, 0, s.groove.width, s.groove.height};
  for (double deg : {2.0, 4.0}) {
    for (const Eigen::Vector3d& axis :
         {Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0, 1, 0), Eigen::Vector3d(0, 0, 1),
          Eigen::Vector3d(0.6, -0.5, 0.62)}) {
      SCOPED_TRACE(testing::Message() << deg << " deg about " << axis.transpose());
      const CameraModel prior = Perturbed(truth, deg * axis.normalized(), {0, 0, 0});
      absl::StatusOr<GroovePose> pose =
          FitGroovePose(AsFraction(s.groove), box, All(box.width, box.height), model, prior, {});
      ASSERT_TRUE(pose.ok()) << pose.status();
      EXPECT_LT(AngleDeg(pose->camera, truth), 0.1);
    }
  }
}

// Junctions kept (junction_widths 0): more samples, and still the pose; a crossing's profile is
// no single band, so those samples leave themselves out.
TEST(FitGroovePose, KeepsJunctionSamplesWhenAskedTo) {
  const Scene& s = Small();
  const GrooveModel model = render::GrooveModelOf(s.ball);
  const CameraModel truth = render::CameraModelOf(s.camera);
  const PixelBox box{0, 0, s.groove.width, s.groove.height};
  GroovePoseOptions o;
  o.junction_widths = 0;
  const CameraModel prior = Perturbed(truth, {1.0, -0.8, 0.6}, {1.5, -1.0, 3.0});
  absl::StatusOr<GroovePose> all =
      FitGroovePose(AsFraction(s.groove), box, All(box.width, box.height), model, prior, o);
  absl::StatusOr<GroovePose> some =
      FitGroovePose(AsFraction(s.groove), box, All(box.width, box.height), model, prior, {});
  ASSERT_TRUE(all.ok()) << all.status();
  ASSERT_TRUE(some.ok()) << some.status();
  EXPECT_GT(all->samples, some->samples);
  EXPECT_LT(AngleDeg(all->camera, truth), 0.1);
}

TEST(FitGroovePose, RefusesAnotherBallsGroovesAndAWrongPose) {
  const Scene& s = Small();
  const CameraModel truth = render::CameraModelOf(s.camera);
  const PixelBox box{0, 0, s.groove.width, s.groove.height};
  const GreyImage observed = AsFraction(s.groove);
  const Mask all = All(box.width, box.height);
  // The 12-panel ball's grooves on the paper ball's image: its rings are the paper ball's, its
  // four loops are nowhere.
  const GrooveModel other =
      render::GrooveModelOf(render::BallFromPattern(sim::GroovePattern::kTwelvePanel));
  absl::StatusOr<GroovePose> r = FitGroovePose(observed, box, all, other, truth, {});
  EXPECT_EQ(r.status().code(), absl::StatusCode::kFailedPrecondition) << r.status();
  EXPECT_NE(r.status().message().find("are grooves in the image"), std::string::npos) << r.status();
  // A pose 15° off.
  const GrooveModel model = render::GrooveModelOf(s.ball);
  r = FitGroovePose(observed, box, all, model, Perturbed(truth, {15, 0, 0}, {0, 0, 0}), {});
  EXPECT_EQ(r.status().code(), absl::StatusCode::kFailedPrecondition) << r.status();
  EXPECT_NE(r.status().message().find("seen as bands at"), std::string::npos) << r.status();
  // Nothing inspected: no samples.
  r = FitGroovePose(observed, box, MakeMask(box.width, box.height), model, truth, {});
  EXPECT_EQ(r.status().code(), absl::StatusCode::kFailedPrecondition) << r.status();
  EXPECT_NE(r.status().message().find("seen as bands at 0 places"), std::string::npos)
      << r.status();
}

TEST(GrooveModelFiles, RoundTripAndSayWhatIsWrong) {
  const GrooveModel model = render::GrooveModelOf(Small().ball, 5.0);
  const CameraModel camera = render::CameraModelOf(Small().camera);
  const std::string m = test::TempPath("groove_model", "m.json"),
                    c = test::TempPath("groove_model", "c.json");
  ASSERT_TRUE(WriteFileAtomic(m, GrooveModelJson(model)).ok());
  ASSERT_TRUE(WriteFileAtomic(c, CameraModelJson(camera)).ok());
  absl::StatusOr<GrooveModel> m2 = ReadGrooveModel(m);
  ASSERT_TRUE(m2.ok()) << m2.status();
  ASSERT_EQ(m2->centrelines_B.size(), model.centrelines_B.size());
  EXPECT_LT((m2->centrelines_B[1][3] - model.centrelines_B[1][3]).norm(), 1e-9);
  absl::StatusOr<CameraModel> c2 = ReadCameraModel(c);
  ASSERT_TRUE(c2.ok()) << c2.status();
  EXPECT_LT((c2->T_C_B.matrix() - camera.T_C_B.matrix()).norm(), 1e-9);

  const struct {
    const char* text;
    const char* says;
  } bad_models[] = {
      {"", "not a JSON object"},
      {"{\"radius_mm\": 110, \"groove_width_mm\": 6, \"centrelines_B\": [], \"closed\": []}",
       "0 centrelines"},
      {"{\"radius_mm\": 110, \"groove_width_mm\": 6, \"centrelines_B\": [[[0, 0, 110], [0, 110, "
       "0]]], \"closed\": [1]}",
       "closed: not true or false"},
      {"{\"radius_mm\": 110, \"groove_width_mm\": 6, \"centrelines_B\": [[[0, 0, 110], [0, 0, "
       "3]]], \"closed\": [false]}",
       "not within 10 % of the sphere"},
      {"{\"radius_mm\": \"big\"}", "'radius_mm' must be a finite number"},
  };
  for (const auto& b : bad_models) {
    ASSERT_TRUE(WriteFileAtomic(m, b.text).ok());
    absl::StatusOr<GrooveModel> r = ReadGrooveModel(m);
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << b.text;
    EXPECT_NE(r.status().message().find(b.says), std::string::npos) << r.status();
  }
  ASSERT_TRUE(WriteFileAtomic(c,
                              "{\"fx\": 800, \"fy\": 800, \"cx\": 1, \"cy\": 1, \"T_C_B\": "
                              "[[1,0,0,0],[0,1,0,0],[0,0,1,-500],[0,0,0,1]]}")
                  .ok());
  absl::StatusOr<CameraModel> behind = ReadCameraModel(c);
  EXPECT_EQ(behind.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(behind.status().message().find("not in front of the camera"), std::string::npos)
      << behind.status();
  EXPECT_EQ(ReadCameraModel(test::TempPath("groove_model", "none.json")).status().code(),
            absl::StatusCode::kNotFound);
}

// The station camera's file: round trip, the camera model of a ball at T_W_B, and the errors.
TEST(CameraCalibration, GivesTheCameraModelOfABallInTheCell) {
  CameraCalibration c{
      .width = 1296, .height = 972, .fx = 2073.6, .fy = 2073.6, .cx = 647.5, .cy = 485.5};
  c.T_W_C = Eigen::Translation3d(900, 340, 400) *
            Eigen::AngleAxisd(2.2, Eigen::Vector3d(0.3, -0.8, 0.5).normalized());
  absl::StatusOr<CameraCalibration> back = ParseCameraCalibration(CameraCalibrationJson(c));
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->width, 1296);
  EXPECT_EQ(back->height, 972);
  EXPECT_DOUBLE_EQ(back->fx, c.fx);
  EXPECT_LT((back->T_W_C.matrix() - c.T_W_C.matrix()).norm(), 1e-12);
  // A ball 600 mm along the optical axis: T_C_B = T_W_C⁻¹ · T_W_B.
  const Eigen::Isometry3d T_W_B = c.T_W_C * Eigen::Translation3d(10, -5, 600) *
                                  Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitX());
  absl::StatusOr<CameraModel> m = c.ModelFor(T_W_B);
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_LT((m->T_C_B.translation() - Eigen::Vector3d(10, -5, 600)).norm(), 1e-9);
  EXPECT_DOUBLE_EQ(m->cy, 485.5);
  absl::StatusOr<CameraModel> behind = c.ModelFor(c.T_W_C * Eigen::Translation3d(0, 0, -600));
  EXPECT_EQ(behind.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(behind.status().message().find("not in front"), std::string::npos);

  const std::string good = CameraCalibrationJson(c);
  const std::size_t fx_at = good.find("\"fx\"");
  struct Bad {
    std::string name, text, needle;
  };
  const std::vector<Bad> bad = {
      {"unknown key", good.substr(0, good.rfind('}')) + ", \"fov\": 30}", "unknown key 'fov'"},
      {"no T_W_C",
       "{\"width\": 640, \"height\": 480, \"fx\": 800, \"fy\": 800, \"cx\": 320, \"cy\": 240}",
       "T_W_C"},
      {"tiny image",
       "{\"width\": 8, \"height\": 480, \"fx\": 800, \"fy\": 800, \"cx\": 4, \"cy\": 240, "
       "\"T_W_C\": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}",
       "16..20000"},
      {"negative focal", good.substr(0, fx_at) + "\"fx\": -5" + good.substr(good.find(',', fx_at)),
       "fx"},
      {"not JSON", "width=640", "not a JSON object"}};
  for (const Bad& b : bad) {
    absl::StatusOr<CameraCalibration> r = ParseCameraCalibration(b.text);
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << b.name << ": " << b.text;
    EXPECT_NE(r.status().message().find(b.needle), std::string::npos)
        << b.name << ": " << r.status();
  }
}

// The plan's contact points (on the groove floor) become a model on the sphere, ≤ 1.5 mm apart.
TEST(GrooveModelFromCurves, PutsTheFloorOnTheSphereAndThinsIt) {
  const double R = 110.25, floor = 108.75;
  std::vector<Eigen::Vector3d> ring;
  for (int i = 0; i < 2000; ++i) {  // 0.34 mm apart on the floor
    const double a = 2 * std::numbers::pi * i / 2000;
    ring.emplace_back(0, floor * std::cos(a), floor * std::sin(a));
  }
  absl::StatusOr<GrooveModel> m = GrooveModelFromCurves({ring}, {true}, R, 6.0);
  ASSERT_TRUE(m.ok()) << m.status();
  ASSERT_EQ(m->centrelines_B.size(), 1u);
  const std::vector<Eigen::Vector3d>& line = m->centrelines_B[0];
  EXPECT_LT(line.size(), 600u);  // 2π · 110 mm / 1.5 mm ≈ 462 spans
  EXPECT_GT(line.size(), 400u);
  for (std::size_t i = 0; i < line.size(); ++i) {
    EXPECT_NEAR(line[i].norm(), R, 1e-9);
    if (i > 0) {
      EXPECT_LE((line[i] - line[i - 1]).norm(), 1.5 + 1e-9) << i;
    }
  }
  EXPECT_TRUE(m->closed[0]);
  EXPECT_EQ(GrooveModelFromCurves({ring}, {}, R, 6.0).status().code(),
            absl::StatusCode::kInvalidArgument);
  std::vector<Eigen::Vector3d> bad = ring;
  bad[7].x() = std::numeric_limits<double>::quiet_NaN();
  absl::StatusOr<GrooveModel> nan = GrooveModelFromCurves({bad}, {true}, R, 6.0);
  EXPECT_EQ(nan.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(nan.status().message().find("curve 0 point 7"), std::string::npos) << nan.status();
  EXPECT_EQ(GrooveModelFromCurves({{ring[0]}}, {false}, R, 6.0).status().code(),
            absl::StatusCode::kInvalidArgument);  // one point is no centreline
}

// The surface seen within 60° of its normal: the disc's centre, not its rim; of the ball's disc
// seen from 640 mm about sin²(60°) = 75 %.
TEST(SeenWithin, IsTheSurfaceSeenWithinTheAngle) {
  CameraModel cam{.fx = 800, .fy = 800, .cx = 319.5, .cy = 239.5};
  cam.T_C_B.translation() = Eigen::Vector3d(0, 0, 640);
  const PixelBox box{0, 0, 640, 480};
  const Mask m = SeenWithin(cam, 110.25, 640, 480, box, 60);
  const Mask all = SeenWithin(cam, 110.25, 640, 480, box, 90);
  EXPECT_TRUE(m.at(320, 240));
  int seen = 0, disc = 0;
  for (int y = 0; y < 480; ++y) {
    for (int x = 0; x < 640; ++x) {
      seen += m.at(x, y);
      disc += all.at(x, y);
    }
  }
  ASSERT_GT(disc, 10000);
  EXPECT_NEAR(static_cast<double>(seen) / disc, 0.75, 0.03);
  // The rim of the disc (its radius is about 800 · 110.25 / 630.4 = 140 px) is not.
  EXPECT_TRUE(all.at(320 + 136, 240));
  EXPECT_FALSE(m.at(320 + 136, 240));
  // Only the box is set.
  const Mask part = SeenWithin(cam, 110.25, 640, 480, PixelBox{0, 0, 320, 480}, 60);
  EXPECT_FALSE(part.at(330, 240));
  EXPECT_TRUE(part.at(310, 240));
}

TEST(InspectionOptions, AGrooveModelNeedsACameraAndTheClassicalSegmentation) {
  InspectionOptions o;
  o.groove_model = render::GrooveModelOf(Small().ball);
  absl::Status s = o.Validate();
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("needs a camera model"), std::string::npos) << s;
  o.camera = render::CameraModelOf(Small().camera);
  EXPECT_TRUE(o.Validate().ok()) << o.Validate();
  o.model_path = "segmenter.onnx";
  s = o.Validate();
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("classical segmentation only"), std::string::npos) << s;
  o.model_path.clear();
  o.groove_model->closed.pop_back();
  EXPECT_EQ(o.Validate().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace inkcell::inspection
