// PNG through libpng's classic API. libpng reports errors by longjmp: the objects that must
// survive one live on the heap behind pointers set before setjmp and never changed after it, so
// nothing the error path reads is an automatic variable modified in between (C11 7.13.2.1).
#include <png.h>

#include <algorithm>
#include <csetjmp>
#include <cstring>
#include <memory>
#include <vector>

#include "absl/strings/str_cat.h"
#include "services/inspection/core/image_codecs.h"

namespace inkcell::inspection::internal {
namespace {

struct PngState {
  const unsigned char* data = nullptr;
  std::size_t size = 0;
  std::size_t pos = 0;
  std::string out;  // encoding
  std::string message;
  Photo photo;
  std::vector<png_bytep> rows;
};

void PngOnError(png_structp png, png_const_charp msg) {
  auto* s = static_cast<PngState*>(png_get_error_ptr(png));
  s->message = msg != nullptr ? msg : "libpng error";
  png_longjmp(png, 1);
}

void PngOnWarning(png_structp, png_const_charp) {}  // ancillary-chunk trouble: libpng recovers

void PngRead(png_structp png, png_bytep out, png_size_t n) {
  auto* s = static_cast<PngState*>(png_get_io_ptr(png));
  if (n > s->size - s->pos) png_error(png, "truncated PNG data");
  std::memcpy(out, s->data + s->pos, n);
  s->pos += n;
}

void PngWrite(png_structp png, png_bytep in, png_size_t n) {
  auto* s = static_cast<PngState*>(png_get_io_ptr(png));
  s->out.append(reinterpret_cast<const char*>(in), n);
}

void PngFlush(png_structp) {}

bool PngLittleEndian() {
  const std::uint16_t one = 1;
  unsigned char b;
  std::memcpy(&b, &one, 1);
  return b == 1;
}

}  // namespace

absl::StatusOr<Photo> DecodePng(absl::string_view data, absl::string_view name) {
  const auto state = std::make_unique<PngState>();
  state->data = reinterpret_cast<const unsigned char*>(data.data());
  state->size = data.size();
  png_structp png =
      png_create_read_struct(PNG_LIBPNG_VER_STRING, state.get(), PngOnError, PngOnWarning);
  if (png == nullptr) return absl::ResourceExhaustedError("libpng: cannot allocate a reader");
  png_infop info = png_create_info_struct(png);
  if (info == nullptr) {
    png_destroy_read_struct(&png, nullptr, nullptr);
    return absl::ResourceExhaustedError("libpng: cannot allocate a reader");
  }
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_read_struct(&png, &info, nullptr);
    return absl::InvalidArgumentError(
        absl::StrCat(name, ": corrupt or truncated PNG (", state->message, ")"));
  }
  png_set_read_fn(png, state.get(), PngRead);
  png_read_info(png, info);
  const int colour = png_get_color_type(png, info);
  const int depth = png_get_bit_depth(png, info);
  if (colour == PNG_COLOR_TYPE_PALETTE) png_set_palette_to_rgb(png);
  if (colour == PNG_COLOR_TYPE_GRAY && depth < 8) png_set_expand_gray_1_2_4_to_8(png);
  // An alpha channel, or the one a palette's transparency (tRNS) expands to, is dropped.
  if ((colour & PNG_COLOR_MASK_ALPHA) != 0 || png_get_valid(png, info, PNG_INFO_tRNS) != 0) {
    png_set_strip_alpha(png);
  }
  if (depth == 16 && PngLittleEndian()) png_set_swap(png);
  png_set_interlace_handling(png);
  png_read_update_info(png, info);
  const int channels = png_get_channels(png, info);
  const int out_depth = png_get_bit_depth(png, info);
  if ((channels != 1 && channels != 3) || (out_depth != 8 && out_depth != 16)) {
    png_error(png, "unexpected layout after expansion");
  }
  state->photo = MakePhoto(static_cast<int>(png_get_image_width(png, info)),
                           static_cast<int>(png_get_image_height(png, info)), channels, out_depth);
  const std::size_t row = state->photo.row_bytes();
  if (png_get_rowbytes(png, info) != row) png_error(png, "row size disagrees with the header");
  state->rows.resize(static_cast<std::size_t>(state->photo.height));
  for (std::size_t y = 0; y < state->rows.size(); ++y) {
    state->rows[y] = state->photo.data.data() + y * row;
  }
  png_read_image(png, state->rows.data());
  png_read_end(png, nullptr);
  png_destroy_read_struct(&png, &info, nullptr);
  return std::move(state->photo);
}

absl::StatusOr<std::string> EncodePng(const Photo& photo, int compression) {
  const auto state = std::make_unique<PngState>();
  png_structp png =
      png_create_write_struct(PNG_LIBPNG_VER_STRING, state.get(), PngOnError, PngOnWarning);
  if (png == nullptr) return absl::ResourceExhaustedError("libpng: cannot allocate a writer");
  png_infop info = png_create_info_struct(png);
  if (info == nullptr) {
    png_destroy_write_struct(&png, nullptr);
    return absl::ResourceExhaustedError("libpng: cannot allocate a writer");
  }
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    return absl::InternalError(absl::StrCat("cannot encode png: ", state->message));
  }
  png_set_write_fn(png, state.get(), PngWrite, PngFlush);
  png_set_compression_level(png, std::clamp(compression, 0, 9));
  png_set_filter(png, PNG_FILTER_TYPE_BASE, PNG_FILTER_SUB);
  png_set_IHDR(png, info, static_cast<png_uint_32>(photo.width),
               static_cast<png_uint_32>(photo.height), photo.bit_depth,
               photo.channels == 1 ? PNG_COLOR_TYPE_GRAY : PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE,
               PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  if (photo.bit_depth == 16 && PngLittleEndian()) png_set_swap(png);
  const std::size_t row = photo.row_bytes();
  for (int y = 0; y < photo.height; ++y) {
    // libpng does not write through the row pointer (its transforms work on a copy).
    png_write_row(png, const_cast<png_bytep>(photo.data.data() + y * row));
  }
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return std::move(state->out);
}

}  // namespace inkcell::inspection::internal
