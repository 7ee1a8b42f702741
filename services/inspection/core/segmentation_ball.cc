// FindBall: the ball by its outline, whatever the backdrop (segmentation.h). The outline is where
// the image changes most across a circle of the expected size, in any colour channel and either
// direction (a dark ball on a light backdrop, a light one on a dark backdrop, or a grey one on a
// textured cloth): a centre vote along the edge gradients at a reduced resolution, a radius from
// the edges' distances, then a robust sub-pixel circle fit to the strongest edge along radial
// profiles at full resolution, which leaves out rays where a holder hides the rim.
#include <algorithm>
#include <cmath>
#include <numbers>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "opencv2/core.hpp"
#include "opencv2/imgproc.hpp"
#include "services/inspection/core/refusal.h"
#include "services/inspection/core/segmentation.h"
#include "services/inspection/core/segmentation_internal.h"

namespace inkcell::inspection {
namespace {

constexpr double kBallPi = std::numbers::pi;

// The photo as CV_32FC(channels) in [0, 1].
cv::Mat PhotoAsFloat(const Photo& p) {
  const int type = CV_MAKETYPE(p.bit_depth == 16 ? CV_16U : CV_8U, p.channels);
  const cv::Mat view(p.height, p.width, type, const_cast<std::uint8_t*>(p.data.data()));
  cv::Mat f;
  view.convertTo(f, CV_MAKETYPE(CV_32F, p.channels), 1.0 / p.max_value());
  return f;
}

// Per pixel, the gradient of the channel that changes most there (CV_32F gx, gy, magnitude).
void StrongestChannelGradient(const cv::Mat& img, cv::Mat* gx, cv::Mat* gy, cv::Mat* mag) {
  std::vector<cv::Mat> ch;
  cv::split(img, ch);
  *gx = cv::Mat::zeros(img.size(), CV_32F);
  *gy = cv::Mat::zeros(img.size(), CV_32F);
  *mag = cv::Mat::zeros(img.size(), CV_32F);
  cv::Mat dx, dy;
  for (const cv::Mat& c : ch) {
    cv::Sobel(c, dx, CV_32F, 1, 0, 3, 0.125);
    cv::Sobel(c, dy, CV_32F, 0, 1, 3, 0.125);
    for (int y = 0; y < img.rows; ++y) {
      const float *px = dx.ptr<float>(y), *py = dy.ptr<float>(y);
      float *ox = gx->ptr<float>(y), *oy = gy->ptr<float>(y), *om = mag->ptr<float>(y);
      for (int x = 0; x < img.cols; ++x) {
        const float m = std::sqrt(px[x] * px[x] + py[x] * py[x]);
        if (m > om[x]) {
          om[x] = m;
          ox[x] = px[x];
          oy[x] = py[x];
        }
      }
    }
  }
}

struct Circle {
  double cx = 0, cy = 0, r = 0;
};

// Least-squares circle through the points (algebraic fit, then Gauss-Newton on the distances).
Circle FitCircle(const std::vector<cv::Point2d>& pts, Circle start) {
  Circle c = start;
  for (int it = 0; it < 10; ++it) {
    cv::Matx33d JtJ = cv::Matx33d::zeros();
    cv::Vec3d Jtr(0, 0, 0);
    for (const cv::Point2d& p : pts) {
      const double dx = p.x - c.cx, dy = p.y - c.cy, d = std::max(std::hypot(dx, dy), 1e-9);
      const cv::Vec3d J(-dx / d, -dy / d, -1);
      const double res = d - c.r;
      JtJ += J * J.t();
      Jtr += J * res;
    }
    cv::Vec3d step;
    if (!cv::solve(JtJ, -Jtr, step, cv::DECOMP_CHOLESKY)) break;
    c.cx += step[0];
    c.cy += step[1];
    c.r += step[2];
    if (cv::norm(step) < 1e-4) break;
  }
  return c;
}

struct RimSample {
  cv::Point2d at;   // the strongest edge along the ray, image pixels
  double peak = 0;  // its gradient (per px, the colour vector's change)
  double step = 0;  // the colour change across it
  double residual = 0;
};

// The smoothed photo over a box of it only, kept between RimSamples calls.
struct NearRim {
  cv::Mat img;   // the full-resolution photo smoothed, over roi
  cv::Rect roi;  // image pixels
};

// The smallest box that holds every sample RimSamples reads for `c` and `window` (and the
// interpolation's neighbours), clipped to the image.
cv::Rect RimBox(const Circle& c, double window, const cv::Size& image) {
  const double reach = c.r + window + 2;
  const int x0 = std::max(0, static_cast<int>(std::floor(c.cx - reach)));
  const int y0 = std::max(0, static_cast<int>(std::floor(c.cy - reach)));
  const int x1 = std::min(image.width, static_cast<int>(std::ceil(c.cx + reach)) + 1);
  const int y1 = std::min(image.height, static_cast<int>(std::ceil(c.cy + reach)) + 1);
  return cv::Rect(x0, y0, std::max(0, x1 - x0), std::max(0, y1 - y0));
}

// `near` smoothed (a Gaussian of σ 0.7 px) over at least RimBox(c, window), with room for the
// circle to move: blurring a box of the photo gives the same values as blurring all of it
// (OpenCV reads the pixels around a box for its border), so only the box is computed.
void EnsureNear(const cv::Mat& full, const Circle& c, double window, NearRim& near) {
  const cv::Rect need = RimBox(c, window, full.size());
  if ((need & near.roi) == need && !near.img.empty()) return;
  near.roi = RimBox(c, window + 0.1 * c.r + 8, full.size());  // holds `need`
  cv::GaussianBlur(full(near.roi), near.img, cv::Size(), 0.7);
}

// Along `rays` rays from the circle's centre, the strongest edge within ±search of its radius,
// found on profiles ±window long sampled every 0.25 px of the (lightly smoothed) full-resolution
// image; the step is the colour change between the profile's ends.
// The smoothed image is `near`, grown from `full` when the circle needs more of it.
std::vector<RimSample> RimSamples(const cv::Mat& full, NearRim& near, const Circle& c, int rays,
                                  double window, double search) {
  EnsureNear(full, c, window, near);
  const cv::Mat& img = near.img;
  const float ox = static_cast<float>(near.roi.x), oy = static_cast<float>(near.roi.y);
  constexpr double kStep = 0.25;
  const int m = 2 * static_cast<int>(std::ceil(window / kStep)) + 1;
  cv::Mat mapx(rays, m, CV_32F), mapy(rays, m, CV_32F);
  for (int i = 0; i < rays; ++i) {
    const double a = 2 * kBallPi * i / rays, ca = std::cos(a), sa = std::sin(a);
    for (int j = 0; j < m; ++j) {
      const double r = c.r - window + j * kStep;
      // The image coordinate as a float, less the box's integer origin: exact, so the samples
      // are those of the whole image.
      mapx.at<float>(i, j) = static_cast<float>(c.cx + r * ca) - ox;
      mapy.at<float>(i, j) = static_cast<float>(c.cy + r * sa) - oy;
    }
  }
  cv::Mat prof;
  cv::remap(img, prof, mapx, mapy, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  const int ch = img.channels();
  const int d = 2;  // derivative over ±2 samples (±0.5 px)
  const int centre = (m - 1) / 2, reach = std::max(1, static_cast<int>(search / kStep));
  std::vector<RimSample> out;
  out.reserve(rays);
  std::vector<double> g(m, 0.0);
  for (int i = 0; i < rays; ++i) {
    const float* row = prof.ptr<float>(i);
    std::fill(g.begin(), g.end(), 0.0);
    for (int j = d; j < m - d; ++j) {
      double s = 0;
      for (int k = 0; k < ch; ++k) {
        const double v = (row[(j + d) * ch + k] - row[(j - d) * ch + k]) / (2 * d * kStep);
        s += v * v;
      }
      g[j] = std::sqrt(s);
    }
    const int lo = std::max(d, centre - reach), hi = std::min(m - d - 1, centre + reach);
    int best = lo;
    for (int j = lo; j <= hi; ++j)
      if (g[j] > g[best]) best = j;
    double off = 0;
    if (best > d && best < m - d - 1) {
      const double a = g[best - 1], b = g[best], cc = g[best + 1];
      const double den = a - 2 * b + cc;
      if (den < 0) off = std::clamp(0.5 * (a - cc) / den, -0.5, 0.5);
    }
    const int j0 = 0, j1 = m - 1;
    double s = 0;
    for (int k = 0; k < ch; ++k) {
      const double v = row[j1 * ch + k] - row[j0 * ch + k];
      s += v * v;
    }
    const double a = 2 * kBallPi * i / rays;
    const double r = c.r - window + (best + off) * kStep;
    out.push_back(RimSample{cv::Point2d(c.cx + r * std::cos(a), c.cy + r * std::sin(a)), g[best],
                            std::sqrt(s), 0});
  }
  return out;
}

}  // namespace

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
  if (!(expected_radius_px >= 0 && expected_radius_px < 1e5)) {
    return absl::InvalidArgumentError(
        absl::StrCat("expected_radius_px ", expected_radius_px, " not in [0, 1e5)"));
  }
  if (!(radius_tolerance > 0.01 && radius_tolerance < 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("radius_tolerance ", radius_tolerance, " not in (0.01, 1)"));
  }
  if (!(min_outline_support > 0.05 && min_outline_support <= 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("min_outline_support ", min_outline_support, " not in (0.05, 1]"));
  }
  return absl::OkStatus();
}

absl::StatusOr<BallRegion> FindBall(const Photo& photo, const BallOptions& o) {
  if (absl::Status s = o.Validate(); !s.ok()) return s;
  if (absl::Status s = photo.Validate(); !s.ok()) return s;
  if (photo.width < 16 || photo.height < 16) {
    return absl::InvalidArgumentError("image too small to find the ball in");
  }
  const cv::Mat full = PhotoAsFloat(photo);
  const int min_side = std::min(photo.width, photo.height);
  // The radii to look for (full-resolution pixels): the camera model's expectation ± the
  // tolerance, or anything from the smallest ball area allowed to half the image.
  double r_lo = std::sqrt(o.min_area_fraction * photo.width * photo.height / kBallPi);
  double r_hi = 0.5 * min_side;
  if (o.expected_radius_px > 0) {
    r_lo = std::max(r_lo, (1 - o.radius_tolerance) * o.expected_radius_px);
    r_hi = (1 + o.radius_tolerance) * o.expected_radius_px;
  }
  if (!(r_hi > r_lo)) {
    return Refuse(Refusal::kBallNotFound,
                  absl::StrFormat("no ball found: the expected radius %.1f px does not fit the "
                                  "%d x %d image",
                                  o.expected_radius_px, photo.width, photo.height));
  }
  // 1. The centre: every strong edge votes along its gradient, both ways, at the radii allowed,
  //    at a resolution where the ball is about 100-200 px across.
  const double scale = std::min(1.0, 240.0 / min_side);
  cv::Mat small;
  if (scale < 1) {
    cv::resize(full, small, cv::Size(), scale, scale, cv::INTER_AREA);
  } else {
    small = full.clone();
  }
  cv::GaussianBlur(small, small, cv::Size(), 1.0);
  cv::Mat gx, gy, mag;
  StrongestChannelGradient(small, &gx, &gy, &mag);
  std::vector<float> mags(mag.begin<float>(), mag.end<float>());
  const double mag_cut = std::max(0.01, static_cast<double>([&] {
                                    auto at = mags.begin() + mags.size() * 9 / 10;
                                    std::nth_element(mags.begin(), at, mags.end());
                                    return *at;
                                  }()));
  const double sr_lo = r_lo * scale, sr_hi = r_hi * scale;
  cv::Mat acc = cv::Mat::zeros(small.size(), CV_32F);
  struct Edge {
    float x, y, ux, uy, m;
  };
  std::vector<Edge> edges;
  for (int y = 1; y < small.rows - 1; ++y) {
    const float *px = gx.ptr<float>(y), *py = gy.ptr<float>(y), *pm = mag.ptr<float>(y);
    for (int x = 1; x < small.cols - 1; ++x) {
      if (pm[x] > mag_cut) {
        edges.push_back(
            {static_cast<float>(x), static_cast<float>(y), px[x] / pm[x], py[x] / pm[x], pm[x]});
      }
    }
  }
  if (edges.size() < 20) {
    return Refuse(Refusal::kBallNotFound, "no ball found: the image has no edges");
  }
  for (const Edge& e : edges) {
    for (int sign = -1; sign <= 1; sign += 2) {
      for (double r = sr_lo; r <= sr_hi; r += 1.0) {
        const int x = static_cast<int>(std::lround(e.x + sign * r * e.ux));
        const int y = static_cast<int>(std::lround(e.y + sign * r * e.uy));
        if (x < 0 || y < 0 || x >= acc.cols || y >= acc.rows) break;
        acc.at<float>(y, x) += e.m;
      }
    }
  }
  cv::GaussianBlur(acc, acc, cv::Size(), 1.5);
  cv::Point peak;
  cv::minMaxLoc(acc, nullptr, nullptr, nullptr, &peak);
  // 2. The radius: the edges facing that centre (gradient along the radius) by distance, per
  //    unit of circumference; the strongest ring in range.
  const int bins = static_cast<int>(std::ceil(sr_hi)) + 2;
  std::vector<double> ring(bins, 0.0);
  for (const Edge& e : edges) {
    const double dx = e.x - peak.x, dy = e.y - peak.y, d = std::hypot(dx, dy);
    if (d < sr_lo - 1 || d > sr_hi + 1 || d < 1) continue;
    const double c = std::abs((dx * e.ux + dy * e.uy) / d);
    if (c < 0.9) continue;
    ring[static_cast<int>(std::lround(d))] += e.m;
  }
  int best_r = -1;
  double best_score = 0;
  for (int r = std::max(1, static_cast<int>(sr_lo)); r < bins - 1; ++r) {
    const double score = (ring[r - 1] + ring[r] + ring[r + 1]) / r;
    if (score > best_score) {
      best_score = score;
      best_r = r;
    }
  }
  if (best_r < 0) {
    return Refuse(Refusal::kBallNotFound,
                  "no ball found: no circular outline of the expected size");
  }
  // 3. Sub-pixel: the strongest edge along radial profiles near that circle, a robust fit.
  NearRim near;
  Circle c{peak.x / scale + 0.5 / scale - 0.5, peak.y / scale + 0.5 / scale - 0.5, best_r / scale};
  const int rays = std::clamp(static_cast<int>(2 * kBallPi * c.r / 3), 90, 720);
  std::vector<RimSample> rim;
  std::vector<cv::Point2d> inliers;
  double window = std::max(4.0, 2.5 / scale);
  for (int pass = 0; pass < 3; ++pass) {
    rim = RimSamples(full, near, c, rays, window, window);
    std::vector<double> res;
    for (RimSample& s : rim) {
      s.residual = std::hypot(s.at.x - c.cx, s.at.y - c.cy) - c.r;
      res.push_back(std::abs(s.residual));
    }
    std::vector<double> sorted = res;
    std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
    const double cut = std::max(0.75, 3 * 1.4826 * sorted[sorted.size() / 2]);
    inliers.clear();
    for (const RimSample& s : rim)
      if (std::abs(s.residual) <= cut) inliers.push_back(s.at);
    if (inliers.size() < 12) break;
    c = FitCircle(inliers, c);
    window = std::max(3.0, std::min(window, 6 * cut));
  }
  // Support: rays whose strongest edge lies on the final circle (a hidden rim, a holder in
  // front, a ball partly out of the picture lose theirs). The step is measured farther out, so
  // that a blurred edge shows its whole height.
  rim = RimSamples(full, near, c, rays, std::max(10.0, 0.05 * c.r), 2.0);
  std::vector<double> peaks, steps;
  int on_circle = 0;
  for (const RimSample& s : rim) {
    if (std::abs(std::hypot(s.at.x - c.cx, s.at.y - c.cy) - c.r) <= 1.0) {
      ++on_circle;
      peaks.push_back(s.peak);
      steps.push_back(s.step);
    }
  }
  const double support = static_cast<double>(on_circle) / rays;
  if (support < o.min_outline_support || !(c.r >= 0.9 * r_lo && c.r <= 1.1 * r_hi)) {
    return Refuse(
        Refusal::kBallNotFound,
        absl::StrFormat("no ball found: the best circular outline (r %.1f px, searched "
                        "%.0f-%.0f px) is visible on %.0f %% of its length (need %.0f %%)",
                        c.r, r_lo, r_hi, 100 * support, 100 * o.min_outline_support));
  }
  auto median = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    return v[v.size() / 2];
  };
  BallRegion r;
  r.centre_x_px = c.cx;
  r.centre_y_px = c.cy;
  r.radius_px = c.r;
  r.roi_radius_px = o.roi_fraction * c.r;
  r.outline_support = support;
  r.outline_contrast = median(steps);
  // A step blurred by a Gaussian of σ peaks at step / (σ √(2π)) (the 0.7 px smoothing above
  // taken out).
  const double sigma_seen =
      r.outline_contrast / (std::sqrt(2 * kBallPi) * std::max(median(peaks), 1e-9));
  r.edge_sigma_px = std::sqrt(std::max(0.0, sigma_seen * sigma_seen - 0.49));
  if (c.cx - r.roi_radius_px < 0 || c.cy - r.roi_radius_px < 0 ||
      c.cx + r.roi_radius_px > photo.width - 1 || c.cy + r.roi_radius_px > photo.height - 1) {
    return Refuse(
        Refusal::kBallOutOfView,
        absl::StrFormat("the inspected disc (centre %.1f, %.1f px, radius %.1f px) leaves "
                        "the %d x %d image",
                        c.cx, c.cy, r.roi_radius_px, photo.width, photo.height));
  }
  r.ball = MakeMask(photo.width, photo.height);
  r.roi = MakeMask(photo.width, photo.height);
  const int x0 = std::max(0, static_cast<int>(std::floor(c.cx - c.r)));
  const int y0 = std::max(0, static_cast<int>(std::floor(c.cy - c.r)));
  const int x1 = std::min(photo.width - 1, static_cast<int>(std::ceil(c.cx + c.r)));
  const int y1 = std::min(photo.height - 1, static_cast<int>(std::ceil(c.cy + c.r)));
  r.box_x0 = x0;
  r.box_y0 = y0;
  r.box_width = x1 - x0 + 1;
  r.box_height = y1 - y0 + 1;
  // The ball's disc and the inspected disc: pixel centres within the radii (as the renderer's
  // truth).
  const double rr = c.r * c.r, qq = r.roi_radius_px * r.roi_radius_px;
  for (int y = y0; y <= y1; ++y) {
    const std::size_t row = static_cast<std::size_t>(y) * photo.width;
    for (int x = x0; x <= x1; ++x) {
      const double d2 = (x - c.cx) * (x - c.cx) + (y - c.cy) * (y - c.cy);
      r.ball.data[row + x] = d2 <= rr;
      r.roi.data[row + x] = d2 <= qq;
    }
  }
  return r;
}

}  // namespace inkcell::inspection
