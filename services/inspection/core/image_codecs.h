// The pixel decoders and encoders behind image_io.h, one per format, on the format's reference
// library: libpng, libjpeg(-turbo) and libtiff, called directly (not through OpenCV's imgcodecs,
// whose Debian build loads GDAL, poppler, HDF5 and ~170 other libraries into every process that
// reads a photo). Private to image_io.cc and its tests: callers use DecodePhoto / EncodePhoto,
// which parse and bound the header before any of these runs.
//
// Every library error and warning is caught per call (libpng/libjpeg error managers, libtiff's
// per-handle handlers), never printed: a failure is INVALID_ARGUMENT (decode) or INTERNAL
// (encode) with the library's own message, prefixed by `name`. Thread-safe: no global state.
//
//   absl::StatusOr<Photo> p = internal::DecodePng(bytes, "before.png");
//   absl::StatusOr<std::string> jpg = internal::EncodeJpeg(*p, 90);
#pragma once

#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "services/inspection/core/image.h"

namespace inkcell::inspection::internal {

/// What the decoders give: 1 (grey) or 3 (RGB) channels, 8 or 16 bits in native byte order,
/// any alpha channel dropped, every sample as stored (no gamma or colour management).
/// PNG: palettes expanded to RGB, 1/2/4-bit grey to 8 bits, interlaced images de-interlaced.
absl::StatusOr<Photo> DecodePng(absl::string_view data, absl::string_view name);
/// JPEG: baseline and progressive; grey, YCbCr (as RGB) and Adobe CMYK/YCCK (as RGB). A file
/// that ends before its last scan is refused (libjpeg itself would pad it with grey).
absl::StatusOr<Photo> DecodeJpeg(absl::string_view data, absl::string_view name);
/// TIFF, first directory. 8- or 16-bit grey or RGB in one plane (strips or tiles) as stored;
/// every other layout (palette, YCbCr/JPEG, CMYK, 1/2/4-bit, separate planes) through libtiff's
/// RGBA reader, 8-bit only (Orientation 1-4 applied there); such a 16-bit file is refused.
absl::StatusOr<Photo> DecodeTiff(absl::string_view data, absl::string_view name);

/// PNG at zlib level `compression` (0-9), adaptive row filters off (the SUB filter: fast, and
/// small for camera images).
absl::StatusOr<std::string> EncodePng(const Photo& photo, int compression);
/// Baseline JPEG, libjpeg's default 4:2:0 chroma subsampling, `quality` 1-100; 8-bit only.
absl::StatusOr<std::string> EncodeJpeg(const Photo& photo, int quality);
/// TIFF, one directory, LZW with horizontal differencing, strips of about 8 KB.
absl::StatusOr<std::string> EncodeTiff(const Photo& photo);

}  // namespace inkcell::inspection::internal
