// Reading and writing the inspection camera's images: PNG, JPEG and TIFF, 8 or 16 bits per
// sample, grey or colour (an alpha channel is dropped). Decoding is by OpenCV's imgcodecs, behind
// a check of the file signature and the declared size, so corrupt or hostile files give an
// INVALID_ARGUMENT naming the file instead of a crash.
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

/// Decodes an image held in memory. INVALID_ARGUMENT (the message starts with `name`) for empty
/// data, an unknown signature (not PNG, JPEG or TIFF), a declared size beyond the limits, a
/// decoder failure (truncated or corrupt data), or a sample type other than 8/16-bit unsigned.
absl::StatusOr<Photo> DecodePhoto(absl::string_view data, absl::string_view name,
                                  const PhotoReadOptions& options = {});

/// Reads and decodes a file (see DecodePhoto). NOT_FOUND when it cannot be opened.
absl::StatusOr<Photo> ReadPhoto(const std::string& path, const PhotoReadOptions& options = {});

/// Encodes a valid photo; `format` is "png", "jpg"/"jpeg" (8-bit only, quality 95) or
/// "tif"/"tiff". INVALID_ARGUMENT for an invalid photo, an unknown format or 16-bit JPEG.
absl::StatusOr<std::string> EncodePhoto(const Photo& photo, absl::string_view format);

/// Writes a photo atomically (temporary file + rename) in the format given by the path's
/// extension (.png, .jpg, .jpeg, .tif, .tiff; case-insensitive).
absl::Status WritePhoto(const std::string& path, const Photo& photo);

}  // namespace inkcell::inspection
