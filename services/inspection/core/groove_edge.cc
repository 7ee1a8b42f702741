#include "services/inspection/core/groove_edge.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <vector>

#include "absl/strings/str_cat.h"

namespace inkcell::inspection {
namespace {

constexpr int kDirections = 32;
// No groove is wider than this, mm (a chord longer than 4 times it is not looked for).
constexpr double kMaxGrooveMm = 20;

// Pixels within `r` (Chebyshev) of a pixel with fraction > 0: a separable box dilation.
std::vector<std::uint8_t> Near(const GreyImage& g, int r) {
  const int w = g.width, h = g.height;
  std::vector<std::uint8_t> rows(g.data.size(), 0), out(g.data.size(), 0);
  std::vector<int> prefix(static_cast<std::size_t>(std::max(w, h)) + 1);
  for (int y = 0; y < h; ++y) {
    prefix[0] = 0;
    for (int x = 0; x < w; ++x) prefix[x + 1] = prefix[x] + (g.at(x, y) > 0 ? 1 : 0);
    for (int x = 0; x < w; ++x) {
      rows[static_cast<std::size_t>(y) * w + x] =
          prefix[std::min(w, x + r + 1)] - prefix[std::max(0, x - r)] > 0;
    }
  }
  for (int x = 0; x < w; ++x) {
    prefix[0] = 0;
    for (int y = 0; y < h; ++y)
      prefix[y + 1] = prefix[y] + rows[static_cast<std::size_t>(y) * w + x];
    for (int y = 0; y < h; ++y) {
      out[static_cast<std::size_t>(y) * w + x] =
          prefix[std::min(h, y + r + 1)] - prefix[std::max(0, y - r)] > 0;
    }
  }
  return out;
}

// `g` blurred by a Gaussian of σ = 0.8 px (5 taps, separable, 0 outside): a pixel-stepped edge
// (a mask's, or the segmentation's with sub-pixel values only next to it) becomes a smooth ramp
// about the same sub-pixel position, with the same area. The widening below reads it: on a
// stepped edge the largest of its bilinear reads catches the steps' corners and moves the edge
// ~0.15 px too far.
GreyImage Smooth(const GreyImage& g) {
  constexpr double kSigma = 0.8;
  double k[5], sum = 0;
  for (int i = 0; i < 5; ++i) sum += k[i] = std::exp(-0.5 * (i - 2) * (i - 2) / (kSigma * kSigma));
  for (double& v : k) v /= sum;
  const int w = g.width, h = g.height;
  GreyImage tmp = g, out = g;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      double a = 0;
      for (int i = -2; i <= 2; ++i) {
        if (x + i >= 0 && x + i < w) a += k[i + 2] * g.at(x + i, y);
      }
      tmp.data[static_cast<std::size_t>(y) * w + x] = static_cast<float>(a);
    }
  }
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      double a = 0;
      for (int i = -2; i <= 2; ++i) {
        if (y + i >= 0 && y + i < h) a += k[i + 2] * tmp.at(x, y + i);
      }
      out.data[static_cast<std::size_t>(y) * w + x] = static_cast<float>(a);
    }
  }
  return out;
}

// The widening of WidenOnBall: `smooth` (Smooth(original)) widened, read only near the pixels
// where `original` has groove.
GreyImage Widen(const GreyImage& original, const GreyImage& smooth, const PixelBox& box,
                const BallProjection& p, double per_side_mm) {
  GreyImage out = smooth;
  const int reach = static_cast<int>(std::ceil(per_side_mm * p.centre_scale())) + 3;
  const std::vector<std::uint8_t> near = Near(original, reach);
  double cs[kDirections], sn[kDirections];
  for (int k = 0; k < kDirections; ++k) {
    cs[k] = std::cos(2 * std::numbers::pi * k / kDirections);
    sn[k] = std::sin(2 * std::numbers::pi * k / kDirections);
  }
  for (int y = 0; y < original.height; ++y) {
    for (int x = 0; x < original.width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * original.width + x;
      if (!near[i] || smooth.data[i] >= 1) continue;
      double st, sr, ux, uy;
      if (!p.Scales(x + box.x0, y + box.y0, &st, &sr, &ux, &uy)) continue;
      const double a = per_side_mm * st, b = per_side_mm * sr;
      float best = smooth.data[i];
      for (int k = 0; k < kDirections && best < 1; ++k) {
        // A point of the disc's image: b along the radial direction, a across it.
        const double ox = b * cs[k] * ux - a * sn[k] * uy, oy = b * cs[k] * uy + a * sn[k] * ux;
        best = std::max(best, Bilinear(smooth, x - ox, y - oy));
      }
      out.data[i] = std::min(best, 1.0f);
    }
  }
  return out;
}

}  // namespace

absl::StatusOr<BallProjection> BallProjection::FromOutline(double centre_x_px, double centre_y_px,
                                                           double radius_px, double focal_px,
                                                           double radius_mm) {
  if (!(std::isfinite(centre_x_px) && std::isfinite(centre_y_px) && radius_px > 0 &&
        std::isfinite(focal_px) && focal_px > radius_px && radius_mm > 0 &&
        std::isfinite(radius_mm))) {
    return absl::InvalidArgumentError(absl::StrCat(
        "ball projection: need 0 < outline radius (", radius_px, " px) < focal length (", focal_px,
        " px) and a ball radius > 0 (", radius_mm, " mm)"));
  }
  // The outline is the cone tangent to the ball: tan α = radius_px / f, sin α = R / D.
  const double alpha = std::atan(radius_px / focal_px);
  return BallProjection(centre_x_px, centre_y_px, focal_px, radius_mm, radius_mm / std::sin(alpha));
}

