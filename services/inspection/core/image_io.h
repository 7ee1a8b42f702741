// Reading and writing the inspection camera's images: PNG, JPEG and TIFF, 8 or 16 bits per
// sample, grey or colour (an alpha channel is dropped). Decoding is by each format's reference
// library (libpng, libjpeg-turbo, libtiff; image_codecs.h), behind our own parser of each
// format's header (PNG IHDR and chunk list, JPEG frame header, TIFF first
// IFD), so the declared size is known and bounded before the decoder allocates anything: corrupt
// or hostile files give an INVALID_ARGUMENT naming the file instead of a crash or a huge
// allocation. Sizes are in pixels and bytes.
//
//   absl::StatusOr<inkcell::inspection::Photo> before = inkcell::inspection::ReadPhoto("b.png");
//   INKCELL_RETURN_IF_ERROR(inkcell::inspection::WritePhoto("copy.tiff", *before));
#pragma once

#include <cstdint>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "services/inspection/core/image.h"

namespace inkcell::inspection {

/// Limits on what ReadPhoto/DecodePhoto accept.
struct PhotoReadOptions {
  std::int64_t max_pixels = std::int64_t{1} << 26;  ///< width · height limit (≈ 67 Mpx)
  std::int64_t max_file_bytes = std::int64_t{1} << 30;
  int min_side = 8;  ///< smaller images are refused (nothing to inspect)
  absl::Status Validate() const;
};

/// The container formats read. Every other signature (BMP, WebP, PNM, EXR, JPEG 2000, BigTIFF,
/// ...) is refused before any decoder sees it.
enum class ImageFormat { kPng, kJpeg, kTiff };

/// What a file's header declares, read without decoding a pixel.
struct ImageHeader {
  ImageFormat format = ImageFormat::kPng;
  std::int64_t width = 0;   ///< pixels
  std::int64_t height = 0;  ///< pixels
  int channels = 0;         ///< samples per pixel: PNG from the colour type (a palette counts 3),
                            ///< JPEG frame components, TIFF SamplesPerPixel
  int bits_per_sample = 0;  ///< PNG bit depth, JPEG sample precision, TIFF BitsPerSample
};

/// Parses the header of a PNG (signature, IHDR with its CRC, then the chunk list up to IEND),
/// a JPEG (marker segments from SOI up to the first scan header; exactly one frame header) or a
/// TIFF (either byte order; ImageWidth, ImageLength, SamplesPerPixel, BitsPerSample,
/// Compression, strip or tile layout of the first IFD), written from the format specifications.
/// INVALID_ARGUMENT, the message starting with `name`, for: an unknown signature; a header that
/// cannot be parsed (truncated, a length or offset beyond the data, a missing required field);
/// a layout the decoder is not meant to see (JPEG lossless/hierarchical or other than 8-bit,
/// TIFF compressions other than none/LZW/JPEG/Deflate/PackBits, more than 4 samples per pixel);
/// a side of 0 or beyond 65535 or below options.min_side; width · height beyond
/// options.max_pixels; a PNG whose compressed data is too short to hold the declared pixels.
/// Too many pixels is INVALID_ARGUMENT, not RESOURCE_EXHAUSTED: the limit is a property of the
/// request (retrying the same file cannot succeed), and it names the declared size and the limit.
absl::StatusOr<ImageHeader> ReadImageHeader(absl::string_view data, absl::string_view name,
                                            const PhotoReadOptions& options = {});

/// Decodes an image held in memory. ReadImageHeader runs first and the pixel decoder only sees
/// data whose header it accepted, so the decoder's allocation is bounded by max_pixels (at most
/// 8 bytes per pixel). INVALID_ARGUMENT (the message starts with `name`) for empty data,
/// anything ReadImageHeader refuses, a decoder failure (truncated or corrupt data), a decoded
/// size other than the declared one, or a sample type other than 8/16-bit unsigned.
absl::StatusOr<Photo> DecodePhoto(absl::string_view data, absl::string_view name,
                                  const PhotoReadOptions& options = {});

/// How many times DecodePhoto has handed data to a pixel decoder (libpng, libjpeg, libtiff) in this
/// process. Tests use it to prove that a refused file never reached the decoder.
std::int64_t PixelDecoderRunsForTesting();

/// Reads and decodes a file (see DecodePhoto). NOT_FOUND when it cannot be opened.
absl::StatusOr<Photo> ReadPhoto(const std::string& path, const PhotoReadOptions& options = {});

/// How EncodePhoto compresses.
struct PhotoWriteOptions {
  int jpeg_quality = 95;    ///< 1-100 (libjpeg's scale; 4:2:0 chroma)
  int png_compression = 1;  ///< zlib level 0-9: 1 is fast and near the best size for photos
  absl::Status Validate() const;
};

/// Encodes a valid photo; `format` is "png", "jpg"/"jpeg" (8-bit only) or "tif"/"tiff" (LZW).
/// INVALID_ARGUMENT for an invalid photo or options, an unknown format or 16-bit JPEG.
absl::StatusOr<std::string> EncodePhoto(const Photo& photo, absl::string_view format,
                                        const PhotoWriteOptions& options = {});

/// Writes a photo atomically (temporary file + rename) in the format given by the path's
/// extension (.png, .jpg, .jpeg, .tif, .tiff; case-insensitive).
absl::Status WritePhoto(const std::string& path, const Photo& photo);

}  // namespace inkcell::inspection
