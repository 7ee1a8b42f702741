// Float images and the few filters the renderer and the network's window need, without OpenCV:
// area resampling, a Gaussian blur and a motion streak, all with the edge pixels repeated past
// the border. Programs that only make or resample images (inkcell render) so load no OpenCV
// (~12 ms of process start); the definitions are OpenCV's (INTER_AREA, GaussianBlur's kernel,
// BORDER_REPLICATE) and float_image_test.cc holds them to OpenCV's results.
//
//   FloatImage img = ...;                                  // interleaved channels, row-major
//   FloatImage small = ResizeArea(img, 256, 256);          // each output pixel: its area's mean
//   BlurGaussian(&img, 1.5);                               // σ in pixels
#pragma once

#include <cstddef>
#include <vector>

namespace inkcell::inspection {

/// width × height pixels of `channels` floats each, interleaved, rows top to bottom.
struct FloatImage {
  int width = 0, height = 0, channels = 1;
  std::vector<float> data;

  FloatImage() = default;
  FloatImage(int w, int h, int c)
      : width(w), height(h), channels(c), data(static_cast<std::size_t>(w) * h * c, 0.0f) {}
  float* row(int y) { return data.data() + static_cast<std::size_t>(y) * width * channels; }
  const float* row(int y) const {
    return data.data() + static_cast<std::size_t>(y) * width * channels;
  }
};

/// `img` resampled to out_w × out_h (≥ 1) as OpenCV's INTER_AREA does: shrinking, each output
/// pixel is the mean of the input area it covers (fractional pixels weighted by their share);
/// enlarging (either axis), bilinear weights that keep each input pixel's value over the output
/// pixels inside it. Defined for any sizes; an empty input gives a zero image.
FloatImage ResizeArea(const FloatImage& img, int out_w, int out_h);

/// Gaussian blur of standard deviation sigma_px (> 0) in both directions, with the kernel OpenCV
/// uses for float images (round(8σ + 1) taps made odd, normalised). sigma_px ≤ 0: unchanged.
void BlurGaussian(FloatImage* img, double sigma_px);

/// A straight streak of length_px (> 0) at angle_deg from the x axis (y down): the image averaged
/// along the segment centred on each pixel (the line kernel sampled every 1/16 px, each sample
/// split bilinearly between the pixels around it). length_px ≤ 0: unchanged.
void BlurStreak(FloatImage* img, double length_px, double angle_deg);

}  // namespace inkcell::inspection
