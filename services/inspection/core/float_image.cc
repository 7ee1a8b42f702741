#include "services/inspection/core/float_image.h"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace inkcell::inspection {
namespace {

// One term of a separable resampling: output index `d` takes `w` × input index `s`.
struct Tap {
  int d, s;
  float w;
};

// Area weights along one axis (OpenCV's computeResizeAreaTab): output pixel d covers the input
// interval [d·scale, (d + 1)·scale), cut at the input's end; each input pixel weighs its share.
std::vector<Tap> AreaTaps(int in, int out) {
  const double scale = static_cast<double>(in) / out;
  std::vector<Tap> taps;
  taps.reserve(static_cast<std::size_t>(in) * 2);
  for (int d = 0; d < out; ++d) {
    const double f1 = d * scale, f2 = f1 + scale;
    const double cell = std::min(scale, in - f1);
    int s2 = std::min(static_cast<int>(std::floor(f2)), in - 1);
    const int s1 = std::min(static_cast<int>(std::ceil(f1)), s2);
    if (s1 - f1 > 1e-3) taps.push_back({d, s1 - 1, static_cast<float>((s1 - f1) / cell)});
    for (int s = s1; s < s2; ++s) taps.push_back({d, s, static_cast<float>(1.0 / cell)});
    if (f2 - s2 > 1e-3) {
      taps.push_back({d, s2, static_cast<float>(std::min(std::min(f2 - s2, 1.0), cell) / cell)});
    }
  }
  return taps;
}

// Enlarging weights along one axis (OpenCV's INTER_AREA when enlarging): output pixel d takes
// input pixel floor(d·scale) whole until the output pixel reaches the next input pixel.
std::vector<Tap> LinearAreaTaps(int in, int out) {
  const double inv_scale = static_cast<double>(out) / in, scale = 1.0 / inv_scale;
  std::vector<Tap> taps;
  taps.reserve(static_cast<std::size_t>(out) * 2);
  for (int d = 0; d < out; ++d) {
    int s = static_cast<int>(std::floor(d * scale));
    float f = static_cast<float>((d + 1) - (s + 1) * inv_scale);
    f = f <= 0 ? 0.f : f - std::floor(f);
    if (s < 0) f = 0, s = 0;
    if (s >= in - 1) f = 0, s = in - 1;
    taps.push_back({d, s, 1.f - f});
    taps.push_back({d, std::min(s + 1, in - 1), f});
  }
  return taps;
}

}  // namespace

FloatImage ResizeArea(const FloatImage& img, int out_w, int out_h) {
  FloatImage out(std::max(out_w, 1), std::max(out_h, 1), img.channels);
  if (img.width < 1 || img.height < 1) return out;
  if (out.width == img.width && out.height == img.height) return img;
  // Both axes shrink (or keep): area means; otherwise OpenCV takes the enlarging weights for both.
  const bool area = img.width >= out.width && img.height >= out.height;
  const std::vector<Tap> tx =
      area ? AreaTaps(img.width, out.width) : LinearAreaTaps(img.width, out.width);
  const std::vector<Tap> ty =
      area ? AreaTaps(img.height, out.height) : LinearAreaTaps(img.height, out.height);
  const int c = img.channels;
  const std::size_t out_row = static_cast<std::size_t>(out.width) * c;
  std::vector<float> h(out_row);  // one input row resampled along x
  // Input rows in order, each resampled along x once and added to every output row it weighs in.
  std::vector<float> acc(out_row * out.height, 0.0f);
  int last_row = -1;
  for (const Tap& t : ty) {
    if (t.w == 0) continue;
    if (t.s != last_row) {
      std::fill(h.begin(), h.end(), 0.0f);
      const float* src = img.row(t.s);
      if (c == 3) {  // the photos' case, unrolled
        for (const Tap& u : tx) {
          const float* p = src + static_cast<std::size_t>(u.s) * 3;
          float* q = h.data() + static_cast<std::size_t>(u.d) * 3;
          q[0] += u.w * p[0], q[1] += u.w * p[1], q[2] += u.w * p[2];
        }
      } else {
        for (const Tap& u : tx) {
          const float* p = src + static_cast<std::size_t>(u.s) * c;
          float* q = h.data() + static_cast<std::size_t>(u.d) * c;
          for (int j = 0; j < c; ++j) q[j] += u.w * p[j];
        }
      }
      last_row = t.s;
    }
    float* a = acc.data() + static_cast<std::size_t>(t.d) * out_row;
    for (std::size_t j = 0; j < out_row; ++j) a[j] += t.w * h[j];
  }
  out.data = std::move(acc);
  return out;
}

