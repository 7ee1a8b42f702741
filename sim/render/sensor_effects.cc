#include "sim/render/sensor_effects.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numbers>

#include "absl/strings/str_cat.h"
#include "services/inspection/core/float_image.h"
#include "services/inspection/core/image_io.h"

namespace inkcell::render {

absl::Status SensorOptions::Validate() const {
  if (!(defocus_sigma_px >= 0 && defocus_sigma_px <= 20)) {
    return absl::InvalidArgumentError(
        absl::StrCat("sensor.defocus_sigma_px ", defocus_sigma_px, " not in [0, 20]"));
  }
  if (!(motion_blur_px >= 0 && motion_blur_px <= 50)) {
    return absl::InvalidArgumentError(
        absl::StrCat("sensor.motion_blur_px ", motion_blur_px, " not in [0, 50]"));
  }
  if (!std::isfinite(motion_blur_deg)) {
    return absl::InvalidArgumentError("sensor.motion_blur_deg must be finite");
  }
  if (!(vignetting >= 0 && vignetting <= 0.9)) {
    return absl::InvalidArgumentError(
        absl::StrCat("sensor.vignetting ", vignetting, " not in [0, 0.9]"));
  }
  if (!(exposure > 0.05 && exposure < 20)) {
    return absl::InvalidArgumentError(
        absl::StrCat("sensor.exposure ", exposure, " not in (0.05, 20)"));
  }
  if (jpeg_quality < 0 || jpeg_quality > 100) {
    return absl::InvalidArgumentError(
        absl::StrCat("sensor.jpeg_quality ", jpeg_quality, " not in [0, 100]"));
  }
  return absl::OkStatus();
}

absl::StatusOr<inspection::Photo> ApplySensor(const std::vector<float>& radiance, int width,
                                              int height, const std::vector<float>& noise,
                                              const SensorOptions& o, int bit_depth) {
  if (absl::Status s = o.Validate(); !s.ok()) return s;
  const std::size_t n = static_cast<std::size_t>(width) * height * 3;
  if (width < 1 || height < 1 || radiance.size() != n || noise.size() != n) {
    return absl::InvalidArgumentError("sensor: image and noise sizes do not match");
  }
  if (bit_depth != 8 && bit_depth != 16) {
    return absl::InvalidArgumentError(absl::StrCat("sensor: bit depth ", bit_depth));
  }
  if (o.jpeg_quality > 0 && bit_depth != 8) {
    return absl::InvalidArgumentError("sensor: JPEG needs 8-bit samples");
  }
  inspection::FloatImage img(width, height, 3);
  std::memcpy(img.data.data(), radiance.data(), n * sizeof(float));
  inspection::BlurGaussian(&img, o.defocus_sigma_px);
  // A streak: the image averaged along a segment of the blur's length.
  inspection::BlurStreak(&img, o.motion_blur_px, o.motion_blur_deg);
  const double cx = 0.5 * (width - 1), cy = 0.5 * (height - 1);
  const double corner2 = cx * cx + cy * cy;
  inspection::Photo p = inspection::MakePhoto(width, height, 3, bit_depth);
  for (int y = 0; y < height; ++y) {
    const float* row = img.row(y);
    for (int x = 0; x < width; ++x) {
      const double r2 = ((x - cx) * (x - cx) + (y - cy) * (y - cy)) / std::max(corner2, 1.0);
      const double gain = o.exposure * (1.0 - o.vignetting * r2);
      for (int c = 0; c < 3; ++c) {
        const std::size_t i = (static_cast<std::size_t>(y) * width + x) * 3 + c;
        const double v = std::clamp(gain * row[3 * x + c] + noise[i], 0.0, 1.0);
        if (bit_depth == 16) {
          const auto s = static_cast<std::uint16_t>(std::lround(v * 65535));
          std::memcpy(p.data.data() + 2 * i, &s, 2);
        } else {
          p.data[i] = static_cast<std::uint8_t>(std::lround(v * 255));
        }
      }
    }
  }
  if (o.jpeg_quality > 0) {
    // The station's JPEG round trip, through the same codec the inspection reads with.
    inspection::PhotoWriteOptions w;
    w.jpeg_quality = o.jpeg_quality;
    absl::StatusOr<std::string> jpg = inspection::EncodePhoto(p, "jpg", w);
    if (!jpg.ok()) return absl::InternalError(absl::StrCat("sensor: ", jpg.status().message()));
    absl::StatusOr<inspection::Photo> back = inspection::DecodePhoto(*jpg, "sensor JPEG");
    if (!back.ok() || back->width != width || back->height != height || back->channels != 3) {
      return absl::InternalError("sensor: JPEG decoding failed");
    }
    p = *std::move(back);
  }
  return p;
}

}  // namespace inkcell::render
