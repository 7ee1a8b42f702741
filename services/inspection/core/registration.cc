// One of the few translation units that include OpenCV (imgproc, video, features2d, calib3d).
#include "services/inspection/core/registration.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <optional>
#include <vector>

#include "Eigen/LU"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "opencv2/calib3d.hpp"
#include "opencv2/core.hpp"
#include "opencv2/features2d.hpp"
#include "opencv2/imgproc.hpp"
#include "opencv2/video/tracking.hpp"

namespace inkcell::inspection {
namespace {

cv::Mat View(const GreyImage& g) {
  return cv::Mat(g.height, g.width, CV_32F, const_cast<float*>(g.data.data()));
}

cv::Mat ToCv(const Eigen::Matrix3d& H) {
  cv::Mat m(3, 3, CV_32F);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m.at<float>(r, c) = static_cast<float>(H(r, c) / H(2, 2));
  return m;
}

Eigen::Matrix3d FromCv(const cv::Mat& m) {
  cv::Mat d;
  m.convertTo(d, CV_64F);
  Eigen::Matrix3d H;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) H(r, c) = d.at<double>(r, c);
  return H / H(2, 2);
}

// H for a cropped destination: crop pixel p is pixel p + origin of the full image.
Eigen::Matrix3d ForCrop(const Eigen::Matrix3d& H, const cv::Point& origin) {
  Eigen::Matrix3d T = Eigen::Matrix3d::Identity();
  T(0, 2) = origin.x;
  T(1, 2) = origin.y;
  return H * T;
}

// Pixel coordinates of level l+1 are half those of level l (pyrDown keeps the even pixels).
Eigen::Matrix3d ScaleH(const Eigen::Matrix3d& H, double s) {
  const Eigen::Matrix3d S = Eigen::Vector3d(s, s, 1).asDiagonal();
  return S * H * S.inverse();
}

double ScaleOf(const Eigen::Matrix3d& H) {
  return std::sqrt(std::abs(H.topLeftCorner<2, 2>().determinant()));
}

struct EccRun {
  bool ok = false;
  Eigen::Matrix3d H;
  double correlation = -1;
  std::string error;
};

// ECC from `H0` (at level `top`) down to `finest`; H returned at full resolution.
EccRun RunEcc(const std::vector<cv::Mat>& pb, const std::vector<cv::Mat>& pa, int top, int finest,
              Eigen::Matrix3d H, const RegistrationOptions& o) {
  EccRun run;
  const cv::TermCriteria crit(cv::TermCriteria::COUNT | cv::TermCriteria::EPS,
                              o.iterations_per_level, o.epsilon);
  const cv::TermCriteria fine(cv::TermCriteria::COUNT | cv::TermCriteria::EPS,
                              o.fine_iterations, o.epsilon);
  for (int l = top; l >= finest; --l) {
    cv::Mat W = ToCv(H);
    try {
      run.correlation = cv::findTransformECC(pb[l], pa[l], W, cv::MOTION_HOMOGRAPHY,
                                             l == top ? crit : fine, cv::noArray(), 1);
    } catch (const cv::Exception& e) {
      run.error = absl::StrCat("ECC did not converge at pyramid level ", l);
      return run;
    }
    H = FromCv(W);
    if (!H.allFinite()) {
      run.error = "ECC diverged";
      return run;
    }
    if (l > finest) H = ScaleH(H, 2.0);
  }
  run.H = ScaleH(H, std::pow(2.0, finest));
  run.ok = true;
  return run;
}

std::optional<Eigen::Matrix3d> FeatureStart(const cv::Mat& b, const cv::Mat& a) {
  cv::Mat b8, a8;
  b.convertTo(b8, CV_8U, 255.0);
  a.convertTo(a8, CV_8U, 255.0);
  cv::Ptr<cv::ORB> orb = cv::ORB::create(1500);
  std::vector<cv::KeyPoint> kb, ka;
  cv::Mat db, da;
  orb->detectAndCompute(b8, cv::noArray(), kb, db);
  orb->detectAndCompute(a8, cv::noArray(), ka, da);
  if (db.empty() || da.empty()) return std::nullopt;
  cv::BFMatcher matcher(cv::NORM_HAMMING);
  std::vector<std::vector<cv::DMatch>> knn;
  matcher.knnMatch(db, da, knn, 2);
  std::vector<cv::Point2f> pb, pa;
  for (const auto& m : knn) {
    if (m.size() == 2 && m[0].distance < 0.8f * m[1].distance) {
      pb.push_back(kb[m[0].queryIdx].pt);
      pa.push_back(ka[m[0].trainIdx].pt);
    }
  }
  if (pb.size() < 12) return std::nullopt;
  cv::Mat H = cv::findHomography(pb, pa, cv::RANSAC, 3.0);
  if (H.empty()) return std::nullopt;
  return FromCv(H);
}

}  // namespace

