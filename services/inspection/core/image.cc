#include "services/inspection/core/image.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "absl/strings/str_cat.h"

namespace inkcell::inspection {

double Photo::Sample(int x, int y, int c) const {
  const std::size_t i = (static_cast<std::size_t>(y) * width + x) * channels + c;
  if (bit_depth == 16) {
    std::uint16_t v;
    std::memcpy(&v, data.data() + 2 * i, 2);
    return v / 65535.0;
  }
  return data[i] / 255.0;
}

absl::Status Photo::Validate() const {
  if (width < 1 || width > 65535) {
    return absl::InvalidArgumentError(absl::StrCat("image width ", width, " not in [1, 65535]"));
  }
  if (height < 1 || height > 65535) {
    return absl::InvalidArgumentError(absl::StrCat("image height ", height, " not in [1, 65535]"));
  }
  if (channels != 1 && channels != 3) {
    return absl::InvalidArgumentError(absl::StrCat("image channels ", channels, " not 1 or 3"));
  }
  if (bit_depth != 8 && bit_depth != 16) {
    return absl::InvalidArgumentError(absl::StrCat("image bit_depth ", bit_depth, " not 8 or 16"));
  }
  if (data.size() != static_cast<std::size_t>(height) * row_bytes()) {
    return absl::InvalidArgumentError(
        absl::StrCat("image data has ", data.size(), " bytes, expected ", height * row_bytes()));
  }
  return absl::OkStatus();
}

Photo MakePhoto(int width, int height, int channels, int bit_depth) {
  Photo p;
  p.width = width;
  p.height = height;
  p.channels = channels;
  p.bit_depth = bit_depth;
  if (width > 0 && height > 0 && channels > 0 && bit_depth > 0) {
    p.data.assign(static_cast<std::size_t>(height) * p.row_bytes(), 0);
  }
  return p;
}

float Bilinear(const GreyImage& g, double x, double y) {
  const double fx = std::floor(x), fy = std::floor(y);
  const int x0 = static_cast<int>(fx), y0 = static_cast<int>(fy);
  const double ax = x - fx, ay = y - fy;
  auto px = [&](int xx, int yy) -> double {
    return xx < 0 || yy < 0 || xx >= g.width || yy >= g.height ? 0.0 : g.at(xx, yy);
  };
  return static_cast<float>((1 - ay) * ((1 - ax) * px(x0, y0) + ax * px(x0 + 1, y0)) +
                            ay * ((1 - ax) * px(x0, y0 + 1) + ax * px(x0 + 1, y0 + 1)));
}

GreyImage ToGrey(const Photo& p) {
  GreyImage g;
  g.width = p.width;
  g.height = p.height;
  g.data.resize(static_cast<std::size_t>(p.width) * p.height);
  const std::size_t n = g.data.size();
  const float scale = 1.0f / static_cast<float>(p.max_value());
  auto sample = [&](std::size_t i) -> float {
    if (p.bit_depth == 16) {
      std::uint16_t v;
      std::memcpy(&v, p.data.data() + 2 * i, 2);
      return v * scale;
    }
    return p.data[i] * scale;
  };
  for (std::size_t i = 0; i < n; ++i) {
    if (p.channels == 1) {
      g.data[i] = sample(i);
    } else {
      g.data[i] = 0.299f * sample(3 * i) + 0.587f * sample(3 * i + 1) + 0.114f * sample(3 * i + 2);
    }
  }
  return g;
}

Mask MakeMask(int width, int height) {
  Mask m;
  m.width = width;
  m.height = height;
  m.data.assign(static_cast<std::size_t>(std::max(0, width)) * std::max(0, height), 0);
  return m;
}

std::size_t CountSet(const Mask& m) {
  std::size_t n = 0;
  for (std::uint8_t v : m.data) n += v != 0;
  return n;
}

std::size_t CountBoth(const Mask& a, const Mask& b) {
  if (a.data.size() != b.data.size()) return 0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < a.data.size(); ++i) n += (a.data[i] != 0) & (b.data[i] != 0);
  return n;
}

Mask MaskFromPhoto(const Photo& p) {
  Mask m = MakeMask(p.width, p.height);
  for (int y = 0; y < p.height; ++y) {
    for (int x = 0; x < p.width; ++x) m.Set(x, y, p.Sample(x, y, 0) > 0.5);
  }
  return m;
}

Photo MaskToPhoto(const Mask& mask) {
  Photo p = MakePhoto(mask.width, mask.height, 1, 8);
  for (std::size_t i = 0; i < mask.data.size(); ++i) p.data[i] = mask.data[i] ? 255 : 0;
  return p;
}

}  // namespace inkcell::inspection