bool BallProjection::Scales(double x, double y, double* tangential, double* radial, double* ux,
                            double* uy) const {
  const double vx = x - cx_, vy = y - cy_;
  const double rho = std::hypot(vx, vy);
  *ux = rho > 1e-9 ? vx / rho : 1.0;
  *uy = rho > 1e-9 ? vy / rho : 0.0;
  // The ray through the pixel meets the ball (centre on the axis at depth D) at depth z.
  const double n = std::sqrt(rho * rho + focal_px_ * focal_px_);
  const double dz = focal_px_ / n;
  const double b = distance_mm_ * dz;
  const double disc = b * b - (distance_mm_ * distance_mm_ - radius_mm_ * radius_mm_);
  if (disc < 0) return false;
  const double z = (b - std::sqrt(disc)) * dz;
  const double cos_theta = (distance_mm_ - z) / radius_mm_;
  *tangential = focal_px_ / z;
  *radial = focal_px_ * std::max(distance_mm_ * cos_theta - radius_mm_, 0.0) / (z * z);
  return *radial > 0;
}

GreyImage WidenOnBall(const GreyImage& fraction, const PixelBox& box, const BallProjection& p,
                      double per_side_mm) {
  if (!(per_side_mm > 0) || fraction.data.empty()) return fraction;
  return Widen(fraction, Smooth(fraction), box, p, per_side_mm);
}

absl::StatusOr<GrooveWidth> GrooveWidthOnBall(const GreyImage& fraction, const PixelBox& box,
                                              const Mask& inspected, const BallProjection& p) {
  if (inspected.width != fraction.width || inspected.height != fraction.height) {
    return absl::InvalidArgumentError("groove width on the ball: mask and fraction sizes differ");
  }
  // From every edge pixel, the chord across the groove along the fraction's gradient, between
  // the two places where it crosses 1/2 (bilinear reads, quarter-pixel steps, the last step
  // interpolated), in mm on the ball through the scales along it. Crossings and junctions give
  // long chords, stray blobs short ones: the median is the grooves' width.
  const GreyImage smooth = Smooth(fraction);
  const double max_px = 4 * kMaxGrooveMm * p.centre_scale();
  constexpr double kStep = 0.25;
  std::vector<double> widths;
  for (int y = 1; y + 1 < fraction.height; ++y) {
    for (int x = 1; x + 1 < fraction.width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * fraction.width + x;
      // Edge pixels by the smoothed fraction: a mask without sub-pixel values has them too.
      const float g = smooth.data[i];
      if (!inspected.data[i] || !(g > 0.2f && g < 0.8f)) continue;
      double nx = smooth.at(x + 1, y) - smooth.at(x - 1, y),
             ny = smooth.at(x, y + 1) - smooth.at(x, y - 1);
      const double len = std::hypot(nx, ny);
      if (len < 1e-3) continue;
      nx /= len, ny /= len;  // into the groove
      // The near crossing: back from the pixel until the fraction is below 1/2.
      auto at = [&](double t) { return double{Bilinear(fraction, x + t * nx, y + t * ny)}; };
      auto crossing = [&](double t0, double step) -> double {
        // From t0 (one side of 1/2) by `step` until the other side; NaN if not within max_px.
        const bool above = at(t0) >= 0.5;
        for (double t = t0; std::abs(t - t0) < max_px; t += step) {
          const double a = at(t), b = at(t + step);
          if ((a >= 0.5) == above && (b >= 0.5) != above) return t + step * (a - 0.5) / (a - b);
        }
        return std::nan("");
      };
      const double near = at(0) >= 0.5 ? crossing(0, -kStep) : crossing(0, kStep);
      if (!std::isfinite(near)) continue;
      const double far = crossing(near + 0.5 * kStep, kStep);
      if (!std::isfinite(far)) continue;
      const double mx = x + 0.5 * (near + far) * nx, my = y + 0.5 * (near + far) * ny;
      double st, sr, ux, uy;
      if (!p.Scales(mx + box.x0, my + box.y0, &st, &sr, &ux, &uy)) continue;
      const double nr = nx * ux + ny * uy, nt = -nx * uy + ny * ux;
      widths.push_back((far - near) / std::sqrt(sr * sr * nr * nr + st * st * nt * nt));
    }
  }
  if (widths.size() < 50) {
    return absl::FailedPreconditionError(
        absl::StrCat("too little groove edge to measure its width on the ball (", widths.size(),
                     " chords, need 50)"));
  }
  std::sort(widths.begin(), widths.end());
  GrooveWidth w;
  w.median_mm = widths[widths.size() / 2];
  w.quartile1_mm = widths[widths.size() / 4];
  w.quartile3_mm = widths[3 * widths.size() / 4];
  w.chords = widths.size();
  return w;
}

}  // namespace inkcell::inspection
