// Image types of the inspection stage: camera pictures as read from a file (Photo), their
// normalised grey form the algorithms work on (GreyImage) and binary masks (Mask).
//
// No OpenCV here: the OpenCV-based .cc files wrap these buffers without copying.
//
//   inkcell::inspection::Photo p = ...;                       // from ReadPhoto (image_io.h)
//   inkcell::inspection::GreyImage g = inkcell::inspection::ToGrey(p);
//   inkcell::inspection::Mask m = inkcell::inspection::MakeMask(g.width, g.height);
//   m.Set(10, 20, true);
//   std::size_t n = inkcell::inspection::CountSet(m);
//
// Pixel coordinates: x to the right, y down, (0, 0) the top-left pixel; row-major storage.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "absl/status/status.h"

namespace inkcell::inspection {

/// A camera image as stored in a file: width × height pixels of `channels` samples (1 grey,
/// 3 RGB in that order), each `bit_depth` bits (8 or 16). `data` holds the samples row-major,
/// channels interleaved; a 16-bit sample takes two bytes in native byte order (so the buffer can
/// be viewed as std::uint16_t). Valid when Validate() is OK.
struct Photo {
  int width = 0;
  int height = 0;
  int channels = 0;   ///< 1 or 3
  int bit_depth = 8;  ///< 8 or 16
  std::vector<std::uint8_t> data;

  /// Largest sample value: 255 or 65535.
  int max_value() const { return bit_depth == 16 ? 65535 : 255; }
  /// Bytes per row.
  std::size_t row_bytes() const {
    return static_cast<std::size_t>(width) * channels * (bit_depth / 8);
  }
  /// Sample c of pixel (x, y) scaled to [0, 1]; the caller keeps (x, y, c) in range.
  double Sample(int x, int y, int c) const;
  /// OK, or INVALID_ARGUMENT naming the field: width/height in [1, 65535], channels 1 or 3,
  /// bit_depth 8 or 16, data.size() == height · row_bytes().
  absl::Status Validate() const;
};

/// An empty (black) photo; no checks (call Validate()).
Photo MakePhoto(int width, int height, int channels, int bit_depth = 8);

/// Grey levels in [0, 1] (a linear mix of the photo's channels: Rec. 601 luma for colour),
/// row-major, width × height floats.
struct GreyImage {
  int width = 0;
  int height = 0;
  std::vector<float> data;
  float at(int x, int y) const { return data[static_cast<std::size_t>(y) * width + x]; }
};

/// The grey form of a valid photo (luma 0.299 R + 0.587 G + 0.114 B for colour).
GreyImage ToGrey(const Photo& photo);

/// Bilinear read of `g` at (x, y) (pixel centres at integers); pixels outside the image read 0.
float Bilinear(const GreyImage& g, double x, double y);

/// A binary mask: data[y · width + x] is 1 (set) or 0.
struct Mask {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> data;
  bool at(int x, int y) const { return data[static_cast<std::size_t>(y) * width + x] != 0; }
  void Set(int x, int y, bool v) { data[static_cast<std::size_t>(y) * width + x] = v ? 1 : 0; }
};

/// A rectangle of pixels: x0, y0 inclusive, width × height.
struct PixelBox {
  int x0 = 0, y0 = 0, width = 0, height = 0;
};

/// An all-zero width × height mask.
Mask MakeMask(int width, int height);
/// Number of set pixels.
std::size_t CountSet(const Mask& m);
/// Number of pixels set in both (the masks must have the same size; 0 otherwise).
std::size_t CountBoth(const Mask& a, const Mask& b);
/// A mask from a photo: a pixel is set when its first channel is above half the range.
Mask MaskFromPhoto(const Photo& photo);
/// A 1-channel 8-bit photo of the mask (set = 255), for writing it as a PNG.
Photo MaskToPhoto(const Mask& mask);

}  // namespace inkcell::inspection