absl::Status RegistrationOptions::Validate() const {
  if (coarse_width_px < 32) {
    return absl::InvalidArgumentError(absl::StrCat("coarse_width_px ", coarse_width_px, " < 32"));
  }
  if (finest_width_px < coarse_width_px) {
    return absl::InvalidArgumentError(absl::StrCat("finest_width_px ", finest_width_px,
                                                   " < coarse_width_px ", coarse_width_px));
  }
  if (fine_iterations < 1 || fine_iterations > 1000) {
    return absl::InvalidArgumentError(
        absl::StrCat("fine_iterations ", fine_iterations, " not in [1, 1000]"));
  }
  if (!(highpass_sigma_px >= 0 && highpass_sigma_px <= 50)) {
    return absl::InvalidArgumentError(
        absl::StrCat("highpass_sigma_px ", highpass_sigma_px, " not in [0, 50]"));
  }
  if (iterations_per_level < 1 || iterations_per_level > 1000) {
    return absl::InvalidArgumentError(
        absl::StrCat("iterations_per_level ", iterations_per_level, " not in [1, 1000]"));
  }
  if (!(epsilon > 0 && epsilon < 1)) {
    return absl::InvalidArgumentError(absl::StrCat("epsilon ", epsilon, " not in (0, 1)"));
  }
  if (!(min_correlation >= 0 && min_correlation < 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("min_correlation ", min_correlation, " not in [0, 1)"));
  }
  if (!(max_scale_change > 1 && max_scale_change < 10)) {
    return absl::InvalidArgumentError(
        absl::StrCat("max_scale_change ", max_scale_change, " not in (1, 10)"));
  }
  return absl::OkStatus();
}

