// One of the few translation units that include OpenCV (imgproc).
#include "services/inspection/core/segmentation.h"

#include <algorithm>
#include <cmath>
#include <numbers>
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
    return absl::InvalidArgumentError(absl::StrCat("roi_fraction ", roi_fraction,
                                                   " not in (0.1, 1]"));
  }
  if (!(min_area_fraction > 0 && min_area_fraction < 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("min_area_fraction ", min_area_fraction, " not in (0, 1)"));
  }
  return absl::OkStatus();
}

absl::Status GrooveOptions::Validate() const {
  if (!(groove_width_px >= 0 && groove_width_px < 10000)) {
    return absl::InvalidArgumentError(absl::StrCat("groove_width_px ", groove_width_px,
                                                   " not in [0, 10000)"));
  }
  if (!(groove_width_mm > 0 && groove_width_mm < 100)) {
    return absl::InvalidArgumentError(absl::StrCat("groove_width_mm ", groove_width_mm,
                                                   " not in (0, 100)"));
  }
  if (!(ball_radius_mm > groove_width_mm && ball_radius_mm < 1000)) {
    return absl::InvalidArgumentError(absl::StrCat("ball_radius_mm ", ball_radius_mm,
                                                   " not in (groove_width_mm, 1000)"));
  }
  if (!(background_kernel_factor >= 1.2 && background_kernel_factor <= 10)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "background_kernel_factor ", background_kernel_factor, " not in [1.2, 10]"));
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
  const cv::Moments mo = cv::moments(bm, true);
  if (mo.m00 <= 0) return absl::FailedPreconditionError("no ball found (empty silhouette)");
  r.centre_x_px = mo.m10 / mo.m00;
  r.centre_y_px = mo.m01 / mo.m00;
  r.radius_px = std::sqrt(mo.m00 / std::numbers::pi);
  r.roi_radius_px = o.roi_fraction * r.radius_px;
  r.roi = MakeMask(image.width, image.height);
  const cv::Rect box = cv::boundingRect(bm);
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
    const int x1 = std::min(box.x + box.width - 1, static_cast<int>(std::floor(r.centre_x_px + half)));
    const std::size_t row = static_cast<std::size_t>(y) * image.width;
    for (int x = x0; x <= x1; ++x) r.roi.data[row + x] = r.ball.data[row + x];
  }
  return r;
}

