// One of the few translation units that include OpenCV (imgproc).
#include "services/inspection/core/segmentation.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <numbers>
#include <numeric>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "opencv2/core.hpp"
#include "opencv2/imgproc.hpp"

namespace inkcell::inspection {
namespace {

cv::Mat View(const GreyImage& g) {
  return cv::Mat(g.height, g.width, CV_32F, const_cast<float*>(g.data.data()));
}
cv::Mat View(Mask& m) { return cv::Mat(m.height, m.width, CV_8U, m.data.data()); }

double Median(std::vector<float>& v) {
  if (v.empty()) return 0;
  auto mid = v.begin() + v.size() / 2;
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

// Otsu threshold of values in [lo, hi] (256 bins).
double OtsuThreshold(const std::vector<float>& v, double lo, double hi) {
  std::vector<double> hist(256, 0.0);
  for (float x : v) {
    const int b = std::clamp(static_cast<int>((x - lo) / (hi - lo) * 256), 0, 255);
    hist[b] += 1;
  }
  double total = 0, sum = 0;
  for (int i = 0; i < 256; ++i) {
    total += hist[i];
    sum += i * hist[i];
  }
  double w0 = 0, s0 = 0, best = -1;
  int best_i = 128;
  for (int i = 0; i < 255; ++i) {
    w0 += hist[i];
    s0 += i * hist[i];
    const double w1 = total - w0;
    if (w0 == 0 || w1 == 0) continue;
    const double m0 = s0 / w0, m1 = (sum - s0) / w1;
    const double between = w0 * w1 * (m0 - m1) * (m0 - m1);
    if (between > best) {
      best = between;
      best_i = i;
    }
  }
  return lo + (best_i + 1) * (hi - lo) / 256.0;
}

}  // namespace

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

absl::Status GrooveOptions::Validate() const {
  if (!(groove_width_px >= 0 && groove_width_px < 10000)) {
    return absl::InvalidArgumentError(
        absl::StrCat("groove_width_px ", groove_width_px, " not in [0, 10000)"));
  }
  if (!(groove_width_mm > 0 && groove_width_mm < 100)) {
    return absl::InvalidArgumentError(
        absl::StrCat("groove_width_mm ", groove_width_mm, " not in (0, 100)"));
  }
  if (!(ball_radius_mm > groove_width_mm && ball_radius_mm < 1000)) {
    return absl::InvalidArgumentError(
        absl::StrCat("ball_radius_mm ", ball_radius_mm, " not in (groove_width_mm, 1000)"));
  }
  if (!(background_kernel_factor >= 1.2 && background_kernel_factor <= 10)) {
    return absl::InvalidArgumentError(
        absl::StrCat("background_kernel_factor ", background_kernel_factor, " not in [1.2, 10]"));
  }
  if (!(panel_window_factor >= 0.5 && panel_window_factor <= 10)) {
    return absl::InvalidArgumentError(
        absl::StrCat("panel_window_factor ", panel_window_factor, " not in [0.5, 10]"));
  }
  if (!(groove_window_factor > 0 && groove_window_factor <= 2)) {
    return absl::InvalidArgumentError(
        absl::StrCat("groove_window_factor ", groove_window_factor, " not in (0, 2]"));
  }
  if (!(min_component_factor >= 0 && min_component_factor < 1000)) {
    return absl::InvalidArgumentError(
        absl::StrCat("min_component_factor ", min_component_factor, " not in [0, 1000)"));
  }
  return absl::OkStatus();
}

absl::Status InkOptions::Validate() const {
  if (!(sure_ink_ratio > 0 && sure_ink_ratio < 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("sure_ink_ratio ", sure_ink_ratio, " not in (0, 1)"));
  }
  if (!(min_ink_fraction >= 0 && min_ink_fraction < 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("min_ink_fraction ", min_ink_fraction, " not in [0, 1)"));
  }
  if (!(min_component_factor >= 0 && min_component_factor < 1000)) {
    return absl::InvalidArgumentError(
        absl::StrCat("min_component_factor ", min_component_factor, " not in [0, 1000)"));
  }
  if (!(covered_tolerance >= 0 && covered_tolerance < 0.9)) {
    return absl::InvalidArgumentError(
        absl::StrCat("covered_tolerance ", covered_tolerance, " not in [0, 0.9)"));
  }
  if (!(min_groove_colour >= 0 && min_groove_colour < 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("min_groove_colour ", min_groove_colour, " not in [0, 1)"));
  }
  if (!(ink_window_factor >= 0.5 && ink_window_factor <= 10)) {
    return absl::InvalidArgumentError(
        absl::StrCat("ink_window_factor ", ink_window_factor, " not in [0.5, 10]"));
  }
  if (edge_band_px < 1 || edge_band_px > 8) {
    return absl::InvalidArgumentError(
        absl::StrCat("edge_band_px ", edge_band_px, " not in [1, 8]"));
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

namespace {

// Per-thread scratch images reused from call to call (same size and type: no new memory, no page
// faults for the kernel to serve; on a virtual machine a fresh full-size image costs tens of ms
// in those alone). Slot `slot` as a `size` image of `type`; its content is undefined. A slot is
// one buffer: callers use distinct slots for images alive at the same time.
cv::Mat& Scratch(int slot, cv::Size size, int type) {
  thread_local std::array<cv::Mat, 24> mats;
  cv::Mat& m = mats.at(slot);
  m.create(size, type);
  return m;
}

// The working rectangle: the ball's bounding box, grown by `pad` pixels, inside the image, and
// grown further (where the image allows) to a multiple of `multiple` pixels both ways, so that
// the reduced-resolution steps divide it evenly (OpenCV's fast paths for integer scales).
cv::Rect WorkBox(const BallRegion& ball, int width, int height, int pad, int multiple) {
  cv::Rect box = cv::Rect(ball.box_x0 - pad, ball.box_y0 - pad, ball.box_width + 2 * pad,
                          ball.box_height + 2 * pad) &
                 cv::Rect(0, 0, width, height);
  auto grow = [&](int& x0, int& len, int limit) {
    const int want = (len + multiple - 1) / multiple * multiple;
    if (want > limit) return;
    x0 = std::clamp(x0 - (want - len) / 2, 0, limit - want);
    len = want;
  };
  if (multiple > 1 && !box.empty()) {
    grow(box.x, box.width, width);
    grow(box.y, box.height, height);
  }
  return box;
}

// Means of `value_a` (and `value_b`, which may be empty) over the pixels where `weight` (CV_8U,
// 0/non-zero) is set, in a box `window` pixels wide around every pixel, computed at 1/`down`
// resolution (the results are smooth) and upsampled bilinearly. Where fewer than `min_support`
// of the window's pixels are set the result is `fallback_scale` × `fallback` (a CV_32F image of
// the values' size). The weight's half of the work is done once for both values. Results (CV_32F,
// the values' size) go into *mean_a and *mean_b (may be null); views of a larger image of that
// size and type are written in place.
void MaskedBoxMeans(const cv::Mat& value_a, const cv::Mat& value_b, const cv::Mat& weight,
                    double window, int down, const cv::Mat& fallback, cv::Mat* mean_a,
                    cv::Mat* mean_b, double min_support = 0.02, double fallback_scale = 1.0) {
  const cv::Size size = value_a.size();
  const bool two = !value_b.empty() && mean_b != nullptr;
  // Scratch slots 0–3 (full size) and 18–21 (reduced).
  cv::Mat &w = Scratch(0, size, CV_32F), &va = Scratch(1, size, CV_32F);
  cv::Mat& vb = Scratch(2, two ? size : cv::Size(1, 1), CV_32F);
  for (int y = 0; y < size.height; ++y) {
    const std::uint8_t* m = weight.ptr<std::uint8_t>(y);
    const float* a = value_a.ptr<float>(y);
    const float* b = two ? value_b.ptr<float>(y) : nullptr;
    float *pw = w.ptr<float>(y), *pa = va.ptr<float>(y);
    float* pb = two ? vb.ptr<float>(y) : nullptr;
    for (int x = 0; x < size.width; ++x) {
      const float on = m[x] != 0 ? 1.0f : 0.0f;  // any non-zero weight counts as 1
      pw[x] = on;
      pa[x] = a[x] * on;
      if (two) pb[x] = b[x] * on;
    }
  }
  cv::Size small = size;
  cv::Mat sa = va, sb = vb, sw = w, fb = fallback;
  if (down > 1) {
    small = cv::Size((size.width + down - 1) / down, (size.height + down - 1) / down);
    sa = Scratch(18, small, CV_32F);
    sb = Scratch(19, small, CV_32F);
    sw = Scratch(20, small, CV_32F);
    fb = Scratch(21, small, CV_32F);
    cv::resize(va, sa, small, 0, 0, cv::INTER_AREA);
    if (two) cv::resize(vb, sb, small, 0, 0, cv::INTER_AREA);
    cv::resize(w, sw, small, 0, 0, cv::INTER_AREA);
    cv::resize(fallback, fb, small, 0, 0, cv::INTER_AREA);
  }
  const int k = std::max(3, static_cast<int>(std::lround(window / down)) | 1);
  auto box = [&](cv::Mat& m) {
    cv::boxFilter(m, m, CV_32F, cv::Size(k, k), cv::Point(-1, -1), true, cv::BORDER_REFLECT);
  };
  box(sa);
  if (two) box(sb);
  box(sw);
  const float support = static_cast<float>(min_support);
  const float fs = static_cast<float>(fallback_scale);
  for (int y = 0; y < small.height; ++y) {
    const float *pw = sw.ptr<float>(y), *f = fb.ptr<float>(y);
    float *pa = sa.ptr<float>(y), *pb = two ? sb.ptr<float>(y) : nullptr;
    for (int x = 0; x < small.width; ++x) {
      const float d = std::max(pw[x], 1e-6f);
      const bool fall = pw[x] < support;
      pa[x] = fall ? fs * f[x] : pa[x] / d;
      if (two) pb[x] = fall ? fs * f[x] : pb[x] / d;
    }
  }
  auto emit = [&](const cv::Mat& v, cv::Mat* mean) {
    if (down > 1) {
      cv::resize(v, *mean, size, 0, 0, cv::INTER_LINEAR);
    } else if (mean->empty()) {
      *mean = v.clone();  // not the scratch image
    } else {
      v.copyTo(*mean);
    }
  };
  emit(sa, mean_a);
  if (two) emit(sb, mean_b);
}

cv::Mat Square(int k) { return cv::getStructuringElement(cv::MORPH_RECT, cv::Size(k, k)); }

// Drops 8-connected components of a 0/255 mask smaller than `min_area` pixels. The masks are
// sparse: the components are found on the runs of set pixels of each row (union-find), which is
// much faster than labelling every pixel.
void DropSmallCv(cv::Mat& m, double min_area) {
  if (min_area <= 1) return;
  struct Run {
    int y, x0, x1;  // x1 inclusive
  };
  std::vector<Run> runs;
  std::vector<int> row_start(m.rows + 1);
  for (int y = 0; y < m.rows; ++y) {
    row_start[y] = static_cast<int>(runs.size());
    const std::uint8_t* row = m.ptr<std::uint8_t>(y);
    for (int x = 0; x < m.cols;) {
      if (row[x] == 0) {
        ++x;
        continue;
      }
      const int x0 = x;
      while (x < m.cols && row[x] != 0) ++x;
      runs.push_back({y, x0, x - 1});
    }
  }
  row_start[m.rows] = static_cast<int>(runs.size());
  std::vector<int> parent(runs.size());
  for (std::size_t i = 0; i < parent.size(); ++i) parent[i] = static_cast<int>(i);
  auto find = [&](int i) {
    while (parent[i] != i) {
      parent[i] = parent[parent[i]];
      i = parent[i];
    }
    return i;
  };
  for (int y = 1; y < m.rows; ++y) {
    // Runs of rows y − 1 and y touch (8-connected) when their column ranges, one grown by a
    // pixel, overlap.
    int i = row_start[y - 1], j = row_start[y];
    while (i < row_start[y] && j < row_start[y + 1]) {
      const Run &up = runs[i], &here = runs[j];
      if (up.x1 + 1 < here.x0) {
        ++i;
      } else if (here.x1 + 1 < up.x0) {
        ++j;
      } else {
        const int a = find(i), b = find(j);
        if (a != b) parent[std::max(a, b)] = std::min(a, b);
        if (up.x1 < here.x1) {
          ++i;
        } else {
          ++j;
        }
      }
    }
  }
  std::vector<double> area(runs.size(), 0.0);
  for (std::size_t i = 0; i < runs.size(); ++i) {
    area[find(static_cast<int>(i))] += runs[i].x1 - runs[i].x0 + 1;
  }
  for (std::size_t i = 0; i < runs.size(); ++i) {
    if (area[find(static_cast<int>(i))] >= min_area) continue;
    std::uint8_t* row = m.ptr<std::uint8_t>(runs[i].y);
    std::fill(row + runs[i].x0, row + runs[i].x1 + 1, std::uint8_t{0});
  }
}

// Sub-pixel fractions (SegmentGrooves, SegmentInk): pixels inside a mask's eroded interior are 1,
// pixels of the band around its boundary keep their estimate, the rest are 0. The estimate is
// NOT clamped to [0, 1] (only to [-1, 2] against outliers): a pure panel pixel in the band reads
// 0 ± its texture's error, and clamping that to 0 would add half the error's mean absolute value
// to every such pixel; unclamped the errors cancel in the sums.

// A subsample (every `step`-th pixel of every `step`-th row) of `v` where `m` is set.
std::vector<float> Sample(const cv::Mat& v, const cv::Mat& m, int step) {
  std::vector<float> out;
  for (int y = 0; y < v.rows; y += step) {
    const float* p = v.ptr<float>(y);
    const std::uint8_t* q = m.ptr<std::uint8_t>(y);
    for (int x = (y / step) % step; x < v.cols; x += step) {
      if (q[x]) out.push_back(p[x]);
    }
  }
  return out;
}

}  // namespace

absl::StatusOr<GrooveSegmentation> SegmentGrooves(const GreyImage& before, const BallRegion& ball,
                                                  const GrooveOptions& o) {
  if (absl::Status s = o.Validate(); !s.ok()) return s;
  if (ball.roi.width != before.width || ball.roi.height != before.height ||
      ball.ball.width != before.width || ball.ball.height != before.height) {
    return absl::InvalidArgumentError("ball region and before image differ in size");
  }
  const double gw = o.groove_width_px > 0 ? o.groove_width_px
                                          : o.groove_width_mm / o.ball_radius_mm * ball.radius_px;
  if (gw < 1.5) {
    return absl::FailedPreconditionError(absl::StrFormat(
        "grooves are %.2f px wide in this image: too small to inspect (need >= 1.5 px)", gw));
  }
  // The reduction factors of the steps below (envelope, panel and groove levels, ink).
  const int f = std::max(1, static_cast<int>(o.background_kernel_factor * gw / 12.0));
  const int down_p = std::max(1, static_cast<int>(std::lround(gw / 5)));
  const int down_g = std::max(1, static_cast<int>(std::lround(gw / 20)));
  const int down_i = std::max(1, static_cast<int>(std::lround(gw / 5)));  // as SegmentInk
  const int multiple = std::lcm(std::lcm(f, down_p), std::lcm(down_g, down_i));
  const cv::Rect box = WorkBox(ball, before.width, before.height, 2, multiple);
  if (box.width < 8 || box.height < 8) {
    return absl::FailedPreconditionError("the inspected region of the ball is too small");
  }
  const cv::Size size = box.size();
  const cv::Mat B = View(before)(box);
  const cv::Mat ball_v = cv::Mat(before.height, before.width, CV_8U,
                                 const_cast<std::uint8_t*>(ball.ball.data.data()))(box);
  const cv::Mat roi_v = cv::Mat(before.height, before.width, CV_8U,
                                const_cast<std::uint8_t*>(ball.roi.data.data()))(box);
  cv::Mat ballm(size, CV_8U), roim(size, CV_8U);  // 0/255
  for (int y = 0; y < size.height; ++y) {
    const std::uint8_t *pb = ball_v.ptr<std::uint8_t>(y), *pr = roi_v.ptr<std::uint8_t>(y);
    std::uint8_t *qb = ballm.ptr<std::uint8_t>(y), *qr = roim.ptr<std::uint8_t>(y);
    for (int x = 0; x < size.width; ++x) {
      qb[x] = pb[x] != 0 ? 255 : 0;
      qr[x] = pr[x] != 0 ? 255 : 0;
    }
  }

  // 1. A smooth panel envelope: grey closing wider than a groove, at reduced resolution (outside
  //    the ball the ball's median, so the closing does not see the dark background).
  std::vector<float> inside = Sample(B, ballm, 5);
  if (inside.size() < 64) {
    return absl::FailedPreconditionError("the inspected region of the ball is too small");
  }
  const float fill = static_cast<float>(Median(inside));
  cv::Mat work(size, CV_32F);
  for (int y = 0; y < size.height; ++y) {
    const float* pb = B.ptr<float>(y);
    const std::uint8_t* m = ballm.ptr<std::uint8_t>(y);
    float* q = work.ptr<float>(y);
    for (int x = 0; x < size.width; ++x) q[x] = m[x] != 0 ? pb[x] : fill;
  }
  const double kernel = o.background_kernel_factor * gw;
  cv::Mat small;
  if (f > 1) {
    cv::resize(work, small, cv::Size((box.width + f - 1) / f, (box.height + f - 1) / f), 0, 0,
               cv::INTER_AREA);
  } else {
    small = work;
  }
  const int k = std::max(3, static_cast<int>(std::lround(kernel / f)) | 1);
  cv::Mat closed;
  cv::morphologyEx(small, closed, cv::MORPH_CLOSE,
                   cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(k, k)));
  cv::blur(closed, closed, cv::Size(k, k));
  cv::Mat envelope;
  if (f > 1) {
    cv::resize(closed, envelope, box.size(), 0, 0, cv::INTER_LINEAR);
  } else {
    envelope = closed;
  }
  // 2. First mask: the ratio to the envelope below the midpoint of its two classes.
  auto ratio_at = [&](int x, int y) {
    return B.ptr<float>(y)[x] / std::max(envelope.ptr<float>(y)[x], 1e-4f);
  };
  std::vector<float> samples;
  for (int y = 0; y < size.height; y += 2) {
    const std::uint8_t* q = roim.ptr<std::uint8_t>(y);
    for (int x = (y / 2) % 2; x < size.width; x += 2) {
      if (q[x]) samples.push_back(ratio_at(x, y));
    }
  }
  if (samples.size() < 64) {
    return absl::FailedPreconditionError("the inspected region of the ball is too small");
  }
  for (float& r : samples) r = std::min(r, 1.5f);
  const double t0 = OtsuThreshold(samples, 0.0, 1.5);
  std::vector<float> low, high;
  for (float r : samples) (r < t0 ? low : high).push_back(r);
  GrooveSegmentation out;
  out.width_px = gw;
  out.box = PixelBox{box.x, box.y, box.width, box.height};
  const std::size_t nb = static_cast<std::size_t>(box.width) * box.height;
  out.panel = GreyImage{box.width, box.height, std::vector<float>(nb)};
  cv::Mat P = View(out.panel);
  if (low.size() < 16) {  // no grooves seen
    out.mask = MakeMask(before.width, before.height);
    out.fraction = GreyImage{box.width, box.height, std::vector<float>(nb, 0.0f)};
    envelope.copyTo(P);
    out.floor = out.panel;
    return out;
  }
  const double groove_ratio = Median(low);
  const float tau = static_cast<float>(0.5 * (groove_ratio + Median(high)));
  out.groove_ratio = groove_ratio;
  cv::Mat m0(size, CV_8U);
  for (int y = 0; y < size.height; ++y) {
    const std::uint8_t* q = ballm.ptr<std::uint8_t>(y);
    std::uint8_t* r = m0.ptr<std::uint8_t>(y);
    for (int x = 0; x < size.width; ++x) r[x] = q[x] != 0 && ratio_at(x, y) < tau ? 255 : 0;
  }
  DropSmallCv(m0, o.min_component_factor * gw * gw);
  // 3. Local levels from that mask: the panel's mean over panel pixels (2 px clear of the mask)
  //    in a box wider than a groove, the groove's over interior pixels in a small box.
  cv::Mat panel_px;
  cv::dilate(m0, panel_px, Square(5));
  for (int y = 0; y < size.height; ++y) {
    const std::uint8_t* q = ballm.ptr<std::uint8_t>(y);
    std::uint8_t* r = panel_px.ptr<std::uint8_t>(y);
    for (int x = 0; x < size.width; ++x) r[x] = q[x] != 0 && r[x] == 0 ? 255 : 0;
  }
  cv::Mat interior;
  cv::erode(m0, interior, Square(3));
  MaskedBoxMeans(B, cv::Mat(), panel_px, o.panel_window_factor * gw, down_p, envelope, &P, nullptr);
  out.floor = GreyImage{box.width, box.height, std::vector<float>(nb)};
  cv::Mat G = View(out.floor);
  MaskedBoxMeans(B, cv::Mat(), interior, std::max(3.0, o.groove_window_factor * gw), down_g, P, &G,
                 nullptr, 0.05, groove_ratio);
  // 4. Groove where more than half of the pixel is groove: darker than the midpoint.
  cv::Mat m(size, CV_8U);
  for (int y = 0; y < size.height; ++y) {
    const float *pb = B.ptr<float>(y), *pp = P.ptr<float>(y), *pg = G.ptr<float>(y);
    const std::uint8_t* q = ballm.ptr<std::uint8_t>(y);
    std::uint8_t* r = m.ptr<std::uint8_t>(y);
    for (int x = 0; x < size.width; ++x) {
      r[x] = q[x] != 0 && pb[x] < 0.5f * (pp[x] + pg[x]) ? 255 : 0;
    }
  }
  DropSmallCv(m, o.min_component_factor * gw * gw);
  // 5. Sub-pixel fraction along the boundary (see the sub-pixel fractions above).
  cv::Mat inner, outer;
  cv::erode(m, inner, Square(3));
  cv::dilate(m, outer, Square(3));
  out.mask = MakeMask(before.width, before.height);
  out.fraction = GreyImage{box.width, box.height, std::vector<float>(nb, 0.0f)};
  for (int y = 0; y < size.height; ++y) {
    const float *pb = B.ptr<float>(y), *pp = P.ptr<float>(y), *pg = G.ptr<float>(y);
    const std::uint8_t *pi = inner.ptr<std::uint8_t>(y), *po = outer.ptr<std::uint8_t>(y),
                       *r = roim.ptr<std::uint8_t>(y), *pm = m.ptr<std::uint8_t>(y);
    const std::size_t row = static_cast<std::size_t>(y + box.y) * before.width + box.x;
    float* fr = out.fraction.data.data() + static_cast<std::size_t>(y) * size.width;
    std::uint8_t* mk = out.mask.data.data() + row;
    for (int x = 0; x < size.width; ++x) {
      if (r[x] == 0) continue;
      mk[x] = pm[x] != 0 ? 1 : 0;
      if (pi[x] != 0) {
        fr[x] = 1;
      } else if (po[x] != 0) {
        const float est = (pp[x] - pb[x]) / std::max(pp[x] - pg[x], 1e-3f);
        fr[x] = std::min(std::max(est, -1.0f), 2.0f);
      }
    }
  }
  return out;
}

absl::StatusOr<InkSegmentation> SegmentInk(const GreyImage& before, const GreyImage& after,
                                           const Mask& valid, const BallRegion& ball,
                                           const GrooveSegmentation& grooves, const InkOptions& o) {
  if (absl::Status s = o.Validate(); !s.ok()) return s;
  const int w = before.width, h = before.height;
  if (after.width != w || after.height != h || valid.width != w || valid.height != h ||
      ball.roi.width != w || ball.roi.height != h || grooves.mask.width != w ||
      grooves.mask.height != h) {
    return absl::InvalidArgumentError(
        "before, after, valid, ball and groove images differ in size");
  }
  const double gw = std::max(grooves.width_px, 1.5);
  // The grooves' box (it holds the ball's bounding box).
  const PixelBox& gb = grooves.box;
  const cv::Rect box(gb.x0, gb.y0, gb.width, gb.height);
  const std::size_t nb = static_cast<std::size_t>(box.width) * box.height;
  if (box.empty() || (box & cv::Rect(0, 0, w, h)) != box ||
      (box & WorkBox(ball, w, h, 0, 1)) != WorkBox(ball, w, h, 0, 1) ||
      grooves.fraction.data.size() != nb || grooves.panel.data.size() != nb ||
      grooves.floor.data.size() != nb) {
    return absl::InvalidArgumentError("the groove segmentation is not of this ball's box");
  }
  const cv::Size size = box.size();
  const cv::Mat B = View(before)(box), A = View(after)(box);
  const cv::Mat P = View(grooves.panel), G = View(grooves.floor);
  const cv::Mat g = View(grooves.fraction);
  const cv::Mat roi_v = cv::Mat(h, w, CV_8U, const_cast<std::uint8_t*>(ball.roi.data.data()))(box);
  const cv::Mat valid_v = cv::Mat(h, w, CV_8U, const_cast<std::uint8_t*>(valid.data.data()))(box);
  InkSegmentation out;
  out.mask = MakeMask(w, h);
  out.box = gb;
  out.fraction = GreyImage{box.width, box.height, std::vector<float>(nb, 0.0f)};
  out.covered = out.fraction;
  // The compared pixels (ball ∩ valid) and among them the panel pixels (0/255).
  // Scratch slots 4–17 and 22 (MaskedBoxMeans takes 0–3, 18–21).
  cv::Mat &cmp = Scratch(4, size, CV_8U), &panel_cmp = Scratch(5, size, CV_8U);
  int cmp_n = 0;
  for (int y = 0; y < size.height; ++y) {
    const std::uint8_t *r = roi_v.ptr<std::uint8_t>(y), *v = valid_v.ptr<std::uint8_t>(y);
    const float *pg = g.ptr<float>(y), *pb = B.ptr<float>(y);
    std::uint8_t *c = cmp.ptr<std::uint8_t>(y), *pc = panel_cmp.ptr<std::uint8_t>(y);
    for (int x = 0; x < size.width; ++x) {
      const bool in = r[x] != 0 && v[x] != 0;
      cmp_n += in;
      c[x] = in ? 255 : 0;
      pc[x] = in && pg[x] == 0 && pb[x] > 0.02f ? 255 : 0;
    }
  }
  // Robust global brightness match on panel pixels: gain from the median ratio, then least
  // squares on the pixels that agree with it (the unchanged ones).
  std::vector<float> xs = Sample(B, panel_cmp, 3), ys = Sample(A, panel_cmp, 3);
  if (xs.size() < 64) {
    return absl::FailedPreconditionError(
        "too few registered pixels on the ball to compare before and after");
  }
  std::vector<float> q(xs.size());
  for (std::size_t i = 0; i < xs.size(); ++i) q[i] = ys[i] / xs[i];
  double gain = Median(q), offset = 0;
  for (std::size_t i = 0; i < xs.size(); ++i) q[i] = std::abs(ys[i] - gain * xs[i]);
  std::vector<float> qq = q;
  const double mad = 1.4826 * Median(qq) + 1e-4;
  double sx = 0, sy = 0, sxx = 0, sxy = 0, cnt = 0;
  for (std::size_t i = 0; i < xs.size(); ++i) {
    if (q[i] > 3 * mad) continue;
    sx += xs[i];
    sy += ys[i];
    sxx += xs[i] * xs[i];
    sxy += xs[i] * ys[i];
    cnt += 1;
  }
  const double det = cnt * sxx - sx * sx;
  if (cnt > 32 && det > 1e-9) {
    const double a = (cnt * sxy - sx * sy) / det;
    if (a > 0.2 && a < 5) {
      gain = a;
      offset = (sy - a * sx) / cnt;
    }
  }
  out.stats.gain = gain;
  out.stats.offset = offset;
  // The matched after image An = (A − offset) / gain, its ratio to the before image and the
  // surely inked pixels.
  cv::Mat &An = Scratch(6, size, CV_32F), &ratio = Scratch(7, size, CV_32F),
          &sure = Scratch(8, size, CV_8U);
  int sure_n = 0;
  {
    const double alpha = 1.0 / gain, beta = -offset / gain;
    const float sure_ratio = static_cast<float>(o.sure_ink_ratio);
    for (int y = 0; y < size.height; ++y) {
      const float *pa = A.ptr<float>(y), *pb = B.ptr<float>(y);
      const std::uint8_t* c = cmp.ptr<std::uint8_t>(y);
      float *an = An.ptr<float>(y), *rt = ratio.ptr<float>(y);
      std::uint8_t* su = sure.ptr<std::uint8_t>(y);
      for (int x = 0; x < size.width; ++x) {
        an[x] = static_cast<float>(pa[x] * alpha + beta);
        rt[x] = an[x] / std::max(pb[x], 1e-3f);
        const bool s = rt[x] < sure_ratio && c[x] != 0;
        sure_n += s;
        su[x] = s ? 255 : 0;
      }
    }
  }
  if (sure_n < std::max<double>(16, o.min_ink_fraction * cmp_n)) return out;
  // A smooth local gain on unchanged panel pixels (clipping, shading that changed a little with
  // the camera's motion).
  cv::Mat& unchanged = Scratch(9, size, CV_8U);
  cv::dilate(sure, unchanged, Square(std::max(3, static_cast<int>(gw) | 1)));  // near ink
  for (int y = 0; y < size.height; ++y) {
    const std::uint8_t* pc = panel_cmp.ptr<std::uint8_t>(y);
    const float* rt = ratio.ptr<float>(y);
    std::uint8_t* u = unchanged.ptr<std::uint8_t>(y);
    for (int x = 0; x < size.width; ++x) {
      u[x] = pc[x] != 0 && rt[x] > 0.8f && rt[x] < 1.25f && u[x] == 0 ? 255 : 0;
    }
  }
  const int down = std::max(1, static_cast<int>(std::lround(gw / 5)));
  cv::Mat &mean_a = Scratch(10, size, CV_32F), &mean_b = Scratch(11, size, CV_32F);
  MaskedBoxMeans(An, B, unchanged, 4 * gw, down, An, &mean_a, &mean_b);
  {
    float lo = 1, hi = 1;
    bool any = false;
    for (int y = 0; y < size.height; ++y) {
      const float *ma = mean_a.ptr<float>(y), *mb = mean_b.ptr<float>(y);
      const std::uint8_t* c = cmp.ptr<std::uint8_t>(y);
      float* an = An.ptr<float>(y);
      for (int x = 0; x < size.width; ++x) {
        float local = ma[x] / std::max(mb[x], 1e-3f);
        if (local < 0.5f || local > 2.0f) local = 1.0f;
        if (c[x] != 0) {
          lo = any ? std::min(lo, local) : local;
          hi = any ? std::max(hi, local) : local;
          any = true;
        }
        an[x] /= local;
      }
    }
    out.stats.local_gain_min = lo;
    out.stats.local_gain_max = hi;
  }
  // The ink's level, locally (a highlight on the ink), from the surely inked interior pixels.
  cv::Mat& sure_inner = Scratch(12, size, CV_8U);
  cv::erode(sure, sure_inner, Square(3));
  std::vector<float> sv = Sample(An, sure_inner, 2);
  if (sv.size() < 16) sv = Sample(An, sure, 1);
  const double ink_level = Median(sv);
  out.stats.ink_level = ink_level;
  cv::Mat& I = Scratch(13, size, CV_32F);
  cv::Mat& ink_fallback = Scratch(22, size, CV_32F);
  ink_fallback.setTo(ink_level);
  MaskedBoxMeans(An, cv::Mat(), sure_inner, o.ink_window_factor * gw, down, ink_fallback, &I,
                 nullptr);
  // The inked fraction b: ink covers the groove part of a pixel (fraction g) first, then the
  // panel part: Δ = min(b, g)·(G − I) + max(b − g, 0)·(P − I).
  //    The interpolating warp spread the after image's edges over about two pixels while the
  //    before image's stayed sharp, so the change and the groove's share are compared summed
  //    over 3 × 3 pixels (a sum the spreading keeps).
  // Per pixel: the change Δ, the groove part's capacity g·(G − I) and the groove fraction g,
  // one 3-channel image so the 3 × 3 sums take one pass.
  cv::Mat& sums = Scratch(14, size, CV_32FC3);
  for (int y = 0; y < size.height; ++y) {
    const float *pb = B.ptr<float>(y), *an = An.ptr<float>(y), *pg = G.ptr<float>(y),
                *pi = I.ptr<float>(y), *pf = g.ptr<float>(y);
    float* q = sums.ptr<float>(y);
    for (int x = 0; x < size.width; ++x, q += 3) {
      q[0] = pb[x] - an[x];
      // The physical groove fraction (the band's estimates can leave [0, 1], see the sub-pixel
      // fractions above).
      q[2] = std::min(std::max(pf[x], 0.0f), 1.0f);
      q[1] = q[2] * std::max(pg[x] - pi[x], 0.02f);
    }
  }
  cv::boxFilter(sums, sums, CV_32F, cv::Size(3, 3));
  // b, the mask b > 1/2 and the covered part g · c, c = the share of the groove part the ink
  // darkened, with the tolerance (see InkOptions::covered_tolerance); b and the covered part go
  // into channels 0 and 1 (not needed after).
  cv::Mat& m = Scratch(15, size, CV_8U);
  {
    const float keep = static_cast<float>(1.0 - o.covered_tolerance);
    for (int y = 0; y < size.height; ++y) {
      const float *pp = P.ptr<float>(y), *pg = G.ptr<float>(y), *pi = I.ptr<float>(y),
                  *pf = g.ptr<float>(y);
      const std::uint8_t* c = cmp.ptr<std::uint8_t>(y);
      float* q = sums.ptr<float>(y);
      std::uint8_t* pm = m.ptr<std::uint8_t>(y);
      for (int x = 0; x < size.width; ++x, q += 3) {
        const float d = q[0], cp = q[1], gs = q[2];
        const float GI = std::max(pg[x] - pi[x], 0.02f), PI = std::max(pp[x] - pi[x], 0.02f);
        const float b = d > cp ? (d - cp) / PI + gs : d / GI;
        const float cov = std::min(std::max(d / std::max(cp * keep, 1e-4f), 0.0f), 1.0f);
        pm[x] = b > 0.5f && c[x] != 0 ? 255 : 0;
        q[0] = b;
        q[1] = pf[x] * cov;  // g may be slightly < 0 or > 1 on the band
      }
    }
  }
  DropSmallCv(m, o.min_component_factor * gw * gw);
  cv::Mat &inner = Scratch(16, size, CV_8U), &outer = Scratch(17, size, CV_8U);
  cv::erode(m, inner, Square(3));
  cv::dilate(m, outer, Square(2 * o.edge_band_px + 1));
  // Fractions (see the sub-pixel fractions above) and the covered part where the pixel carries
  // ink.
  // into the full-size results.
  for (int y = 0; y < size.height; ++y) {
    const std::uint8_t *pi = inner.ptr<std::uint8_t>(y), *po = outer.ptr<std::uint8_t>(y),
                       *c = cmp.ptr<std::uint8_t>(y), *pm = m.ptr<std::uint8_t>(y);
    const float* q = sums.ptr<float>(y);
    const std::size_t row = static_cast<std::size_t>(y + box.y) * w + box.x;
    float* fr = out.fraction.data.data() + static_cast<std::size_t>(y) * size.width;
    float* cv_out = out.covered.data.data() + static_cast<std::size_t>(y) * size.width;
    std::uint8_t* mk = out.mask.data.data() + row;
    for (int x = 0; x < size.width; ++x) {
      float f = 0;
      if (c[x] != 0) {
        if (pi[x] != 0) {
          f = 1;
        } else if (po[x] != 0) {
          f = std::min(std::max(q[3 * x], -1.0f), 2.0f);
        }
      }
      fr[x] = f;
      cv_out[x] = f <= 0 ? 0.0f : q[3 * x + 1];
      mk[x] = pm[x] != 0 ? 1 : 0;
    }
  }
  return out;
}

GreyImage SpecularFreeGrey(const Photo& p, const PixelBox* box) {
  if (p.channels != 3) return ToGrey(p);
  GreyImage g{p.width, p.height,
              std::vector<float>(static_cast<std::size_t>(p.width) * p.height, 0.0f)};
  int x0 = 0, y0 = 0, x1 = p.width, y1 = p.height;
  if (box != nullptr) {
    x0 = std::clamp(box->x0, 0, p.width);
    y0 = std::clamp(box->y0, 0, p.height);
    x1 = std::clamp(box->x0 + box->width, x0, p.width);
    y1 = std::clamp(box->y0 + box->height, y0, p.height);
  }
  // luma − min = the luma weights (0.299, 0.587, 0.114) on the channels less their minimum.
  const float scale = 1.0f / static_cast<float>(p.max_value());
  const float wr = 0.299f * scale, wg = 0.587f * scale, wb = 0.114f * scale;
  for (int y = y0; y < y1; ++y) {
    float* out = g.data.data() + static_cast<std::size_t>(y) * p.width;
    const std::uint8_t* row = p.data.data() + static_cast<std::size_t>(y) * p.row_bytes();
    if (p.bit_depth == 16) {
      for (int x = x0; x < x1; ++x) {
        std::uint16_t v[3];
        std::memcpy(v, row + 6 * static_cast<std::size_t>(x), sizeof v);
        const int m = std::min(std::min(v[0], v[1]), v[2]);
        out[x] = wr * (v[0] - m) + wg * (v[1] - m) + wb * (v[2] - m);
      }
    } else {
      for (int x = x0; x < x1; ++x) {
        const std::uint8_t* q = row + 3 * static_cast<std::size_t>(x);
        const int m = std::min(std::min(q[0], q[1]), q[2]);
        out[x] = wr * (q[0] - m) + wg * (q[1] - m) + wb * (q[2] - m);
      }
    }
  }
  return g;
}

Mask Outline(const Mask& m) {
  Mask o = MakeMask(m.width, m.height);
  for (int y = 0; y < m.height; ++y) {
    for (int x = 0; x < m.width; ++x) {
      if (!m.at(x, y)) continue;
      const bool edge = x == 0 || y == 0 || x == m.width - 1 || y == m.height - 1 ||
                        !m.at(x - 1, y) || !m.at(x + 1, y) || !m.at(x, y - 1) || !m.at(x, y + 1);
      o.Set(x, y, edge);
    }
  }
  return o;
}

}  // namespace inkcell::inspection
