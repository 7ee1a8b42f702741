// The camera model's conventions (groove_model.h: T_C_B, fx, fy, cx, cy; pixel centres at
// integers) against OpenCV's pinhole (cv::projectPoints, no distortion) — what a station's
// calibration made with cv::calibrateCamera / cv::solvePnP hands the cell: the projected band of
// the scan's grooves must lie where OpenCV puts the centreline.
#include <cmath>
#include <numbers>
#include <vector>

#include "gtest/gtest.h"
#include "opencv2/calib3d.hpp"
#include "opencv2/core.hpp"
#include "services/inspection/core/groove_model.h"

namespace inkcell::inspection {
namespace {

// OpenCV's image points of `points_B` for `cam` (rvec, tvec from T_C_B).
std::vector<cv::Point2d> OpenCvProject(const CameraModel& cam,
                                       const std::vector<Eigen::Vector3d>& points_B) {
  cv::Mat R(3, 3, CV_64F), rvec, tvec(3, 1, CV_64F);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) R.at<double>(r, c) = cam.T_C_B.linear()(r, c);
    tvec.at<double>(r) = cam.T_C_B.translation()(r);
  }
  cv::Rodrigues(R, rvec);
  const cv::Matx33d K(cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1);
  std::vector<cv::Point3d> in;
  for (const Eigen::Vector3d& p : points_B) in.emplace_back(p.x(), p.y(), p.z());
  std::vector<cv::Point2d> out;
  cv::projectPoints(in, rvec, tvec, K, cv::noArray(), out);
  return out;
}

TEST(CameraModelAgainstOpenCv, TheBandLiesWhereOpenCvProjectsTheCentreline) {
  const double R = 110.25, width = 6.0;
  // A great circle tilted against every camera axis, and an oblique camera 620 mm away with
  // unequal focal lengths and an off-centre principal point.
  const Eigen::Vector3d axis = Eigen::Vector3d(0.3, -0.5, 0.8).normalized();
  const Eigen::Vector3d u = axis.unitOrthogonal(), v = axis.cross(u);
  GrooveModel model;
  model.radius_mm = R;
  model.groove_width_mm = width;
  std::vector<Eigen::Vector3d> ring, left, right;
  for (int i = 0; i < 720; ++i) {
    const double a = 2 * std::numbers::pi * i / 720;
    const Eigen::Vector3d p = R * (std::cos(a) * u + std::sin(a) * v);
    ring.push_back(p);
    // 1 mm beyond the band's edge on either side, on the sphere.
    const Eigen::Vector3d side = axis * (0.5 * width + 1.0);
    left.push_back(R * (p + side).normalized());
    right.push_back(R * (p - side).normalized());
  }
  model.centrelines_B = {ring};
  model.closed = {true};
  const CameraModel cam{
      .fx = 1500,
      .fy = 1530,
      .cx = 331.2,
      .cy = 228.7,
      .T_C_B = Eigen::Translation3d(8, -5, 620) *
               Eigen::AngleAxisd(0.9, Eigen::Vector3d(-0.2, 1.0, 0.4).normalized())};
  const PixelBox box{0, 0, 640, 480};
  const GreyImage band = PhysicalGrooveFraction(model, cam, box);
  const Mask facing = SeenWithin(cam, R, 640, 480, box, 60);

  const std::vector<cv::Point2d> centre = OpenCvProject(cam, ring), l = OpenCvProject(cam, left),
                                 r = OpenCvProject(cam, right);
  int checked = 0;
  for (std::size_t i = 0; i < ring.size(); ++i) {
    const int x = static_cast<int>(std::lround(centre[i].x)),
              y = static_cast<int>(std::lround(centre[i].y));
    // Only where the ring faces the camera within 60° (its back projects onto the front).
    const Eigen::Vector3d q = cam.T_C_B * ring[i], n = cam.T_C_B.linear() * ring[i] / R;
    if (x < 2 || y < 2 || x >= 638 || y >= 478 || -q.normalized().dot(n) < 0.5) continue;
    EXPECT_TRUE(facing.at(x, y)) << "SeenWithin leaves out a point seen within 60°: " << i;
    ++checked;
    // OpenCV's centreline is inside the band, 1 mm past each edge is outside it.
    EXPECT_EQ(band.at(x, y), 1.0f) << "centre " << i << " at (" << x << ", " << y << ")";
    for (const cv::Point2d& q : {l[i], r[i]}) {
      EXPECT_EQ(band.at(static_cast<int>(std::lround(q.x)), static_cast<int>(std::lround(q.y))),
                0.0f)
          << "beyond the edge " << i;
    }
  }
  EXPECT_GT(checked, 150);  // a good part of the ring faces the camera
}

}  // namespace
}  // namespace inkcell::inspection