void BlurGaussian(FloatImage* img, double sigma) {
  if (!(sigma > 0) || img->width < 1 || img->height < 1) return;
  // OpenCV's kernel for float images: cvRound(σ·4·2 + 1) | 1 taps, exp(−x²/2σ²) normalised.
  const int n = static_cast<int>(std::lround(sigma * 8 + 1)) | 1;
  std::vector<double> kd(n);
  double sum = 0;
  for (int i = 0; i < n; ++i) {
    const double x = i - (n - 1) * 0.5;
    kd[i] = std::exp(-0.5 / (sigma * sigma) * x * x);
    sum += kd[i];
  }
  std::vector<float> k(n);
  for (int i = 0; i < n; ++i) k[i] = static_cast<float>(kd[i] / sum);
  const int r = n / 2, c = img->channels, w = img->width, hgt = img->height;
  const std::size_t row_len = static_cast<std::size_t>(w) * c;
  FloatImage tmp(w, hgt, c);
  std::vector<float> padded(static_cast<std::size_t>(w + 2 * r) * c);
  for (int y = 0; y < hgt; ++y) {  // along x, edge pixels repeated
    const float* src = img->row(y);
    for (int x = -r; x < w + r; ++x) {
      const float* p = src + static_cast<std::size_t>(std::clamp(x, 0, w - 1)) * c;
      std::copy(p, p + c, padded.data() + static_cast<std::size_t>(x + r) * c);
    }
    float* dst = tmp.row(y);
    for (std::size_t j = 0; j < row_len; ++j) {
      float s = 0;
      for (int i = 0; i < n; ++i) s += k[i] * padded[j + static_cast<std::size_t>(i) * c];
      dst[j] = s;
    }
  }
  std::vector<float> line(row_len);
  for (int y = 0; y < hgt; ++y) {  // along y
    std::fill(line.begin(), line.end(), 0.0f);
    for (int i = 0; i < n; ++i) {
      const float* src = tmp.row(std::clamp(y + i - r, 0, hgt - 1));
      for (std::size_t j = 0; j < row_len; ++j) line[j] += k[i] * src[j];
    }
    std::copy(line.begin(), line.end(), img->row(y));
  }
}

void BlurStreak(FloatImage* img, double length_px, double angle_deg) {
  if (!(length_px > 0) || img->width < 1 || img->height < 1) return;
  const int half = static_cast<int>(std::ceil(0.5 * length_px));
  const int side = 2 * half + 1;
  std::vector<double> kernel(static_cast<std::size_t>(side) * side, 0.0);
  const double a = angle_deg * std::numbers::pi / 180.0;
  const double hx = 0.5 * length_px * std::cos(a), hy = 0.5 * length_px * std::sin(a);
  const int samples = static_cast<int>(std::ceil(16 * length_px)) + 1;
  for (int i = 0; i < samples; ++i) {
    const double t = samples == 1 ? 0.0 : -1.0 + 2.0 * i / (samples - 1);
    const double x = half + t * hx, y = half + t * hy;
    const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
    const double fx = x - x0, fy = y - y0;
    for (int dy = 0; dy < 2; ++dy) {
      for (int dx = 0; dx < 2; ++dx) {
        const int xx = x0 + dx, yy = y0 + dy;
        if (xx < 0 || yy < 0 || xx >= side || yy >= side) continue;
        kernel[static_cast<std::size_t>(yy) * side + xx] += (dx ? fx : 1 - fx) * (dy ? fy : 1 - fy);
      }
    }
  }
  double sum = 0;
  for (double v : kernel) sum += v;
  struct KernelTap {
    int dx, dy;
    float w;
  };
  std::vector<KernelTap> taps;
  for (int y = 0; y < side; ++y) {
    for (int x = 0; x < side; ++x) {
      const double v = kernel[static_cast<std::size_t>(y) * side + x];
      if (v > 0) taps.push_back({x - half, y - half, static_cast<float>(v / sum)});
    }
  }
  const int c = img->channels, w = img->width, h = img->height;
  FloatImage out(w, h, c);
  for (int y = 0; y < h; ++y) {
    float* dst = out.row(y);
    for (const KernelTap& t : taps) {
      const float* src = img->row(std::clamp(y + t.dy, 0, h - 1));
      for (int x = 0; x < w; ++x) {
        const float* p = src + static_cast<std::size_t>(std::clamp(x + t.dx, 0, w - 1)) * c;
        float* q = dst + static_cast<std::size_t>(x) * c;
        for (int j = 0; j < c; ++j) q[j] += t.w * p[j];
      }
    }
  }
  img->data = std::move(out.data);
}

}  // namespace inkcell::inspection