absl::StatusOr<Registration> RegisterImages(const GreyImage& before, const GreyImage& after,
                                            const RegistrationOptions& o) {
  if (absl::Status s = o.Validate(); !s.ok()) return s;
  if (before.width < 8 || before.height < 8 ||
      before.data.size() != static_cast<std::size_t>(before.width) * before.height) {
    return absl::InvalidArgumentError("before image is empty or inconsistent");
  }
  if (after.width != before.width || after.height != before.height ||
      after.data.size() != before.data.size()) {
    return absl::InvalidArgumentError(absl::StrCat("after image is ", after.width, " x ",
                                                   after.height, ", before image is ", before.width,
                                                   " x ", before.height, ": sizes must match"));
  }
  Registration r;
  if (!o.enabled) return r;

  // Pyramids: level 0 is full resolution.
  std::vector<cv::Mat> pb{View(before)}, pa{View(after)};
  while (pb.back().cols > o.coarse_width_px && pb.back().rows > 16) {
    cv::Mat nb, na;
    cv::pyrDown(pb.back(), nb);
    cv::pyrDown(pa.back(), na);
    pb.push_back(nb);
    pa.push_back(na);
  }
  const int top = static_cast<int>(pb.size()) - 1;
  int finest = 0;
  while (finest < top && pb[finest].cols > o.finest_width_px) ++finest;
  // High-passed copies of the levels ECC uses (the phase correlation and the change mask below
  // keep the plain levels).
  std::vector<cv::Mat> hb = pb, ha = pa;
  if (o.highpass_sigma_px > 0) {
    for (int l = finest; l <= top; ++l) {
      cv::Mat blur;
      cv::GaussianBlur(pb[l], blur, cv::Size(0, 0), o.highpass_sigma_px);
      hb[l] = pb[l] - blur;
      cv::GaussianBlur(pa[l], blur, cv::Size(0, 0), o.highpass_sigma_px);
      ha[l] = pa[l] - blur;
    }
  }

  // Start 1: phase correlation of the top level (translation).
  cv::Mat win;
  cv::createHanningWindow(win, pb[top].size(), CV_32F);
  const cv::Point2d shift = cv::phaseCorrelate(pb[top], pa[top], win);
  Eigen::Matrix3d H0 = Eigen::Matrix3d::Identity();
  H0(0, 2) = shift.x;
  H0(1, 2) = shift.y;
  auto accept = [&](const EccRun& run) {
    if (!run.ok || run.correlation < o.min_correlation) return false;
    const double s = ScaleOf(run.H);
    return s < o.max_scale_change && s > 1.0 / o.max_scale_change;
  };
  EccRun run = RunEcc(hb, ha, top, finest, H0, o);
  r.method = "ecc";
  if (!accept(run) && o.feature_fallback) {
    // Start 2: ORB features at the finest ECC level, refined by ECC from one level above it.
    const int fl = std::min(finest + 1, top);
    if (std::optional<Eigen::Matrix3d> Hf = FeatureStart(pb[fl], pa[fl]); Hf) {
      EccRun run2 = RunEcc(hb, ha, fl, finest, *Hf, o);
      if (accept(run2) || (run2.ok && run2.correlation > run.correlation)) {
        run = run2;
        r.method = "features+ecc";
      }
    }
  }
  if (!accept(run)) {
    if (!run.ok) {
      return absl::FailedPreconditionError(
          absl::StrCat("registration failed: ", run.error, " (the images may not show the same "
                       "ball from the same camera)"));
    }
    return absl::FailedPreconditionError(absl::StrFormat(
        "registration failed: ECC correlation %.3f (residual %.3f) below the minimum %.3f, "
        "scale %.3f", run.correlation, 1 - run.correlation, o.min_correlation, ScaleOf(run.H)));
  }
  if (o.mask_changes) {
    // The ink is a change ECC would try to explain by motion: find it with the first estimate
    // (pixels much darker after than before, widened by 2 px), leave it out, and refine once
    // more at the finest level.
    const int l = finest;
    const double f = std::pow(2.0, l);
    cv::Mat W = ToCv(ScaleH(run.H, 1.0 / f));
    cv::Mat aw;
    cv::warpPerspective(pa[l], aw, W, pb[l].size(), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP,
                        cv::BORDER_CONSTANT, 0);
    std::vector<float> q;
    for (int y = 0; y < aw.rows; y += 2) {
      const float* b = pb[l].ptr<float>(y);
      const float* a = aw.ptr<float>(y);
      for (int x = 0; x < aw.cols; x += 2) {
        if (b[x] > 0.1f && a[x] > 0) q.push_back(a[x] / b[x]);
      }
    }
    if (q.size() > 100) {
      std::nth_element(q.begin(), q.begin() + q.size() / 2, q.end());
      const float gain = q[q.size() / 2];
      // Only on the ball (the background carries no ink, and its noise is not a change).
      cv::Mat changed = (aw < 0.75f * gain * pb[l]) & (pb[l] > 0.1f) & (aw > 0.0f);
      cv::dilate(changed, changed, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(5, 5)));
      cv::Mat changed_after;
      cv::warpPerspective(changed, changed_after, W, pa[l].size(), cv::INTER_NEAREST,
                          cv::BORDER_CONSTANT, 0);
      const cv::Mat keep = changed_after == 0;
      const cv::TermCriteria crit(cv::TermCriteria::COUNT | cv::TermCriteria::EPS,
                                  o.fine_iterations, o.epsilon);
      try {
        const double c = cv::findTransformECC(hb[l], ha[l], W, cv::MOTION_HOMOGRAPHY, crit, keep, 1);
        const Eigen::Matrix3d H2 = ScaleH(FromCv(W), f);
        if (H2.allFinite() && c >= o.min_correlation) {
          run.H = H2;
          run.correlation = c;
          r.masked_px = cv::countNonZero(changed);
        }
      } catch (const cv::Exception&) {
        // Keep the unmasked estimate.
      }
    }
  }
  r.H_after_before = run.H;
  r.correlation = run.correlation;
  r.residual = 1 - run.correlation;
  r.levels = top - finest + 1;
  r.finest_level = finest;
  const Eigen::Vector3d c(0.5 * (before.width - 1), 0.5 * (before.height - 1), 1);
  const Eigen::Vector3d m = run.H * c;
  r.shift_x_px = m.x() / m.z() - c.x();
  r.shift_y_px = m.y() / m.z() - c.y();
  r.rotation_deg = std::atan2(run.H(1, 0) - run.H(0, 1), run.H(0, 0) + run.H(1, 1)) * 180.0 /
                   std::numbers::pi;
  r.scale = ScaleOf(run.H);
  return r;
}

