// Fuzzes the image header parsers (services/inspection/core/image_io.h ReadImageHeader): PNG
// IHDR and chunk list, JPEG marker segments up to the scan header, TIFF first IFD.
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "services/inspection/core/image_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const absl::string_view bytes(reinterpret_cast<const char*>(data), size);
  inkcell::inspection::PhotoReadOptions o;
  absl::StatusOr<inkcell::inspection::ImageHeader> h =
      inkcell::inspection::ReadImageHeader(bytes, "fuzz", o);
  // An accepted header is within every limit it was checked against.
  if (h.ok() &&
      (h->width < o.min_side || h->height < o.min_side || h->width > 65535 || h->height > 65535 ||
       h->width * h->height > o.max_pixels || h->channels < 1 || h->channels > 4)) {
    std::abort();
  }
  return 0;
}
