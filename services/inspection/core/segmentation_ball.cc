// FindBall: the ball's silhouette against the dark background and the inspected disc inside it
// (segmentation.h).
#include <algorithm>
#include <cmath>
#include <numbers>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "opencv2/core.hpp"
#include "opencv2/imgproc.hpp"
#include "services/inspection/core/segmentation.h"
#include "services/inspection/core/segmentation_internal.h"

namespace inkcell::inspection {

using segmentation_internal::Median;
using segmentation_internal::View;

absl::Status BallOptions::Validate() const {
  if (!(roi_fraction > 0.1 && roi_fraction <= 1.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("roi_fraction ", roi_fraction, " not in (0.1, 1]"));
  }
  if (!(min_area_fraction > 0 && min_area_fraction < 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("min_area_fraction ", min_area_fraction, " not in (0, 1)"));
  }
  return absl::OkStatus();
}

absl::StatusOr<BallRegion> FindBall(const GreyImage& image, const BallOptions& o) {
  if (absl::Status s = o.Validate(); !s.ok()) return s;
  if (image.width < 8 || image.height < 8) {
    return absl::InvalidArgumentError("image too small to find the ball in");
  }
  cv::Mat g8, bin;
  View(image).convertTo(g8, CV_8U, 255.0);
  // Otsu splits background from panels; grooves can fall below it and cut the ball into
  // panels, so the silhouette threshold sits lower: 20 % of the way from the background (the
  // median of the image border) to the panels (the median of Otsu's bright class).
  const double otsu = cv::threshold(g8, bin, 0, 255, cv::THRESH_BINARY | cv::THRESH_OTSU);
  std::vector<float> border, bright;
  for (int x = 0; x < image.width; ++x) {
    border.push_back(image.at(x, 0));
    border.push_back(image.at(x, image.height - 1));
  }
  for (int y = 0; y < image.height; ++y) {
    border.push_back(image.at(0, y));
    border.push_back(image.at(image.width - 1, y));
  }
  for (std::size_t i = 0; i < image.data.size(); i += 5) {
    if (image.data[i] * 255.0 > otsu) bright.push_back(image.data[i]);
  }
  const double bg = Median(border), fg = Median(bright);
  if (!(fg > bg + 0.02)) {
    return absl::FailedPreconditionError(absl::StrFormat(
        "no ball found: no region brighter than the background (%.3f vs %.3f)", fg, bg));
  }
  cv::threshold(g8, bin, 255.0 * (bg + 0.2 * (fg - bg)), 255, cv::THRESH_BINARY);
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(bin, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE);
  int best = -1;
  double best_area = 0;
  for (int i = 0; i < static_cast<int>(contours.size()); ++i) {
    const double a = cv::contourArea(contours[i]);
    if (a > best_area) {
      best_area = a;
      best = i;
    }
  }
  const double image_area = static_cast<double>(image.width) * image.height;
  if (best < 0 || best_area < o.min_area_fraction * image_area) {
    return absl::FailedPreconditionError(absl::StrFormat(
        "no ball found: the largest bright region covers %.2f %% of the image (need %.2f %%)",
        100 * best_area / image_area, 100 * o.min_area_fraction));
  }
  // The ball is convex: the hull of its pieces (panels a dark groove may still separate) closes
  // the notches grooves cut into the silhouette.
  std::vector<cv::Point> all;
  for (const auto& c : contours) {
    if (cv::contourArea(c) >= 0.02 * best_area) all.insert(all.end(), c.begin(), c.end());
  }
  std::vector<cv::Point> hull;
  cv::convexHull(all, hull);
  BallRegion r;
  r.ball = MakeMask(image.width, image.height);
  cv::Mat bm = View(r.ball);
  cv::fillConvexPoly(bm, hull, cv::Scalar(1), cv::LINE_8);
  // The silhouette lies in the hull's bounding rectangle (grown by a pixel for the rasterisation):
  // its box and moments from there.
  const cv::Rect hull_box = [&] {
    const cv::Rect b = cv::boundingRect(hull);
    return cv::Rect(b.x - 1, b.y - 1, b.width + 2, b.height + 2) &
           cv::Rect(0, 0, image.width, image.height);
  }();
  cv::Rect box = cv::boundingRect(bm(hull_box));
  box.x += hull_box.x;
  box.y += hull_box.y;
  if (box.empty()) return absl::FailedPreconditionError("no ball found (empty silhouette)");
  const cv::Moments mo = cv::moments(bm(box), true);
  if (mo.m00 <= 0) return absl::FailedPreconditionError("no ball found (empty silhouette)");
  r.centre_x_px = box.x + mo.m10 / mo.m00;
  r.centre_y_px = box.y + mo.m01 / mo.m00;
  r.radius_px = std::sqrt(mo.m00 / std::numbers::pi);
  r.roi_radius_px = o.roi_fraction * r.radius_px;
  r.roi = MakeMask(image.width, image.height);
  r.box_x0 = box.x;
  r.box_y0 = box.y;
  r.box_width = box.width;
  r.box_height = box.height;
  // The disc: pixel centres within roi_radius_px of the centroid (as the renderer's truth).
  const double rr = r.roi_radius_px * r.roi_radius_px;
  for (int y = box.y; y < box.y + box.height; ++y) {
    const double dy = y - r.centre_y_px;
    if (dy * dy > rr) continue;
    const double half = std::sqrt(rr - dy * dy);
    const int x0 = std::max(box.x, static_cast<int>(std::ceil(r.centre_x_px - half)));
    const int x1 =
        std::min(box.x + box.width - 1, static_cast<int>(std::floor(r.centre_x_px + half)));
    const std::size_t row = static_cast<std::size_t>(y) * image.width;
    for (int x = x0; x <= x1; ++x) r.roi.data[row + x] = r.ball.data[row + x];
  }
  return r;
}

}  // namespace inkcell::inspection