namespace {

// The working rectangle: the ball's bounding box, grown by `pad` pixels, inside the image.
cv::Rect WorkBox(const BallRegion& ball, int width, int height, int pad) {
  const cv::Rect box(ball.box_x0 - pad, ball.box_y0 - pad, ball.box_width + 2 * pad,
                     ball.box_height + 2 * pad);
  return box & cv::Rect(0, 0, width, height);
}

// Mean of `value` over the pixels where `weight` (CV_8U, 0/non-zero) is set, in a box `window`
// pixels wide around every pixel, computed at 1/`down` resolution (the result is smooth) and
// upsampled bilinearly. Where fewer than `min_support` of the window's pixels are set the result
// is `fallback` (a same-size CV_32F image). CV_32F result the size of `value`.
cv::Mat MaskedBoxMean(const cv::Mat& value, const cv::Mat& weight, double window, int down,
                      const cv::Mat& fallback, double min_support = 0.02) {
  cv::Mat w;
  weight.convertTo(w, CV_32F, 1.0 / 255.0);
  cv::threshold(w, w, 0.0, 1.0, cv::THRESH_BINARY);  // any non-zero weight counts as 1
  cv::Mat vw = value.mul(w);
  cv::Mat fb = fallback;
  if (down > 1) {
    const cv::Size small((value.cols + down - 1) / down, (value.rows + down - 1) / down);
    cv::resize(vw, vw, small, 0, 0, cv::INTER_AREA);
    cv::resize(w, w, small, 0, 0, cv::INTER_AREA);
    cv::resize(fallback, fb, small, 0, 0, cv::INTER_AREA);
  }
  const int k = std::max(3, static_cast<int>(std::lround(window / down)) | 1);
  cv::boxFilter(vw, vw, CV_32F, cv::Size(k, k), cv::Point(-1, -1), true, cv::BORDER_REFLECT);
  cv::boxFilter(w, w, CV_32F, cv::Size(k, k), cv::Point(-1, -1), true, cv::BORDER_REFLECT);
  cv::Mat mean;
  cv::divide(vw, cv::max(w, 1e-6), mean);
  fb.copyTo(mean, w < min_support);
  if (down > 1) cv::resize(mean, mean, value.size(), 0, 0, cv::INTER_LINEAR);
  return mean;
}

cv::Mat Square(int k) { return cv::getStructuringElement(cv::MORPH_RECT, cv::Size(k, k)); }

// Drops 8-connected components of a 0/255 mask smaller than `min_area` pixels.
void DropSmallCv(cv::Mat& m, double min_area) {
  if (min_area <= 1) return;
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(m, labels, stats, centroids, 8, CV_32S);
  std::vector<std::uint8_t> keep(n, 255);
  keep[0] = 0;
  bool any = false;
  for (int i = 1; i < n; ++i) {
    if (stats.at<int>(i, cv::CC_STAT_AREA) < min_area) {
      keep[i] = 0;
      any = true;
    }
  }
  if (!any) return;
  for (int y = 0; y < m.rows; ++y) {
    const int* l = labels.ptr<int>(y);
    std::uint8_t* row = m.ptr<std::uint8_t>(y);
    for (int x = 0; x < m.cols; ++x) row[x] = keep[l[x]];
  }
}

// A full-size image/mask with `part` copied into `box` (zero elsewhere).
GreyImage Embed(const cv::Mat& part, const cv::Rect& box, int width, int height) {
  GreyImage g;
  g.width = width;
  g.height = height;
  g.data.assign(static_cast<std::size_t>(width) * height, 0.0f);
  cv::Mat v(height, width, CV_32F, g.data.data());
  part.copyTo(v(box));
  return g;
}
Mask EmbedMask(const cv::Mat& part, const cv::Rect& box, int width, int height) {
  Mask m = MakeMask(width, height);
  cv::Mat v = View(m);
  cv::Mat p01;
  cv::min(part, 1, p01);
  p01.copyTo(v(box));
  return m;
}

// Fractions: `inner` pixels 1, pixels of `band` (and not inner) `estimate`, the rest 0. The
// estimate is NOT clamped to [0, 1] (only to [-1, 2] against outliers): a pure panel pixel in
// the band reads 0 ± its texture's error, and clamping that to 0 would add half the error's
// mean absolute value to every such pixel; unclamped the errors cancel in the sums.
cv::Mat BandFraction(const cv::Mat& estimate, const cv::Mat& inner, const cv::Mat& band) {
  cv::Mat f(estimate.size(), CV_32F, cv::Scalar(0));
  cv::Mat e = cv::min(cv::max(estimate, -1.0), 2.0);
  e.copyTo(f, band);
  f.setTo(1.0f, inner);
  return f;
}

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
  const double gw = o.groove_width_px > 0
                        ? o.groove_width_px
                        : o.groove_width_mm / o.ball_radius_mm * ball.radius_px;
  if (gw < 1.5) {
    return absl::FailedPreconditionError(absl::StrFormat(
        "grooves are %.2f px wide in this image: too small to inspect (need >= 1.5 px)", gw));
  }
  const cv::Rect box = WorkBox(ball, before.width, before.height, 2);
  if (box.width < 8 || box.height < 8) {
    return absl::FailedPreconditionError("the inspected region of the ball is too small");
  }
  const cv::Mat B = View(before)(box);
  const cv::Mat ballm = cv::Mat(before.height, before.width, CV_8U,
                                const_cast<std::uint8_t*>(ball.ball.data.data()))(box) != 0;
  const cv::Mat roim = cv::Mat(before.height, before.width, CV_8U,
                               const_cast<std::uint8_t*>(ball.roi.data.data()))(box) != 0;

