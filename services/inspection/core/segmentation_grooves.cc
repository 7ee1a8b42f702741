// SegmentGrooves: the grooves of the before image, with their sub-pixel fraction and the local
// panel and groove levels (segmentation.h).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "opencv2/core.hpp"
#include "opencv2/imgproc.hpp"
#include "services/inspection/core/segmentation.h"
#include "services/inspection/core/segmentation_internal.h"

namespace inkcell::inspection {
namespace {

using segmentation_internal::BoxMeansScratch;
using segmentation_internal::DropSmallCv;
using segmentation_internal::MaskedBoxMeans;
using segmentation_internal::Median;
using segmentation_internal::Sample;
using segmentation_internal::Square;
using segmentation_internal::View;
using segmentation_internal::WorkBox;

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
  BoxMeansScratch scratch;  // for both levels
  MaskedBoxMeans(B, cv::Mat(), panel_px, o.panel_window_factor * gw, down_p, envelope, &P, nullptr,
                 scratch);
  out.floor = GreyImage{box.width, box.height, std::vector<float>(nb)};
  cv::Mat G = View(out.floor);
  MaskedBoxMeans(B, cv::Mat(), interior, std::max(3.0, o.groove_window_factor * gw), down_g, P, &G,
                 nullptr, scratch, 0.05, groove_ratio);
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

}  // namespace inkcell::inspection
