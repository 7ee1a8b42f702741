#include "services/inspection/core/onnx_window.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

#include "services/inspection/core/float_image.h"

namespace inkcell::inspection {

namespace {

// The window's pixels of the photo as floats in [0, 1], three channels (a grey photo's
// replicated), edge pixels repeated past the image: only the window is converted.
FloatImage WindowRgb(const Photo& photo, const BallWindow& w) {
  FloatImage f(w.side, w.side, 3);
  if (photo.width < 1 || photo.height < 1) return f;
  const int c = photo.channels;
  const bool wide = photo.bit_depth == 16;
  const float scale = 1.0f / static_cast<float>(photo.max_value());
  float lut[256];
  for (int v = 0; v < 256; ++v) lut[v] = static_cast<float>(v) * scale;
  std::vector<int> xs(static_cast<std::size_t>(w.side));
  for (int x = 0; x < w.side; ++x) xs[x] = std::clamp(w.x0 + x, 0, photo.width - 1);
  for (int y = 0; y < w.side; ++y) {
    const std::size_t row =
        static_cast<std::size_t>(std::clamp(w.y0 + y, 0, photo.height - 1)) * photo.width;
    float* dst = f.row(y);
    for (int x = 0; x < w.side; ++x) {
      const std::size_t k = (row + xs[x]) * c;
      for (int j = 0; j < 3; ++j) {
        const std::size_t i = k + (c == 1 ? 0 : j);
        if (wide) {
          std::uint16_t s;
          std::memcpy(&s, photo.data.data() + 2 * i, 2);
          dst[3 * x + j] = static_cast<float>(s) * scale;
        } else {
          dst[3 * x + j] = lut[photo.data[i]];
        }
      }
    }
  }
  return f;
}

}  // namespace

BallWindow WindowAroundBall(double cx, double cy, double r, int pixels, double margin) {
  BallWindow w;
  w.side = std::max(1, static_cast<int>(std::ceil(2 * margin * r)));
  w.x0 = static_cast<int>(std::floor(cx + 0.5 - 0.5 * w.side));
  w.y0 = static_cast<int>(std::floor(cy + 0.5 - 0.5 * w.side));
  w.pixels = pixels;
  return w;
}

std::vector<float> WindowInput(const Photo& photo, const BallWindow& w) {
  const FloatImage small = ResizeArea(WindowRgb(photo, w), w.pixels, w.pixels);
  std::vector<float> out(static_cast<std::size_t>(3) * w.pixels * w.pixels);
  const std::size_t plane = static_cast<std::size_t>(w.pixels) * w.pixels;
  for (int y = 0; y < w.pixels; ++y) {
    const float* row = small.row(y);
    for (int x = 0; x < w.pixels; ++x)
      for (int c = 0; c < 3; ++c)
        out[c * plane + static_cast<std::size_t>(y) * w.pixels + x] = row[3 * x + c];
  }
  return out;
}

std::vector<float> WindowFraction(const Mask& mask, const BallWindow& w) {
  // The mask's values as they are (0 or 1 in a mask), 0 outside the image.
  FloatImage padded(w.side, w.side, 1);
  for (int y = 0; y < w.side; ++y) {
    const int my = w.y0 + y;
    if (my < 0 || my >= mask.height) continue;
    for (int x = 0; x < w.side; ++x) {
      const int mx = w.x0 + x;
      if (mx < 0 || mx >= mask.width) continue;
      padded.row(y)[x] = mask.data[static_cast<std::size_t>(my) * mask.width + mx];
    }
  }
  return ResizeArea(padded, w.pixels, w.pixels).data;
}

}  // namespace inkcell::inspection