  // 1. A smooth panel envelope: grey closing wider than a groove, at reduced resolution (outside
  //    the ball the ball's median, so the closing does not see the dark background).
  std::vector<float> inside = Sample(B, ballm, 5);
  if (inside.size() < 64) {
    return absl::FailedPreconditionError("the inspected region of the ball is too small");
  }
  const float fill = static_cast<float>(Median(inside));
  cv::Mat work = B.clone();
  work.setTo(fill, ~ballm);
  const double kernel = o.background_kernel_factor * gw;
  const int f = std::max(1, static_cast<int>(kernel / 12.0));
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
  cv::Mat ratio;
  cv::divide(B, cv::max(envelope, 1e-4), ratio);
  std::vector<float> samples = Sample(ratio, roim, 2);
  if (samples.size() < 64) {
    return absl::FailedPreconditionError("the inspected region of the ball is too small");
  }
  for (float& r : samples) r = std::min(r, 1.5f);
  const double t0 = OtsuThreshold(samples, 0.0, 1.5);
  std::vector<float> low, high;
  for (float r : samples) (r < t0 ? low : high).push_back(r);
  GrooveSegmentation out;
  out.width_px = gw;
  if (low.size() < 16) {  // no grooves seen
    out.mask = MakeMask(before.width, before.height);
    out.fraction = Embed(cv::Mat::zeros(box.size(), CV_32F), box, before.width, before.height);
    out.panel = Embed(envelope, box, before.width, before.height);
    out.floor = out.panel;
    return out;
  }
  const double groove_ratio = Median(low);
  const double tau = 0.5 * (groove_ratio + Median(high));
  out.groove_ratio = groove_ratio;
  cv::Mat m0 = (ratio < tau) & ballm;
  DropSmallCv(m0, o.min_component_factor * gw * gw);
  // 3. Local levels from that mask: the panel's mean over panel pixels (2 px clear of the mask)
  //    in a box wider than a groove, the groove's over interior pixels in a small box.
  const cv::Mat panel_px = ballm & ~[&] {
    cv::Mat d;
    cv::dilate(m0, d, Square(5));
    return d;
  }();
  cv::Mat interior;
  cv::erode(m0, interior, Square(3));
  const int down_p = std::max(1, static_cast<int>(std::lround(gw / 5)));
  const int down_g = std::max(1, static_cast<int>(std::lround(gw / 20)));
  const cv::Mat P = MaskedBoxMean(B, panel_px, o.panel_window_factor * gw, down_p, envelope);
  const cv::Mat G_fallback = P * groove_ratio;
  const cv::Mat G = MaskedBoxMean(B, interior, std::max(3.0, o.groove_window_factor * gw), down_g,
                                  G_fallback, 0.05);
  // 4. Groove where more than half of the pixel is groove: darker than the midpoint.
  cv::Mat mid = 0.5 * (P + G);
  cv::Mat m = (B < mid) & ballm;
  DropSmallCv(m, o.min_component_factor * gw * gw);
  // 5. Sub-pixel fraction along the boundary.
  cv::Mat est;
  cv::divide(P - B, cv::max(P - G, 1e-3), est);
  cv::Mat inner, outer;
  cv::erode(m, inner, Square(3));
  cv::dilate(m, outer, Square(3));
  cv::Mat band = outer & ~inner & roim;
  cv::Mat frac = BandFraction(est, inner & roim, band);
  m &= roim;
  out.mask = EmbedMask(m, box, before.width, before.height);
  out.fraction = Embed(frac, box, before.width, before.height);
  out.panel = Embed(P, box, before.width, before.height);
  out.floor = Embed(G, box, before.width, before.height);
  return out;
}

