// One of the few translation units that include OpenCV (imgproc, video, features2d, calib3d).
#include "services/inspection/core/registration.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <iterator>
#include <numbers>
#include <optional>
#include <utility>
#include <vector>

#include "Eigen/Cholesky"
#include "Eigen/Geometry"
#include "Eigen/LU"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "opencv2/calib3d.hpp"
#include "opencv2/core.hpp"
#include "opencv2/features2d.hpp"
#include "opencv2/imgproc.hpp"
#include "opencv2/video/tracking.hpp"
#include "services/inspection/core/cv_view.h"
#include "services/inspection/core/disc_morphology.h"

namespace inkcell::inspection {
namespace {

using internal::View;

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
  const cv::TermCriteria fine(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, o.fine_iterations,
                              o.epsilon);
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

// Bilinear sample of a CV_32F image at (x, y); false outside [0, cols − 1] × [0, rows − 1].
bool Sample(const cv::Mat& m, double x, double y, float* v) {
  if (!(x >= 0 && y >= 0 && x < m.cols - 1 && y < m.rows - 1)) return false;
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const float fx = static_cast<float>(x - x0), fy = static_cast<float>(y - y0);
  const float* r0 = m.ptr<float>(y0) + x0;
  const float* r1 = m.ptr<float>(y0 + 1) + x0;
  const float top = r0[0] + fx * (r0[1] - r0[0]), bottom = r1[0] + fx * (r1[1] - r1[0]);
  *v = top + fy * (bottom - top);
  return true;
}

// A pixel of the before image that the sparse refinement fits: normalized coordinates (see
// RefineSparse), brightness, and the geometric part of its Jacobian (before-image gradient times
// the derivative of the warp at the identity, in normalized coordinates).
struct FitPixel {
  float x, y;  // level pixels
  float u, v;  // normalized
  float t;     // before brightness
  float jg[8];
};

struct SparseFit {
  bool ok = false;
  Eigen::Matrix3d H;
  double correlation = -1;
  int pixels = 0;
};

// Brightness above which a before pixel shows the ball, not the dark background.
constexpr float kBallLevel = 0.1f;
// With the balls' regions: the share of a ball's pixels left unclipped (see RegisterImages).
constexpr double kClipQuantile = 0.85;

// Refines H (before level pixels → after level pixels) by robust inverse-compositional
// Gauss-Newton on a sparse set of before pixels: in each cell of a grid over the ball, the pixel
// with the strongest gradient that lies on the ball (at least 2 px from the background) and is not
// marked in `excluded` (before-frame mask `shift` levels coarser; may be empty). The model is
//   after(H x) = (g0 + g1 u + g2 v) · before(x) + c
// in coordinates (u, v) normalized to the image centre and half-width, with the gain field and
// offset fitted along with H; residuals are weighted by Huber (first iteration) then Tukey
// weights scaled by the residuals' median absolute deviation, so changes the mask missed (ink,
// highlights) do not pull the fit.
// `region` (empty, or a CV_8U mask of this level): the ball's pixels, instead of the brightness
// test.
SparseFit RefineSparse(const cv::Mat& b, const cv::Mat& a, const Eigen::Matrix3d& H0,
                       const cv::Mat& region, const cv::Mat& excluded, int shift, double gain,
                       const RegistrationOptions& o) {
  SparseFit fit;
  const int w = b.cols, h = b.rows, m = 2;  // margin: the gradient and the ball test
  auto candidate = [&](int x, int y) {
    if (!region.empty()) {
      if (region.at<std::uint8_t>(y, x) == 0 || region.at<std::uint8_t>(y - m, x) == 0 ||
          region.at<std::uint8_t>(y + m, x) == 0 || region.at<std::uint8_t>(y, x - m) == 0 ||
          region.at<std::uint8_t>(y, x + m) == 0) {
        return false;
      }
    } else {
      const float* r = b.ptr<float>(y);
      if (!(r[x] > kBallLevel && r[x - m] > kBallLevel && r[x + m] > kBallLevel &&
            b.at<float>(y - m, x) > kBallLevel && b.at<float>(y + m, x) > kBallLevel)) {
        return false;
      }
    }
    if (excluded.empty()) return true;
    // Coarse pixel i is fine pixel 2^shift · i.
    const int half = (1 << shift) >> 1;
    const int cx = std::min((x + half) >> shift, excluded.cols - 1),
              cy = std::min((y + half) >> shift, excluded.rows - 1);
    return excluded.at<std::uint8_t>(cy, cx) == 0;
  };
  std::int64_t n = 0;
  for (int y = m; y < h - m; y += 2) {
    for (int x = m; x < w - m; x += 2) n += candidate(x, y);
  }
  n *= 4;
  if (n < 200) return fit;
  const int cell = std::clamp(
      static_cast<int>(std::ceil(std::sqrt(static_cast<double>(n) / o.refine_pixels))), 1, 64);
  const double cu = 0.5 * (w - 1), cv0 = 0.5 * (h - 1), s = 0.5 * w;
  std::vector<FitPixel> px;
  px.reserve(static_cast<std::size_t>(n / (cell * cell)) + 64);
  for (int y0 = m; y0 < h - m; y0 += cell) {
    for (int x0 = m; x0 < w - m; x0 += cell) {
      float best = 0;
      int bx = -1, by = -1;
      for (int y = y0; y < std::min(y0 + cell, h - m); ++y) {
        const float* r = b.ptr<float>(y);
        const float* up = b.ptr<float>(y - 1);
        const float* down = b.ptr<float>(y + 1);
        for (int x = x0; x < std::min(x0 + cell, w - m); ++x) {
          const float gx = r[x + 1] - r[x - 1], gy = down[x] - up[x];
          const float g2 = gx * gx + gy * gy;
          if (g2 > best && candidate(x, y)) {
            best = g2;
            bx = x;
            by = y;
          }
        }
      }
      if (bx < 0) continue;
      FitPixel p;
      p.x = static_cast<float>(bx);
      p.y = static_cast<float>(by);
      p.u = static_cast<float>((bx - cu) / s);
      p.v = static_cast<float>((by - cv0) / s);
      p.t = b.at<float>(by, bx);
      // Gradient in normalized units (central differences are 2 px wide: × s / 2).
      const float gx =
          0.5f * static_cast<float>(s) * (b.at<float>(by, bx + 1) - b.at<float>(by, bx - 1));
      const float gy =
          0.5f * static_cast<float>(s) * (b.at<float>(by + 1, bx) - b.at<float>(by - 1, bx));
      const float gr = gx * p.u + gy * p.v;
      const float jg[8] = {gx * p.u, gx * p.v, gx, gy * p.u, gy * p.v, gy, -p.u * gr, -p.v * gr};
      std::copy(jg, jg + 8, p.jg);
      px.push_back(p);
    }
  }
  if (px.size() < 200) return fit;

  constexpr int kP = 12;  // 8 homography + 3 gain field + 1 offset
  using Vec = Eigen::Matrix<double, kP, 1>;
  using Mat = Eigen::Matrix<double, kP, kP>;
  Eigen::Matrix3d N = Eigen::Matrix3d::Identity();  // level pixels → normalized
  N(0, 0) = N(1, 1) = 1 / s;
  N(0, 2) = -cu / s;
  N(1, 2) = -cv0 / s;
  const Eigen::Matrix3d Ninv = N.inverse();
  Eigen::Matrix3d H = H0;
  double g0 = gain, g1 = 0, g2 = 0, c = 0;
  std::vector<float> e(px.size()), ae;
  std::vector<char> in(px.size());
  auto residuals = [&] {
    int k = 0;
    for (std::size_t i = 0; i < px.size(); ++i) {
      const FitPixel& p = px[i];
      const Eigen::Vector3d q = H * Eigen::Vector3d(p.x, p.y, 1);
      float va;
      in[i] = q.z() > 0 && Sample(a, q.x() / q.z(), q.y() / q.z(), &va);
      if (!in[i]) continue;
      e[i] = va - static_cast<float>((g0 + g1 * p.u + g2 * p.v) * p.t + c);
      ++k;
    }
    return k;
  };
  for (int it = 0; it < o.refine_iterations; ++it) {
    if (residuals() < 200) return fit;
    ae.clear();
    for (std::size_t i = 0; i < px.size(); ++i) {
      if (in[i]) ae.push_back(std::abs(e[i]));
    }
    std::nth_element(ae.begin(), ae.begin() + ae.size() / 2, ae.end());
    const double sigma = std::max(1.4826 * ae[ae.size() / 2], 1e-4);
    const double k = it == 0 ? 1.345 * sigma : 4.685 * sigma;
    Mat A = Mat::Zero();
    Vec rhs = Vec::Zero();
    for (std::size_t i = 0; i < px.size(); ++i) {
      if (!in[i]) continue;
      const double r = e[i], ar = std::abs(r);
      double wt;
      if (it == 0) {
        wt = ar <= k ? 1.0 : k / ar;
      } else {
        if (ar >= k) continue;
        const double q = 1 - (r / k) * (r / k);
        wt = q * q;
      }
      const FitPixel& p = px[i];
      const double gl = g0 + g1 * p.u + g2 * p.v;
      double J[kP];
      for (int j = 0; j < 8; ++j) J[j] = gl * p.jg[j];
      J[8] = p.t;
      J[9] = p.t * p.u;
      J[10] = p.t * p.v;
      J[11] = 1;
      for (int j = 0; j < kP; ++j) {
        const double wj = wt * J[j];
        rhs[j] += wj * r;
        for (int l = j; l < kP; ++l) A(j, l) += wj * J[l];
      }
    }
    A.triangularView<Eigen::StrictlyLower>() = A.transpose();
    const Vec d = A.ldlt().solve(rhs);
    if (!d.allFinite()) return fit;
    Eigen::Matrix3d D;
    D << 1 + d[0], d[1], d[2], d[3], 1 + d[4], d[5], d[6], d[7], 1;
    const Eigen::Matrix3d step = Ninv * D.inverse() * N;
    H = H * step;
    H /= H(2, 2);
    g0 += d[8];
    g1 += d[9];
    g2 += d[10];
    c += d[11];
    // Converged when the step moves no corner of the image by more than 0.005 px.
    double moved = 0;
    for (const auto& [x, y] : {std::pair{0, 0}, {w - 1, 0}, {0, h - 1}, {w - 1, h - 1}}) {
      const Eigen::Vector3d q = step * Eigen::Vector3d(x, y, 1);
      moved = std::max(moved, (q.hnormalized() - Eigen::Vector2d(x, y)).norm());
    }
    if (moved < 0.005) break;
  }
  if (!H.allFinite()) return fit;
  // Plausibility: the refinement corrects ECC's estimate by a few pixels at most (where it
  // fitted: the region's box, else the image).
  const cv::Rect fitted = region.empty() ? cv::Rect(0, 0, w, h) : cv::boundingRect(region);
  for (const auto& [x, y] : {std::pair{fitted.x, fitted.y},
                             {fitted.br().x - 1, fitted.y},
                             {fitted.x, fitted.br().y - 1},
                             {fitted.br().x - 1, fitted.br().y - 1}}) {
    const Eigen::Vector3d p(x, y, 1), q1 = H * p, q0 = H0 * p;
    if (!((q1.hnormalized() - q0.hnormalized()).norm() < 8)) return fit;
  }
  // The correlation coefficient of before and registered after over the fitted pixels.
  double st = 0, sa = 0, stt = 0, saa = 0, sta = 0;
  int k = 0;
  for (const FitPixel& p : px) {
    const Eigen::Vector3d q = H * Eigen::Vector3d(p.x, p.y, 1);
    float va;
    if (!(q.z() > 0 && Sample(a, q.x() / q.z(), q.y() / q.z(), &va))) continue;
    st += p.t;
    sa += va;
    stt += p.t * p.t;
    saa += static_cast<double>(va) * va;
    sta += p.t * va;
    ++k;
  }
  if (k < 200) return fit;
  const double vt = stt - st * st / k, va = saa - sa * sa / k;
  fit.correlation = vt > 0 && va > 0 ? (sta - st * sa / k) / std::sqrt(vt * va) : 0;
  fit.H = H;
  fit.pixels = static_cast<int>(px.size());
  fit.ok = true;
  return fit;
}

}  // namespace

absl::Status RegistrationOptions::Validate() const {
  if (coarse_width_px < 32) {
    return absl::InvalidArgumentError(absl::StrCat("coarse_width_px ", coarse_width_px, " < 32"));
  }
  if (finest_width_px < coarse_width_px) {
    return absl::InvalidArgumentError(
        absl::StrCat("finest_width_px ", finest_width_px, " < coarse_width_px ", coarse_width_px));
  }
  if (refine_width_px != 0 && refine_width_px < finest_width_px) {
    return absl::InvalidArgumentError(absl::StrCat("refine_width_px ", refine_width_px,
                                                   " is neither 0 nor ≥ finest_width_px ",
                                                   finest_width_px));
  }
  if (refine_pixels < 200 || refine_pixels > 10000000) {
    return absl::InvalidArgumentError(
        absl::StrCat("refine_pixels ", refine_pixels, " not in [200, 10000000]"));
  }
  if (refine_iterations < 1 || refine_iterations > 1000) {
    return absl::InvalidArgumentError(
        absl::StrCat("refine_iterations ", refine_iterations, " not in [1, 1000]"));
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
                                            const RegistrationOptions& o,
                                            const RegistrationRegions& regions) {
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
  for (const Mask* m : {regions.before, regions.after}) {
    if (m != nullptr && (m->width != before.width || m->height != before.height ||
                         m->data.size() != before.data.size())) {
      return absl::InvalidArgumentError(absl::StrCat("registration region is ", m->width, " x ",
                                                     m->height, ", images are ", before.width,
                                                     " x ", before.height));
    }
  }
  Registration r;
  if (!o.enabled) return r;

  // Pyramids: level 0 is full resolution. With the balls' regions, each image outside its ball
  // (grown by a margin that keeps the outline) is the median of the backdrop just around it: the
  // backdrop's texture is gone and each outline stays where its ball is.
  auto margin_of = [](const Mask& m) {
    const double r = std::sqrt(static_cast<double>(CountSet(m)) / std::numbers::pi);
    return std::max(2, static_cast<int>(std::lround(0.03 * r)));
  };
  auto filled = [&](const GreyImage& g, const Mask* m) {
    if (m == nullptr) return View(g);
    const int k = margin_of(*m);
    const Mask keep = DilateDisc(*m, k), ring = DilateDisc(*m, 2 * k);
    // Every set pixel of the three masks lies in the ring's bounding rows and columns; the loops
    // below visit only those, in the same order (every third pixel of the image, row-major).
    const int w = g.width;
    int bx0 = w, bx1 = -1, by0 = g.height, by1 = -1;
    for (int y = 0; y < g.height; ++y) {
      const std::uint8_t* row = ring.data.data() + static_cast<std::size_t>(y) * w;
      const std::uint8_t* first = std::find(row, row + w, 1);
      if (first == row + w) continue;
      const std::uint8_t* last =
          std::find(std::make_reverse_iterator(row + w), std::make_reverse_iterator(row), 1)
              .base() -
          1;
      bx0 = std::min(bx0, static_cast<int>(first - row));
      bx1 = std::max(bx1, static_cast<int>(last - row));
      by0 = std::min(by0, y);
      by1 = y;
    }
    // Each third pixel in the box: the first x of row y with (y·w + x) ≡ 0 (mod 3), then by 3.
    auto every_third = [&](auto&& visit) {
      for (int y = by0; y <= by1; ++y) {
        const std::size_t row = static_cast<std::size_t>(y) * w;
        for (std::size_t i = row + bx0 + (3 - (row + bx0) % 3) % 3; i <= row + bx1; i += 3) {
          visit(i);
        }
      }
    };
    std::vector<float> around;
    every_third([&](std::size_t i) {
      if (ring.data[i] && !keep.data[i]) around.push_back(g.data[i]);
    });
    float fill = 0;
    if (!around.empty()) {
      std::nth_element(around.begin(), around.begin() + around.size() / 2, around.end());
      fill = around[around.size() / 2];
    }
    // The ball's brightest pixels are clipped to its kClipQuantile level: an ink brighter than
    // the panels (white) would invert the grooves' contrast, which pulls the correlation; clipped
    // it only hides them, as a dark ink does.
    std::vector<float> on_ball;
    every_third([&](std::size_t i) {
      if (m->data[i]) on_ball.push_back(g.data[i]);
    });
    float clip = 1e30f;
    if (!on_ball.empty()) {
      auto at = on_ball.begin() + static_cast<std::ptrdiff_t>(kClipQuantile * (on_ball.size() - 1));
      std::nth_element(on_ball.begin(), at, on_ball.end());
      clip = *at;
    }
    cv::Mat out(g.height, g.width, CV_32F, cv::Scalar(fill));
    for (int y = by0; y <= by1; ++y) {
      float* q = out.ptr<float>(y);
      const std::size_t row = static_cast<std::size_t>(y) * w;
      for (int x = bx0; x <= bx1; ++x) {
        if (keep.data[row + x]) q[x] = std::min(g.data[row + x], clip);
      }
    }
    return out;
  };
  std::vector<cv::Mat> pb{filled(before, regions.before)}, pa{filled(after, regions.after)};
  while (pb.back().cols > o.coarse_width_px && pb.back().rows > 16) {
    cv::Mat nb, na;
    cv::pyrDown(pb.back(), nb);
    cv::pyrDown(pa.back(), na);
    pb.push_back(nb);
    pa.push_back(na);
  }
  const int top = static_cast<int>(pb.size()) - 1;
  // The before region at every level (the refinement's pixels): a coarse pixel is in it when all it
  // averages is (pyrDown of the 0/1 mask, kept where ≥ 0.99).
  std::vector<cv::Mat> masks;
  if (regions.before != nullptr) {
    // The ball less the margin (its edge pixels mix in the backdrop).
    Mask inner = ErodeDisc(*regions.before, margin_of(*regions.before));
    cv::Mat level;
    View(inner).convertTo(level, CV_32F);  // 0/1
    for (int l = 0; l <= top; ++l) {
      if (l > 0) {
        cv::Mat next;
        cv::pyrDown(level, next, pb[l].size());
        level = next;
      }
      masks.push_back(level >= 0.99f);
    }
  }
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
    // Start 2: ORB features one level below ECC's finest (where there are enough of them),
    // refined by ECC at its finest level.
    const int fl = std::max(finest - 1, 0);
    if (std::optional<Eigen::Matrix3d> Hf = FeatureStart(pb[fl], pa[fl]); Hf) {
      EccRun run2 = RunEcc(hb, ha, finest, finest, ScaleH(*Hf, std::pow(2.0, fl - finest)), o);
      if (accept(run2) || (run2.ok && run2.correlation > run.correlation)) {
        run = run2;
        r.method = "features+ecc";
      }
    }
  }
  if (!accept(run)) {
    if (!run.ok) {
      return absl::FailedPreconditionError(absl::StrCat("registration failed: ", run.error,
                                                        " (the images may not show the same "
                                                        "ball from the same camera)"));
    }
    return absl::FailedPreconditionError(absl::StrFormat(
        "registration failed: ECC correlation %.3f (residual %.3f) below the minimum %.3f, "
        "scale %.3f",
        run.correlation, 1 - run.correlation, o.min_correlation, ScaleOf(run.H)));
  }
  // The refinement levels: below ECC's finest, down to the first at most refine_width_px wide.
  int refine_to = finest;
  if (o.refine_width_px > 0) {
    while (refine_to > 0 && pb[refine_to - 1].cols <= o.refine_width_px) --refine_to;
  }
  r.levels = top - finest + 1;
  r.finest_level = finest;
  if (refine_to < finest) {
    // The ink is a change the fit would try to explain by motion: find it with ECC's estimate at
    // its finest level (pixels much darker after than before, relative to the median gain,
    // widened by a pixel there) and leave it out. The median gain also starts the fit.
    const int l = finest;
    const cv::Mat W = ToCv(ScaleH(run.H, std::pow(2.0, -l)));
    cv::Mat aw;
    cv::warpPerspective(pa[l], aw, W, pb[l].size(), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP,
                        cv::BORDER_CONSTANT, 0);
    std::vector<float> q;
    for (int y = 0; y < aw.rows; y += 2) {
      const float* b = pb[l].ptr<float>(y);
      const float* a = aw.ptr<float>(y);
      for (int x = 0; x < aw.cols; x += 2) {
        const bool on_ball =
            masks.empty() ? b[x] > kBallLevel : masks[l].at<std::uint8_t>(y, x) != 0;
        if (on_ball && b[x] > 1e-3f && a[x] > 0) q.push_back(a[x] / b[x]);
      }
    }
    float gain = 1;
    if (q.size() > 100) {
      std::nth_element(q.begin(), q.begin() + q.size() / 2, q.end());
      gain = q[q.size() / 2];
    }
    // The fit also keeps a pixel of this level away from the ball's silhouette: the background
    // does not brighten with the ball, which would look like a change of scale.
    const cv::Mat box3 = cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3));
    cv::Mat ball;
    cv::erode(masks.empty() ? pb[l] > kBallLevel : masks[l], ball, box3);
    cv::Mat excluded = ball == 0;
    if (o.mask_changes) {
      // Only on the ball (the background carries no ink, and its noise is not a change). Ink
      // of any colour: much darker or much brighter than the gain predicts.
      cv::Mat changed =
          ((aw < 0.75f * gain * pb[l]) | (aw > 1.33f * gain * pb[l])) & (ball != 0) & (aw > 0.0f);
      cv::dilate(changed, changed, box3);
      r.masked_px = cv::countNonZero(changed);
      excluded |= changed;
    }
    // Coarse to fine; should a level fail, the estimate of the level above it stands.
    for (int k = finest - 1; k >= refine_to; --k) {
      const double f = std::pow(2.0, k);
      const SparseFit fit =
          RefineSparse(pb[k], pa[k], ScaleH(run.H, 1 / f), masks.empty() ? cv::Mat() : masks[k],
                       excluded, finest - k, gain, o);
      if (!fit.ok) break;
      run.H = ScaleH(fit.H, f);
      run.correlation = fit.correlation;
      r.refine_px = fit.pixels;
      r.levels = top - k + 1;
      r.finest_level = k;
    }
  }
  r.H_after_before = run.H;
  r.correlation = run.correlation;
  r.residual = 1 - run.correlation;
  const Eigen::Vector3d c(0.5 * (before.width - 1), 0.5 * (before.height - 1), 1);
  const Eigen::Vector3d m = run.H * c;
  r.shift_x_px = m.x() / m.z() - c.x();
  r.shift_y_px = m.y() / m.z() - c.y();
  r.rotation_deg =
      std::atan2(run.H(1, 0) - run.H(0, 1), run.H(0, 0) + run.H(1, 1)) * 180.0 / std::numbers::pi;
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

Photo WarpPhotoToBefore(const Photo& after, const Registration& reg, const PixelBox* box) {
  Photo out = MakePhoto(after.width, after.height, after.channels, after.bit_depth);
  const int type = CV_MAKETYPE(after.bit_depth == 16 ? CV_16U : CV_8U, after.channels);
  const cv::Mat src(after.height, after.width, type, const_cast<std::uint8_t*>(after.data.data()));
  const cv::Rect all(0, 0, out.width, out.height);
  const cv::Rect rect =
      box == nullptr ? all : cv::Rect(box->x0, box->y0, box->width, box->height) & all;
  if (rect.empty()) return out;
  cv::Mat dst = cv::Mat(out.height, out.width, type, out.data.data())(rect);
  cv::warpPerspective(src, dst, ToCv(ForCrop(reg.H_after_before, rect.tl())), dst.size(),
                      cv::INTER_LINEAR | cv::WARP_INVERSE_MAP, cv::BORDER_CONSTANT, 0);
  return out;
}

}  // namespace inkcell::inspection
