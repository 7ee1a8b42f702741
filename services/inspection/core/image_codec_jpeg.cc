// JPEG through libjpeg(-turbo). Its errors arrive at error_exit, which must not return: it
// longjmps back. As in image_codec_png.cc, what the error path reads lives on the heap behind a
// pointer set before setjmp.
// clang-format off
#include <cstdio>  // jpeglib.h needs FILE and size_t first
#include <jpeglib.h>
#include <jerror.h>  // JWRN_JPEG_EOF
// clang-format on

#include <algorithm>
#include <csetjmp>
#include <cstdlib>
#include <cstring>
#include <memory>

#include "absl/strings/str_cat.h"
#include "services/inspection/core/image_codecs.h"

namespace inkcell::inspection::internal {
namespace {

struct JpegState {
  jpeg_error_mgr mgr{};  // first: libjpeg hands back a pointer to it
  std::jmp_buf jump{};
  char message[JMSG_LENGTH_MAX] = {};
  bool truncated = false;
  Photo photo;
  std::unique_ptr<unsigned char[]> cmyk_row;
  unsigned char* encoded = nullptr;  // jpeg_mem_dest's malloc'ed buffer
  unsigned long encoded_size = 0;    // NOLINT(runtime/int): libjpeg's type
  ~JpegState() { std::free(encoded); }
};

[[noreturn]] void JpegOnError(j_common_ptr c) {
  auto* s = reinterpret_cast<JpegState*>(c->err);
  (*c->err->format_message)(c, s->message);
  std::longjmp(s->jump, 1);
}

void JpegOnMessage(j_common_ptr c, int level) {
  // Warnings (level -1) are not printed; the one that matters is a file ending early, which
  // libjpeg papers over with grey rows: that is a truncated image, refused.
  if (level == -1 && c->err->msg_code == JWRN_JPEG_EOF) {
    reinterpret_cast<JpegState*>(c->err)->truncated = true;
  }
}

void JpegInstall(JpegState& s) {
  jpeg_std_error(&s.mgr);
  s.mgr.error_exit = JpegOnError;
  s.mgr.emit_message = JpegOnMessage;
}

}  // namespace

absl::StatusOr<Photo> DecodeJpeg(absl::string_view data, absl::string_view name) {
  const auto state = std::make_unique<JpegState>();
  const auto cinfo = std::make_unique<jpeg_decompress_struct>();
  JpegInstall(*state);
  cinfo->err = &state->mgr;
  if (setjmp(state->jump)) {
    jpeg_destroy_decompress(cinfo.get());
    return absl::InvalidArgumentError(absl::StrCat(name, ": corrupt JPEG (", state->message, ")"));
  }
  jpeg_create_decompress(cinfo.get());
  jpeg_mem_src(cinfo.get(), reinterpret_cast<const unsigned char*>(data.data()),
               static_cast<unsigned long>(data.size()));  // NOLINT(runtime/int)
  jpeg_read_header(cinfo.get(), TRUE);
  const int components = cinfo->num_components;
  const bool cmyk = cinfo->jpeg_color_space == JCS_CMYK || cinfo->jpeg_color_space == JCS_YCCK;
  if (components == 1) {
    cinfo->out_color_space = JCS_GRAYSCALE;
  } else if (cmyk) {
    cinfo->out_color_space = JCS_CMYK;
  } else if (components == 3) {
    cinfo->out_color_space = JCS_RGB;
  } else {
    jpeg_destroy_decompress(cinfo.get());
    return absl::InvalidArgumentError(
        absl::StrCat(name, ": JPEG with ", components, " components that are not CMYK"));
  }
  jpeg_start_decompress(cinfo.get());
  const int channels = components == 1 ? 1 : 3;
  state->photo = MakePhoto(static_cast<int>(cinfo->output_width),
                           static_cast<int>(cinfo->output_height), channels, 8);
  const std::size_t row = state->photo.row_bytes();
  if (cmyk) state->cmyk_row = std::make_unique<unsigned char[]>(4 * cinfo->output_width);
  while (cinfo->output_scanline < cinfo->output_height) {
    unsigned char* dst = state->photo.data.data() + cinfo->output_scanline * row;
    JSAMPROW line = cmyk ? state->cmyk_row.get() : dst;
    if (jpeg_read_scanlines(cinfo.get(), &line, 1) != 1) break;
    if (cmyk) {
      // Adobe writes CMYK inverted (APP14), as every CMYK JPEG reader assumes: R = C·K/255.
      const unsigned char* src = state->cmyk_row.get();
      for (JDIMENSION x = 0; x < cinfo->output_width; ++x, src += 4, dst += 3) {
        dst[0] = static_cast<unsigned char>(src[0] * src[3] / 255);
        dst[1] = static_cast<unsigned char>(src[1] * src[3] / 255);
        dst[2] = static_cast<unsigned char>(src[2] * src[3] / 255);
      }
    }
    if (state->truncated) break;
  }
  const bool complete = !state->truncated && cinfo->output_scanline == cinfo->output_height;
  if (complete) jpeg_finish_decompress(cinfo.get());
  jpeg_destroy_decompress(cinfo.get());
  if (!complete || state->truncated) {
    return absl::InvalidArgumentError(
        absl::StrCat(name, ": truncated JPEG (the data ends before the last row)"));
  }
  return std::move(state->photo);
}

absl::StatusOr<std::string> EncodeJpeg(const Photo& photo, int quality) {
  if (photo.bit_depth != 8) {
    return absl::InvalidArgumentError(
        absl::StrCat("JPEG needs an 8-bit image, got bit_depth ", photo.bit_depth));
  }
  const auto state = std::make_unique<JpegState>();
  const auto cinfo = std::make_unique<jpeg_compress_struct>();
  JpegInstall(*state);
  cinfo->err = &state->mgr;
  if (setjmp(state->jump)) {
    jpeg_destroy_compress(cinfo.get());
    return absl::InternalError(absl::StrCat("cannot encode jpg: ", state->message));
  }
  jpeg_create_compress(cinfo.get());
  jpeg_mem_dest(cinfo.get(), &state->encoded, &state->encoded_size);
  cinfo->image_width = static_cast<JDIMENSION>(photo.width);
  cinfo->image_height = static_cast<JDIMENSION>(photo.height);
  cinfo->input_components = photo.channels;
  cinfo->in_color_space = photo.channels == 1 ? JCS_GRAYSCALE : JCS_RGB;
  jpeg_set_defaults(cinfo.get());
  jpeg_set_quality(cinfo.get(), std::clamp(quality, 1, 100), TRUE);
  jpeg_start_compress(cinfo.get(), TRUE);
  const std::size_t row = photo.row_bytes();
  while (cinfo->next_scanline < cinfo->image_height) {
    // libjpeg only reads the rows it is given.
    JSAMPROW line = const_cast<unsigned char*>(photo.data.data() + cinfo->next_scanline * row);
    jpeg_write_scanlines(cinfo.get(), &line, 1);
  }
  jpeg_finish_compress(cinfo.get());
  jpeg_destroy_compress(cinfo.get());
  return std::string(reinterpret_cast<const char*>(state->encoded), state->encoded_size);
}

}  // namespace inkcell::inspection::internal