absl::StatusOr<InkSegmentation> SegmentInk(const GreyImage& before, const GreyImage& after,
                                           const Mask& valid, const BallRegion& ball,
                                           const GrooveSegmentation& grooves,
                                           const InkOptions& o) {
  if (absl::Status s = o.Validate(); !s.ok()) return s;
  const int w = before.width, h = before.height;
  const std::size_t n = before.data.size();
  if (after.width != w || after.height != h || valid.width != w || valid.height != h ||
      ball.roi.width != w || ball.roi.height != h || grooves.mask.width != w ||
      grooves.mask.height != h || grooves.fraction.data.size() != n ||
      grooves.panel.data.size() != n || grooves.floor.data.size() != n) {
    return absl::InvalidArgumentError(
        "before, after, valid, ball and groove images differ in size");
  }
  const double gw = std::max(grooves.width_px, 1.5);
  const cv::Rect box = WorkBox(ball, w, h, 2);
  const cv::Mat B = View(before)(box), A = View(after)(box);
  const cv::Mat P = View(grooves.panel)(box), G = View(grooves.floor)(box);
  const cv::Mat g = View(grooves.fraction)(box);
  const cv::Mat cmp =
      (cv::Mat(h, w, CV_8U, const_cast<std::uint8_t*>(ball.roi.data.data()))(box) != 0) &
      (cv::Mat(h, w, CV_8U, const_cast<std::uint8_t*>(valid.data.data()))(box) != 0);
  InkSegmentation out;
  out.mask = MakeMask(w, h);
  out.fraction = Embed(cv::Mat::zeros(box.size(), CV_32F), box, w, h);
  out.covered = out.fraction;
  // Robust global brightness match on panel pixels: gain from the median ratio, then least
  // squares on the pixels that agree with it (the unchanged ones).
  const cv::Mat panel_cmp = cmp & (g == 0) & (B > 0.02f);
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
  cv::Mat An = (A - offset) * (1.0 / gain);
  cv::Mat ratio;
  cv::divide(An, cv::max(B, 1e-3), ratio);
  cv::Mat sure = (ratio < o.sure_ink_ratio) & cmp;
  const int sure_n = cv::countNonZero(sure), cmp_n = cv::countNonZero(cmp);
  if (sure_n < std::max<double>(16, o.min_ink_fraction * cmp_n)) return out;
  // A smooth local gain on unchanged panel pixels (clipping, shading that changed a little with
  // the camera's motion).
  cv::Mat near_ink;
  cv::dilate(sure, near_ink, Square(std::max(3, static_cast<int>(gw) | 1)));
  const cv::Mat unchanged = panel_cmp & (ratio > 0.8) & (ratio < 1.25) & ~near_ink;
  const int down = std::max(1, static_cast<int>(std::lround(gw / 5)));
  const cv::Mat ones(box.size(), CV_32F, cv::Scalar(1));
  const cv::Mat mean_a = MaskedBoxMean(An, unchanged, 4 * gw, down, An);
  const cv::Mat mean_b = MaskedBoxMean(B, unchanged, 4 * gw, down, An);
  cv::Mat local;
  cv::divide(mean_a, cv::max(mean_b, 1e-3), local);
  local.setTo(1.0, (local < 0.5) | (local > 2.0));
  {
    double lo = 1, hi = 1;
    cv::minMaxLoc(local, &lo, &hi, nullptr, nullptr, cmp);
    out.stats.local_gain_min = lo;
    out.stats.local_gain_max = hi;
  }
  cv::divide(An, local, An);
  // The ink's level, locally (a highlight on the ink), from the surely inked interior pixels.
  cv::Mat sure_inner;
  cv::erode(sure, sure_inner, Square(3));
  std::vector<float> sv = Sample(An, sure_inner, 2);
  if (sv.size() < 16) sv = Sample(An, sure, 1);
  const double ink_level = Median(sv);
  out.stats.ink_level = ink_level;
  const cv::Mat I = MaskedBoxMean(An, sure_inner, o.ink_window_factor * gw, down,
                                  cv::Mat(box.size(), CV_32F, cv::Scalar(ink_level)));
  // The inked fraction b: ink covers the groove part of a pixel (fraction g) first, then the
  // panel part: Δ = min(b, g)·(G − I) + max(b − g, 0)·(P − I).
  //    The interpolating warp spread the after image's edges over about two pixels while the
  //    before image's stayed sharp, so the change and the groove's share are compared summed
  //    over 3 × 3 pixels (a sum the spreading keeps).
  cv::Mat delta = B - An;
  const cv::Mat GI = cv::max(G - I, 0.02), PI = cv::max(P - I, 0.02);
  // The physical groove fraction (the band's estimates can leave [0, 1], see BandFraction).
  const cv::Mat gc = cv::min(cv::max(g, 0.0), 1.0);
  cv::Mat cap = gc.mul(GI), gs;
  cv::boxFilter(delta, delta, CV_32F, cv::Size(3, 3));
  cv::boxFilter(cap, cap, CV_32F, cv::Size(3, 3));
  cv::boxFilter(gc, gs, CV_32F, cv::Size(3, 3));
  cv::Mat b, b2;
  cv::divide(delta, GI, b);
  cv::divide(delta - cap, PI, b2);
  b2 += gs;
  b2.copyTo(b, delta > cap);
  cv::Mat m = (b > 0.5) & cmp;
  DropSmallCv(m, o.min_component_factor * gw * gw);
  cv::Mat inner, outer;
  cv::erode(m, inner, Square(3));
  cv::dilate(m, outer, Square(2 * o.edge_band_px + 1));
  const cv::Mat band = outer & ~inner & cmp;
  const cv::Mat frac = BandFraction(b, inner & cmp, band);
  // The covered part: g · c where the pixel carries ink, c = the share of its groove part the
  // ink darkened, with the tolerance (see InkOptions::covered_tolerance).
  cv::Mat c;
  cv::divide(delta, cv::max(cap * (1.0 - o.covered_tolerance), 1e-4), c);
  c = cv::min(cv::max(c, 0.0), 1.0);
  cv::Mat covered = g.mul(c);  // g may be slightly < 0 or > 1 on the band (see BandFraction)
  covered.setTo(0.0f, frac <= 0);
  out.mask = EmbedMask(m, box, w, h);
  out.fraction = Embed(frac, box, w, h);
  out.covered = Embed(covered, box, w, h);
  return out;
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
