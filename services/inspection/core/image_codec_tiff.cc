// TIFF through libtiff on a memory buffer (TIFFClientOpenExt), with per-handle error and
// warning handlers (libtiff 4.5): no process-global state, nothing printed.
#include <tiffio.h>

#include <algorithm>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <limits>
#include <memory>
#include <vector>

#include "absl/strings/str_cat.h"
#include "services/inspection/core/image_codecs.h"

namespace inkcell::inspection::internal {
namespace {

// The file libtiff reads or writes: a read-only view, or a growing string for writing.
struct TiffMemFile {
  const char* data = nullptr;
  std::string* out = nullptr;
  toff_t size = 0;
  toff_t pos = 0;
  std::string message;  // the first error
};

tmsize_t TiffReadProc(thandle_t h, void* buf, tmsize_t n) {
  auto* f = static_cast<TiffMemFile*>(h);
  if (n <= 0 || f->pos >= f->size) return 0;
  const toff_t k = std::min<toff_t>(static_cast<toff_t>(n), f->size - f->pos);
  std::memcpy(buf, (f->out != nullptr ? f->out->data() : f->data) + f->pos, k);
  f->pos += k;
  return static_cast<tmsize_t>(k);
}

tmsize_t TiffWriteProc(thandle_t h, void* buf, tmsize_t n) {
  auto* f = static_cast<TiffMemFile*>(h);
  if (f->out == nullptr || n < 0) return -1;
  const toff_t end = f->pos + static_cast<toff_t>(n);
  if (end > f->out->size()) f->out->resize(end);
  std::memcpy(f->out->data() + f->pos, buf, static_cast<std::size_t>(n));
  f->pos = end;
  f->size = std::max(f->size, end);
  return n;
}

toff_t TiffSeekProc(thandle_t h, toff_t off, int whence) {
  auto* f = static_cast<TiffMemFile*>(h);
  toff_t base = 0;
  if (whence == SEEK_CUR) base = f->pos;
  if (whence == SEEK_END) base = f->size;
  if (off > std::numeric_limits<toff_t>::max() - base) return static_cast<toff_t>(-1);
  f->pos = base + off;
  return f->pos;
}

int TiffCloseProc(thandle_t) { return 0; }
toff_t TiffSizeProc(thandle_t h) { return static_cast<TiffMemFile*>(h)->size; }
int TiffMapProc(thandle_t h, void** base, toff_t* size) {
  auto* f = static_cast<TiffMemFile*>(h);
  if (f->out != nullptr) return 0;     // writing: not mapped
  *base = const_cast<char*>(f->data);  // libtiff only reads a mapped file opened for reading
  *size = f->size;
  return 1;
}
void TiffUnmapProc(thandle_t, void*, toff_t) {}

int TiffOnError(TIFF*, void* user, const char* module, const char* fmt, va_list ap) {
  auto* f = static_cast<TiffMemFile*>(user);
  if (f->message.empty()) {
    char buf[512];
    std::vsnprintf(buf, sizeof buf, fmt, ap);
    f->message = module != nullptr ? absl::StrCat(module, ": ", buf) : buf;
  }
  return 1;  // handled: libtiff's global handler (stderr) is not called
}
int TiffOnWarning(TIFF*, void*, const char*, const char*, va_list) { return 1; }

struct TiffCloser {
  void operator()(TIFF* t) const { TIFFClose(t); }
};
using TiffPtr = std::unique_ptr<TIFF, TiffCloser>;

TiffPtr TiffOpen(TiffMemFile& f, const char* mode) {
  TIFFOpenOptions* opts = TIFFOpenOptionsAlloc();
  if (opts == nullptr) return nullptr;
  TIFFOpenOptionsSetErrorHandlerExtR(opts, TiffOnError, &f);
  TIFFOpenOptionsSetWarningHandlerExtR(opts, TiffOnWarning, &f);
  TIFF* t = TIFFClientOpenExt("memory", mode, &f, TiffReadProc, TiffWriteProc, TiffSeekProc,
                              TiffCloseProc, TiffSizeProc, TiffMapProc, TiffUnmapProc, opts);
  TIFFOpenOptionsFree(opts);
  return TiffPtr(t);
}

std::uint16_t TiffTag16(TIFF* t, ttag_t tag, std::uint16_t fallback) {
  std::uint16_t v = fallback;
  if (TIFFGetFieldDefaulted(t, tag, &v) != 1) return fallback;
  return v;
}

// Grey or RGB samples as stored, chunky, 8 or 16 bits (p.bit_depth): rows (strips) or tiles,
// extra samples (alpha) dropped, MinIsWhite inverted.
absl::Status TiffReadChunky(TIFF* t, int spp, bool min_is_white, Photo& p) {
  const std::size_t bytes = static_cast<std::size_t>(p.bit_depth / 8);
  const int channels = p.channels;
  const std::size_t in_px = static_cast<std::size_t>(spp) * bytes;
  auto copy_px = [&](const std::uint8_t* src, std::uint8_t* dst, std::size_t n) {
    if (spp == channels && !min_is_white) {  // the common case: the row as it is
      std::memcpy(dst, src, n * in_px);
      return;
    }
    for (std::size_t i = 0; i < n; ++i, src += in_px, dst += bytes * channels) {
      std::memcpy(dst, src, bytes * channels);
      if (!min_is_white) continue;
      if (bytes == 1) {
        dst[0] = static_cast<std::uint8_t>(255 - dst[0]);
      } else {
        std::uint16_t v;
        std::memcpy(&v, dst, 2);
        v = static_cast<std::uint16_t>(65535 - v);
        std::memcpy(dst, &v, 2);
      }
    }
  };
  const std::size_t out_row = p.row_bytes();
  if (TIFFIsTiled(t)) {
    std::uint32_t tw = 0, tl = 0;
    TIFFGetField(t, TIFFTAG_TILEWIDTH, &tw);
    TIFFGetField(t, TIFFTAG_TILELENGTH, &tl);
    const tmsize_t tile_bytes = TIFFTileSize(t);
    if (tw == 0 || tl == 0 || tile_bytes < static_cast<tmsize_t>(in_px) * tw * tl) {
      return absl::InvalidArgumentError("TIFF tile size disagrees with its tile geometry");
    }
    std::vector<std::uint8_t> tile(static_cast<std::size_t>(tile_bytes));
    for (std::uint32_t y0 = 0; y0 < static_cast<std::uint32_t>(p.height); y0 += tl) {
      for (std::uint32_t x0 = 0; x0 < static_cast<std::uint32_t>(p.width); x0 += tw) {
        if (TIFFReadTile(t, tile.data(), x0, y0, 0, 0) < 0) {
          return absl::InvalidArgumentError("TIFF tile cannot be read");
        }
        const std::uint32_t h = std::min<std::uint32_t>(tl, p.height - y0);
        const std::uint32_t w = std::min<std::uint32_t>(tw, p.width - x0);
        for (std::uint32_t y = 0; y < h; ++y) {
          copy_px(tile.data() + static_cast<std::size_t>(y) * tw * in_px,
                  p.data.data() + (y0 + y) * out_row + x0 * bytes * channels, w);
        }
      }
    }
    return absl::OkStatus();
  }
  const tmsize_t line_bytes = TIFFScanlineSize(t);
  if (line_bytes < static_cast<tmsize_t>(in_px) * p.width) {
    return absl::InvalidArgumentError("TIFF row size disagrees with its width");
  }
  std::vector<std::uint8_t> line(static_cast<std::size_t>(line_bytes));
  for (int y = 0; y < p.height; ++y) {
    if (TIFFReadScanline(t, line.data(), static_cast<std::uint32_t>(y), 0) < 0) {
      return absl::InvalidArgumentError(absl::StrCat("TIFF row ", y, " cannot be read"));
    }
    copy_px(line.data(), p.data.data() + y * out_row, static_cast<std::size_t>(p.width));
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<Photo> DecodeTiff(absl::string_view data, absl::string_view name) {
  TiffMemFile f;
  f.data = data.data();
  f.size = data.size();
  auto fail = [&](absl::string_view what) {
    return absl::InvalidArgumentError(absl::StrCat(
        name, ": ", what, f.message.empty() ? "" : absl::StrCat(" (", f.message, ")")));
  };
  TiffPtr t = TiffOpen(f, "r");  // memory-mapped: strips are read in place
  if (t == nullptr) return fail("corrupt TIFF");
  std::uint32_t w = 0, h = 0;
  if (TIFFGetField(t.get(), TIFFTAG_IMAGEWIDTH, &w) != 1 ||
      TIFFGetField(t.get(), TIFFTAG_IMAGELENGTH, &h) != 1 || w == 0 || h == 0 || w > 65535 ||
      h > 65535) {
    return fail("TIFF without a usable image size");
  }
  const int bps = TiffTag16(t.get(), TIFFTAG_BITSPERSAMPLE, 1);
  const int spp = TiffTag16(t.get(), TIFFTAG_SAMPLESPERPIXEL, 1);
  std::uint16_t photometric = 0;
  if (TIFFGetField(t.get(), TIFFTAG_PHOTOMETRIC, &photometric) != 1) {
    photometric = spp >= 3 ? PHOTOMETRIC_RGB : PHOTOMETRIC_MINISBLACK;  // tag missing
  }
  const int planar = TiffTag16(t.get(), TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG);
  const bool grey = photometric == PHOTOMETRIC_MINISBLACK || photometric == PHOTOMETRIC_MINISWHITE;
  const int channels = grey ? 1 : 3;
  // Grey and RGB in one plane are read as stored (as the camera wrote them). Every other layout
  // (palette, YCbCr and JPEG-in-TIFF, CMYK, 1/2/4-bit, separate planes) goes through libtiff's
  // RGBA reader, which is 8-bit: such a 16-bit file is refused rather than cut to 8 bits.
  const bool chunky = planar == PLANARCONFIG_CONTIG && (bps == 8 || bps == 16) &&
                      (grey || photometric == PHOTOMETRIC_RGB) && spp >= channels;
  if (chunky) {
    Photo p = MakePhoto(static_cast<int>(w), static_cast<int>(h), channels, bps);
    if (absl::Status s = TiffReadChunky(t.get(), spp, photometric == PHOTOMETRIC_MINISWHITE, p);
        !s.ok()) {
      return fail(s.message());
    }
    return p;
  }
  if (bps == 16) {
    return fail(absl::StrCat("16-bit TIFF with photometric ", photometric, ", planar ", planar,
                             " and ", spp,
                             " samples is not supported (need grey or RGB in one plane)"));
  }
  char why[1024] = {};
  if (TIFFRGBAImageOK(t.get(), why) != 1) return fail(absl::StrCat("TIFF layout: ", why));
  std::vector<std::uint32_t> raster(static_cast<std::size_t>(w) * h);
  if (TIFFReadRGBAImageOriented(t.get(), w, h, raster.data(), ORIENTATION_TOPLEFT, 0) != 1) {
    return fail("corrupt or truncated TIFF");
  }
  Photo p = MakePhoto(static_cast<int>(w), static_cast<int>(h), channels, 8);
  std::uint8_t* dst = p.data.data();
  for (const std::uint32_t px : raster) {
    *dst++ = static_cast<std::uint8_t>(TIFFGetR(px));
    if (channels == 3) {
      *dst++ = static_cast<std::uint8_t>(TIFFGetG(px));
      *dst++ = static_cast<std::uint8_t>(TIFFGetB(px));
    }
  }
  return p;
}

absl::StatusOr<std::string> EncodeTiff(const Photo& photo) {
  std::string out;
  TiffMemFile f;
  f.out = &out;
  TiffPtr t = TiffOpen(f, "w");
  auto fail = [&](absl::string_view what) {
    return absl::InternalError(
        absl::StrCat("cannot encode tiff: ", what, f.message.empty() ? "" : ": ", f.message));
  };
  if (t == nullptr) return fail("cannot open a writer");
  const std::uint32_t rows_per_strip = std::max<std::uint32_t>(
      1, static_cast<std::uint32_t>(8192 / std::max<std::size_t>(1, photo.row_bytes())));
  const bool ok =
      TIFFSetField(t.get(), TIFFTAG_IMAGEWIDTH, static_cast<std::uint32_t>(photo.width)) == 1 &&
      TIFFSetField(t.get(), TIFFTAG_IMAGELENGTH, static_cast<std::uint32_t>(photo.height)) == 1 &&
      TIFFSetField(t.get(), TIFFTAG_SAMPLESPERPIXEL, static_cast<std::uint16_t>(photo.channels)) ==
          1 &&
      TIFFSetField(t.get(), TIFFTAG_BITSPERSAMPLE, static_cast<std::uint16_t>(photo.bit_depth)) ==
          1 &&
      TIFFSetField(t.get(), TIFFTAG_PHOTOMETRIC,
                   photo.channels == 1 ? PHOTOMETRIC_MINISBLACK : PHOTOMETRIC_RGB) == 1 &&
      TIFFSetField(t.get(), TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG) == 1 &&
      TIFFSetField(t.get(), TIFFTAG_ORIENTATION, ORIENTATION_TOPLEFT) == 1 &&
      TIFFSetField(t.get(), TIFFTAG_COMPRESSION, COMPRESSION_LZW) == 1 &&
      TIFFSetField(t.get(), TIFFTAG_PREDICTOR, PREDICTOR_HORIZONTAL) == 1 &&
      TIFFSetField(t.get(), TIFFTAG_ROWSPERSTRIP, rows_per_strip) == 1;
  if (!ok) return fail("cannot set the image fields");
  const std::size_t row = photo.row_bytes();
  // TIFFWriteScanline differences the row in place (the predictor): write a copy.
  std::vector<std::uint8_t> line(row);
  for (int y = 0; y < photo.height; ++y) {
    std::memcpy(line.data(), photo.data.data() + y * row, row);
    if (TIFFWriteScanline(t.get(), line.data(), static_cast<std::uint32_t>(y), 0) != 1) {
      return fail(absl::StrCat("row ", y));
    }
  }
  if (TIFFWriteDirectory(t.get()) != 1) return fail("cannot write the directory");
  t.reset();  // TIFFClose flushes
  if (!f.message.empty()) return fail("close");
  return out;
}

}  // namespace inkcell::inspection::internal