GreyImage WarpToBefore(const GreyImage& after, const Registration& reg, Mask* valid,
                       const PixelBox* box) {
  GreyImage out;
  out.width = after.width;
  out.height = after.height;
  out.data.assign(after.data.size(), 0.0f);
  const cv::Rect all(0, 0, out.width, out.height);
  const cv::Rect rect =
      box == nullptr ? all : cv::Rect(box->x0, box->y0, box->width, box->height) & all;
  if (valid != nullptr) *valid = MakeMask(out.width, out.height);
  if (rect.empty()) return out;
  cv::Mat dst = cv::Mat(out.height, out.width, CV_32F, out.data.data())(rect);
  cv::warpPerspective(View(after), dst, ToCv(ForCrop(reg.H_after_before, rect.tl())), dst.size(),
                      cv::INTER_LINEAR | cv::WARP_INVERSE_MAP, cv::BORDER_CONSTANT, 0);
  if (valid != nullptr) {
    // The nearest-neighbour warp of an all-ones image, eroded by one pixel of margin (bilinear
    // samples at the very edge mix in the border); computed on the box grown by that pixel so
    // the erosion sees what lies around the box, then cut to the box.
    const cv::Mat ones(after.height, after.width, CV_8U, cv::Scalar(1));
    const cv::Rect grown = cv::Rect(rect.x - 1, rect.y - 1, rect.width + 2, rect.height + 2) & all;
    cv::Mat vg;
    cv::warpPerspective(ones, vg, ToCv(ForCrop(reg.H_after_before, grown.tl())), grown.size(),
                        cv::INTER_NEAREST | cv::WARP_INVERSE_MAP, cv::BORDER_CONSTANT, 0);
    cv::erode(vg, vg, cv::Mat());
    cv::Mat v(out.height, out.width, CV_8U, valid->data.data());
    vg(cv::Rect(rect.tl() - grown.tl(), rect.size())).copyTo(v(rect));
  }
  return out;
}

Photo WarpPhotoToBefore(const Photo& after, const Registration& reg) {
  Photo out = MakePhoto(after.width, after.height, after.channels, after.bit_depth);
  const int type = CV_MAKETYPE(after.bit_depth == 16 ? CV_16U : CV_8U, after.channels);
  const cv::Mat src(after.height, after.width, type, const_cast<std::uint8_t*>(after.data.data()));
  cv::Mat dst(out.height, out.width, type, out.data.data());
  cv::warpPerspective(src, dst, ToCv(reg.H_after_before), dst.size(),
                      cv::INTER_LINEAR | cv::WARP_INVERSE_MAP, cv::BORDER_CONSTANT, 0);
  return out;
}

}  // namespace inkcell::inspection
