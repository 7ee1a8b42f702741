// Fuzzes DecodePhoto end to end (header parser, then OpenCV's decoders, then conversion) under a
// small pixel limit: whatever the header parser accepts must decode to the declared size or be
// refused cleanly. The system's libpng/libjpeg/libtiff are not instrumented, so this target finds
// disagreements between our parser and the decoders more than memory errors inside them.
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "services/inspection/core/image_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const absl::string_view bytes(reinterpret_cast<const char*>(data), size);
  inkcell::inspection::PhotoReadOptions o;
  o.max_pixels = 1 << 16;
  const std::int64_t runs = inkcell::inspection::PixelDecoderRunsForTesting();
  const bool header_ok = inkcell::inspection::ReadImageHeader(bytes, "fuzz", o).ok();
  absl::StatusOr<inkcell::inspection::Photo> p = inkcell::inspection::DecodePhoto(bytes, "fuzz", o);
  // The decoder runs only on what the header parser accepted, and its output is a valid photo.
  if (!header_ok && inkcell::inspection::PixelDecoderRunsForTesting() != runs) std::abort();
  // The decoder read another image than the one the header parser sized: the bound before
  // decoding would not hold.
  if (!p.ok() && absl::string_view(p.status().message()).find("the header declares") !=
                     absl::string_view::npos) {
    std::abort();
  }
  if (p.ok() &&
      (!p->Validate().ok() || static_cast<std::int64_t>(p->width) * p->height > o.max_pixels)) {
    std::abort();
  }
  return 0;
}
