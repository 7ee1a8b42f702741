// The camera's optics and sensor applied to a shaded image (the renderer's last step): defocus,
// motion blur, vignetting, exposure, noise, quantisation and a JPEG round trip, in that order
// (SensorOptions, renderer.h). The only file of the renderer that uses OpenCV (blur kernels); the
// JPEG round trip is the inspection's own codec (image_io.h).
//
//   std::vector<float> rgb = ...;   // width × height × 3, linear [0, 1], row-major
//   absl::StatusOr<inspection::Photo> photo =
//       ApplySensor(rgb, width, height, noise, look.sensor, /*bit_depth=*/8);
#pragma once

#include <vector>

#include "absl/status/statusor.h"
#include "services/inspection/core/image.h"
#include "sim/render/renderer.h"

namespace inkcell::render {

/// `radiance` and `noise` (added after the optics, before quantisation; fraction of full scale)
/// are width × height × 3 floats, RGB interleaved. INVALID_ARGUMENT for bad options or sizes,
/// INTERNAL when the JPEG codec fails.
absl::StatusOr<inspection::Photo> ApplySensor(const std::vector<float>& radiance, int width,
                                              int height, const std::vector<float>& noise,
                                              const SensorOptions& options, int bit_depth);

}  // namespace inkcell::render
