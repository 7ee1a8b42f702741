// The header parsers, written from the format specifications; the pixels are decoded by
// image_codec_{png,jpeg,tiff}.cc.
#include "services/inspection/core/image_io.h"

#include <array>
#include <atomic>
#include <cstring>
#include <initializer_list>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "common/file_util.h"
#include "services/inspection/core/image_codecs.h"

namespace inkcell::inspection {
namespace {

// Photo holds each side in [1, 65535] (image.h); so does a JPEG frame header.
constexpr std::int64_t kMaxSide = 65535;

std::atomic<std::int64_t> g_decoder_runs{0};

absl::Status Bad(absl::string_view name, absl::string_view what) {
  return absl::InvalidArgumentError(absl::StrCat(name, ": ", what));
}

// The size checks shared by every format.
absl::Status CheckSize(const ImageHeader& h, absl::string_view fmt, absl::string_view name,
                       const PhotoReadOptions& o) {
  if (h.width < 1 || h.height < 1 || h.width > kMaxSide || h.height > kMaxSide) {
    return Bad(name, absl::StrCat(fmt, " declares ", h.width, " x ", h.height,
                                  " pixels (each side must be in [1, ", kMaxSide, "])"));
  }
  if (h.width * h.height > o.max_pixels) {
    return Bad(name, absl::StrCat(fmt, " declares ", h.width, " x ", h.height, " pixels (limit ",
                                  o.max_pixels, " pixels)"));
  }
  if (h.width < o.min_side || h.height < o.min_side) {
    return Bad(name, absl::StrCat("image ", h.width, " x ", h.height, " is smaller than ",
                                  o.min_side, " pixels"));
  }
  return absl::OkStatus();
}

// Bounds-checked big/little-endian reads; every caller checks the range first.
const unsigned char* U(absl::string_view d) {
  return reinterpret_cast<const unsigned char*>(d.data());
}
std::uint32_t Be16(const unsigned char* p) { return (std::uint32_t{p[0]} << 8) | p[1]; }
std::uint32_t Be32(const unsigned char* p) {
  return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) |
         p[3];
}

// ---- PNG (PNG specification, 2nd edition: §5 datastream, §11.2.2 IHDR, annex D CRC) ----

std::uint32_t Crc32(const unsigned char* p, std::size_t n) {
  static const std::array<std::uint32_t, 256> table = [] {
    std::array<std::uint32_t, 256> t{};
    for (std::uint32_t i = 0; i < 256; ++i) {
      std::uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  std::uint32_t c = 0xFFFFFFFFu;
  for (std::size_t i = 0; i < n; ++i) c = table[(c ^ p[i]) & 0xFF] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

absl::StatusOr<ImageHeader> PngHeader(absl::string_view d, absl::string_view name,
                                      const PhotoReadOptions& o) {
  const unsigned char* u = U(d);
  // Signature (8), IHDR length (4), type (4), data (13), CRC (4).
  if (d.size() < 33) return Bad(name, "truncated PNG header");
  if (Be32(u + 8) != 13 || std::memcmp(u + 12, "IHDR", 4) != 0) {
    return Bad(name, "PNG does not start with a 13-byte IHDR chunk");
  }
  if (Crc32(u + 12, 17) != Be32(u + 29)) return Bad(name, "PNG IHDR chunk fails its CRC");
  ImageHeader h;
  h.format = ImageFormat::kPng;
  const std::uint32_t w = Be32(u + 16), ht = Be32(u + 20);
  // The specification caps both at 2^31 - 1; anything above is corrupt, not merely large.
  if (w > 0x7FFFFFFFu || ht > 0x7FFFFFFFu) return Bad(name, "PNG IHDR size above 2^31 - 1");
  h.width = w;
  h.height = ht;
  const int depth = u[24], colour = u[25];
  h.bits_per_sample = depth;
  auto depth_in = [depth](std::initializer_list<int> allowed) {
    for (int a : allowed)
      if (a == depth) return true;
    return false;
  };
  bool ok = false;
  switch (colour) {
    case 0:
      h.channels = 1;
      ok = depth_in({1, 2, 4, 8, 16});
      break;
    case 2:
      h.channels = 3;
      ok = depth_in({8, 16});
      break;
    case 3:
      h.channels = 3;
      ok = depth_in({1, 2, 4, 8});
      break;
    case 4:
      h.channels = 2;
      ok = depth_in({8, 16});
      break;
    case 6:
      h.channels = 4;
      ok = depth_in({8, 16});
      break;
    default:
      break;
  }
  if (!ok) {
    return Bad(name, absl::StrCat("PNG colour type ", colour, " with bit depth ", depth,
                                  " is not a valid combination"));
  }
  if (u[26] != 0 || u[27] != 0 || u[28] > 1) {
    return Bad(name, "PNG IHDR has an unknown compression, filter or interlace method");
  }
  if (absl::Status s = CheckSize(h, "PNG", name, o); !s.ok()) return s;

  // The chunk list up to IEND: every length within the data, the image data present. The
  // compressed size then bounds what the image can really hold: deflate codes a run of at most
  // 258 bytes in no fewer than 2 bits, so it never expands more than 1032:1.
  std::size_t pos = 33;
  std::uint64_t idat = 0;
  for (;;) {
    if (d.size() - pos < 12) return Bad(name, "truncated PNG (no IEND chunk)");
    const std::uint32_t len = Be32(u + pos);
    if (len > 0x7FFFFFFFu || len > d.size() - pos - 12) {
      return Bad(name, absl::StrCat("truncated PNG (a chunk of ", len, " bytes at offset ", pos,
                                    " overruns the file)"));
    }
    const unsigned char* type = u + pos + 4;
    if (std::memcmp(type, "IHDR", 4) == 0) return Bad(name, "PNG with a second IHDR chunk");
    if (std::memcmp(type, "IDAT", 4) == 0) idat += len;
    pos += 12 + std::size_t{len};
    if (std::memcmp(type, "IEND", 4) == 0) break;
  }
  if (idat == 0) return Bad(name, "PNG without image data (no IDAT chunk)");
  const std::uint64_t bits_per_pixel =
      static_cast<std::uint64_t>(colour == 3 ? 1 : h.channels) * static_cast<std::uint64_t>(depth);
  const std::uint64_t w64 = static_cast<std::uint64_t>(h.width);
  const std::uint64_t h64 = static_cast<std::uint64_t>(h.height);
  // The least the filtered data can be: whole rows (a filter byte not counted) when not
  // interlaced, the bare pixel bits when interlaced (Adam7 passes have rows of their own).
  const std::uint64_t raw_bytes =
      u[28] == 0 ? h64 * ((w64 * bits_per_pixel + 7) / 8) : (w64 * h64 * bits_per_pixel + 7) / 8;
  if (raw_bytes > 1032 * idat + 1032) {
    return Bad(name, absl::StrCat("PNG declares ", h.width, " x ", h.height, " pixels but has ",
                                  idat, " bytes of compressed data, too few to hold them"));
  }
  return h;
}

// ---- JPEG (ITU-T T.81 annex B: marker segments; B.2.2 frame header; B.2.3 scan header) ----

absl::StatusOr<ImageHeader> JpegHeader(absl::string_view d, absl::string_view name,
                                       const PhotoReadOptions& o) {
  const unsigned char* u = U(d);
  std::size_t pos = 2;  // after SOI
  bool have_frame = false;
  ImageHeader h;
  h.format = ImageFormat::kJpeg;
  for (;;) {
    if (pos >= d.size()) return Bad(name, "truncated JPEG (no scan header)");
    if (u[pos] != 0xFF) {
      return Bad(name, absl::StrCat("JPEG has no marker at offset ", pos, " (corrupt header)"));
    }
    while (pos < d.size() && u[pos] == 0xFF) ++pos;  // a marker may be preceded by fill bytes
    if (pos >= d.size()) return Bad(name, "truncated JPEG (no scan header)");
    const unsigned m = u[pos++];
    const std::size_t at = pos - 2;
    if (m == 0x01) continue;  // TEM: no length
    if (m == 0x00 || m == 0xD8 || m == 0xD9 || (m >= 0xD0 && m <= 0xD7)) {
      return Bad(name, absl::StrCat("JPEG marker 0xFF", absl::Hex(m, absl::kZeroPad2),
                                    " at offset ", at, " before the first scan header"));
    }
    if (d.size() - pos < 2) return Bad(name, "truncated JPEG (segment length)");
    const std::size_t len = Be16(u + pos);
    if (len < 2 || len > d.size() - pos) {
      return Bad(name, absl::StrCat("truncated JPEG (a segment of ", len, " bytes at offset ", at,
                                    " overruns the file)"));
    }
    const unsigned char* seg = u + pos + 2;
    const std::size_t n = len - 2;
    const bool sof = m >= 0xC0 && m <= 0xCF && m != 0xC4 && m != 0xC8 && m != 0xCC;
    if (sof) {
      if (have_frame) return Bad(name, "JPEG with two frame headers");
      // Decoded processes: baseline, extended and progressive, Huffman or arithmetic coded.
      // Lossless (C3, C7, CB, CF) and hierarchical (C5-C7, CD-CF) frames are refused.
      if (m != 0xC0 && m != 0xC1 && m != 0xC2 && m != 0xC9 && m != 0xCA) {
        return Bad(name, absl::StrCat("JPEG process SOF", m - 0xC0,
                                      " (lossless or hierarchical) is not supported"));
      }
      if (n < 6) return Bad(name, "JPEG frame header too short");
      h.bits_per_sample = seg[0];
      h.height = Be16(seg + 1);
      h.width = Be16(seg + 3);
      h.channels = seg[5];
      if (h.bits_per_sample != 8) {
        return Bad(name, absl::StrCat("JPEG with ", h.bits_per_sample,
                                      "-bit samples (only 8-bit JPEG is read)"));
      }
      if (h.height == 0) {
        return Bad(name, "JPEG frame header without a height (DNL marker) is not supported");
      }
      if (h.channels != 1 && h.channels != 3 && h.channels != 4) {
        return Bad(name, absl::StrCat("JPEG with ", h.channels, " components (need 1, 3 or 4)"));
      }
      if (n != 6 + 3 * static_cast<std::size_t>(h.channels)) {
        return Bad(name, "JPEG frame header length disagrees with its component count");
      }
      for (int c = 0; c < h.channels; ++c) {
        const unsigned char* comp = seg + 6 + 3 * c;
        const int hs = comp[1] >> 4, vs = comp[1] & 15;
        if (hs < 1 || hs > 4 || vs < 1 || vs > 4 || comp[2] > 3) {
          return Bad(name,
                     absl::StrCat("JPEG component ", c, " has invalid sampling factors or table"));
        }
        for (int k = 0; k < c; ++k) {
          if (seg[6 + 3 * k] == comp[0]) return Bad(name, "JPEG with two components of one id");
        }
      }
      if (absl::Status s = CheckSize(h, "JPEG", name, o); !s.ok()) return s;
      have_frame = true;
    } else if (m == 0xDA) {  // SOS: the header ends here
      if (!have_frame) return Bad(name, "JPEG scan before its frame header");
      if (n < 1 || seg[0] < 1 || seg[0] > 4 || n != 4 + 2 * static_cast<std::size_t>(seg[0])) {
        return Bad(name, "JPEG scan header is malformed");
      }
      return h;
    } else if (m == 0xC8 || m == 0xDE || m == 0xDF || (m >= 0x02 && m <= 0xBF)) {
      // JPG (reserved), DHP and EXP (hierarchical), RES (reserved).
      return Bad(name, absl::StrCat("JPEG marker 0xFF", absl::Hex(m, absl::kZeroPad2),
                                    " is reserved or hierarchical"));
    }
    // DHT, DAC, DQT, DRI, DNL, APPn, COM, JPGn: skipped by their length.
    pos += len;
  }
}

// ---- TIFF (TIFF 6.0: section 2 structure, sections 3-8 baseline fields, section 15 tiles) ----

class TiffBytes {
 public:
  TiffBytes(absl::string_view d, bool little) : d_(d), le_(little) {}
  bool Has(std::uint64_t off, std::uint64_t n) const {
    return off <= d_.size() && n <= d_.size() - off;
  }
  std::uint32_t U8(std::uint64_t off) const { return U(d_)[off]; }
  std::uint32_t U16(std::uint64_t off) const {
    const unsigned char* p = U(d_) + off;
    return le_ ? (std::uint32_t{p[1]} << 8) | p[0] : Be16(p);
  }
  std::uint32_t U32(std::uint64_t off) const {
    const unsigned char* p = U(d_) + off;
    return le_ ? (std::uint32_t{p[3]} << 24) | (std::uint32_t{p[2]} << 16) |
                     (std::uint32_t{p[1]} << 8) | p[0]
               : Be32(p);
  }

 private:
  absl::string_view d_;
  bool le_;
};

// The unsigned integer values of one IFD entry of type BYTE, SHORT or LONG (at most `max`).
absl::StatusOr<std::vector<std::uint32_t>> TiffValues(const TiffBytes& t, std::uint64_t entry,
                                                      std::uint32_t max, absl::string_view tag,
                                                      absl::string_view name) {
  const std::uint32_t type = t.U16(entry + 2), count = t.U32(entry + 4);
  const std::uint64_t size = type == 1 ? 1 : type == 3 ? 2 : type == 4 ? 4 : 0;
  if (size == 0) {
    return Bad(name,
               absl::StrCat("TIFF ", tag, " has field type ", type, " (need BYTE, SHORT or LONG)"));
  }
  if (count < 1 || count > max) {
    return Bad(name, absl::StrCat("TIFF ", tag, " has ", count, " values"));
  }
  std::uint64_t off = entry + 8;  // values of 4 bytes or less are held in the entry itself
  if (size * count > 4) {
    off = t.U32(entry + 8);
    if (!t.Has(off, size * count)) {
      return Bad(name, absl::StrCat("TIFF ", tag, " values lie beyond the file"));
    }
  }
  std::vector<std::uint32_t> v(count);
  for (std::uint32_t i = 0; i < count; ++i) {
    const std::uint64_t p = off + i * size;
    v[i] = size == 4 ? t.U32(p) : size == 2 ? t.U16(p) : t.U8(p);
  }
  return v;
}

absl::StatusOr<ImageHeader> TiffHeader(absl::string_view d, absl::string_view name,
                                       const PhotoReadOptions& o) {
  if (d.size() < 8) return Bad(name, "truncated TIFF header");
  const TiffBytes t(d, d[0] == 'I');
  const std::uint64_t ifd = t.U32(4);
  if (ifd < 8 || !t.Has(ifd, 2)) return Bad(name, "TIFF first IFD offset lies beyond the file");
  const std::uint32_t entries = t.U16(ifd);
  if (entries == 0) return Bad(name, "TIFF first IFD has no entries");
  // Entries, then the 4-byte offset of the next IFD.
  if (!t.Has(ifd + 2, 12ull * entries + 4)) return Bad(name, "truncated TIFF IFD");

  enum Tag : std::uint32_t {
    kWidth = 256,
    kLength = 257,
    kBits = 258,
    kCompression = 259,
    kStripOffsets = 273,
    kSamples = 277,
    kRowsPerStrip = 278,
    kPlanar = 284,
    kTileWidth = 322,
    kTileLength = 323,
    kTileOffsets = 324,
  };
  struct Field {
    std::uint32_t tag;
    const char* name;
    std::uint32_t max_count;
    std::vector<std::uint32_t> values;
    bool seen = false;
  };
  Field fields[] = {
      {kWidth, "ImageWidth", 1, {}},
      {kLength, "ImageLength", 1, {}},
      {kBits, "BitsPerSample", 4, {}},
      {kCompression, "Compression", 1, {}},
      {kStripOffsets, "StripOffsets", 0xFFFFFFFFu, {}},
      {kSamples, "SamplesPerPixel", 1, {}},
      {kRowsPerStrip, "RowsPerStrip", 1, {}},
      {kPlanar, "PlanarConfiguration", 1, {}},
      {kTileWidth, "TileWidth", 1, {}},
      {kTileLength, "TileLength", 1, {}},
      {kTileOffsets, "TileOffsets", 0xFFFFFFFFu, {}},
  };
  for (std::uint32_t i = 0; i < entries; ++i) {
    const std::uint64_t e = ifd + 2 + 12ull * i;
    const std::uint32_t tag = t.U16(e);
    for (Field& f : fields) {
      if (f.tag != tag) continue;
      if (f.seen) return Bad(name, absl::StrCat("TIFF IFD has two ", f.name, " entries"));
      f.seen = true;
      // Offsets are only checked for presence; reading them all would cost a pass over them.
      const bool offsets = tag == kStripOffsets || tag == kTileOffsets;
      if (offsets) {
        const std::uint32_t type = t.U16(e + 2), count = t.U32(e + 4);
        if ((type != 3 && type != 4) || count == 0) {
          return Bad(name, absl::StrCat("TIFF ", f.name, " is malformed"));
        }
        f.values = {count};
        break;
      }
      absl::StatusOr<std::vector<std::uint32_t>> v = TiffValues(t, e, f.max_count, f.name, name);
      if (!v.ok()) return v.status();
      f.values = std::move(*v);
      break;
    }
  }
  auto get = [&](std::uint32_t tag) -> const Field& {
    for (const Field& f : fields)
      if (f.tag == tag) return f;
    return fields[0];
  };
  auto value = [&](std::uint32_t tag, std::uint32_t fallback) {
    const Field& f = get(tag);
    return f.seen ? f.values[0] : fallback;
  };
  if (!get(kWidth).seen || !get(kLength).seen) {
    return Bad(name, "TIFF without ImageWidth or ImageLength");
  }
  ImageHeader h;
  h.format = ImageFormat::kTiff;
  h.width = value(kWidth, 0);
  h.height = value(kLength, 0);
  const std::uint32_t samples = value(kSamples, 1);
  if (samples < 1 || samples > 4) {
    return Bad(name, absl::StrCat("TIFF with ", samples, " samples per pixel (at most 4)"));
  }
  h.channels = static_cast<int>(samples);
  const Field& bits = get(kBits);
  h.bits_per_sample = static_cast<int>(value(kBits, 1));
  if (bits.seen && bits.values.size() != 1 && bits.values.size() != samples) {
    return Bad(name, "TIFF BitsPerSample count disagrees with SamplesPerPixel");
  }
  for (std::uint32_t b : bits.values) {
    if (b != static_cast<std::uint32_t>(h.bits_per_sample) ||
        (b != 1 && b != 2 && b != 4 && b != 8 && b != 16)) {
      return Bad(name, absl::StrCat("TIFF BitsPerSample ", b,
                                    " (need 1, 2, 4, 8 or 16, the same "
                                    "for every sample)"));
    }
  }
  const std::uint32_t compression = value(kCompression, 1);
  // None, LZW, JPEG, Deflate (both codes), PackBits.
  if (compression != 1 && compression != 5 && compression != 7 && compression != 8 &&
      compression != 32946 && compression != 32773) {
    return Bad(name, absl::StrCat("TIFF compression ", compression, " is not supported"));
  }
  const std::uint32_t planar = value(kPlanar, 1);
  if (planar != 1 && planar != 2) {
    return Bad(name, absl::StrCat("TIFF PlanarConfiguration ", planar));
  }
  if (absl::Status s = CheckSize(h, "TIFF", name, o); !s.ok()) return s;
  const bool tiled = get(kTileWidth).seen || get(kTileLength).seen || get(kTileOffsets).seen;
  if (tiled) {
    if (!get(kTileWidth).seen || !get(kTileLength).seen || !get(kTileOffsets).seen) {
      return Bad(name, "TIFF tiles need TileWidth, TileLength and TileOffsets");
    }
    // A tile covers at most the image rounded up to the 16-pixel tile grid, so the decoder's
    // tile buffer is bounded by the image size.
    const std::int64_t tw = value(kTileWidth, 0), tl = value(kTileLength, 0);
    if (tw < 1 || tl < 1 || tw > (h.width + 15) / 16 * 16 || tl > (h.height + 15) / 16 * 16) {
      return Bad(name, absl::StrCat("TIFF tile ", tw, " x ", tl, " does not fit a ", h.width, " x ",
                                    h.height, " image"));
    }
  } else {
    if (!get(kStripOffsets).seen) return Bad(name, "TIFF without StripOffsets");
    if (value(kRowsPerStrip, 1) == 0) return Bad(name, "TIFF RowsPerStrip 0");
  }
  return h;
}

}  // namespace

absl::StatusOr<ImageHeader> ReadImageHeader(absl::string_view d, absl::string_view name,
                                            const PhotoReadOptions& o) {
  if (absl::Status s = o.Validate(); !s.ok()) return s;
  auto starts = [&](const char* sig, std::size_t n) {
    return d.size() >= n && std::memcmp(d.data(), sig, n) == 0;
  };
  if (d.empty()) return Bad(name, "empty file");
  if (starts("\x89PNG\r\n\x1a\n", 8)) return PngHeader(d, name, o);
  if (starts("\xff\xd8\xff", 3)) return JpegHeader(d, name, o);
  if (starts("II*\0", 4) || starts("MM\0*", 4)) return TiffHeader(d, name, o);
  return Bad(name, "not a PNG, JPEG or TIFF image (unknown file signature)");
}

std::int64_t PixelDecoderRunsForTesting() { return g_decoder_runs.load(); }

absl::Status PhotoReadOptions::Validate() const {
  if (max_pixels < 1) return absl::InvalidArgumentError(absl::StrCat("max_pixels ", max_pixels));
  if (max_file_bytes < 1) {
    return absl::InvalidArgumentError(absl::StrCat("max_file_bytes ", max_file_bytes));
  }
  if (min_side < 1) return absl::InvalidArgumentError(absl::StrCat("min_side ", min_side));
  return absl::OkStatus();
}

absl::StatusOr<Photo> DecodePhoto(absl::string_view data, absl::string_view name,
                                  const PhotoReadOptions& o) {
  if (absl::Status s = o.Validate(); !s.ok()) return s;
  if (data.empty()) return Bad(name, "empty file");
  if (static_cast<std::int64_t>(data.size()) > o.max_file_bytes) {
    return absl::InvalidArgumentError(
        absl::StrCat(name, ": ", data.size(), " bytes (limit ", o.max_file_bytes, ")"));
  }
  // Nothing reaches the decoder before its header has been parsed and its size bounded.
  absl::StatusOr<ImageHeader> header = ReadImageHeader(data, name, o);
  if (!header.ok()) return header.status();
  g_decoder_runs.fetch_add(1);
  absl::StatusOr<Photo> p;
  switch (header->format) {
    case ImageFormat::kPng:
      p = internal::DecodePng(data, name);
      break;
    case ImageFormat::kJpeg:
      p = internal::DecodeJpeg(data, name);
      break;
    case ImageFormat::kTiff:
      p = internal::DecodeTiff(data, name);
      break;
  }
  if (!p.ok()) return p.status();
  // The decoder must have read the image our parser sized, not another one in the same file;
  // a 16-bit TIFF with an Orientation of 5-8 may be the same image turned.
  const bool as_declared = p->width == header->width && p->height == header->height;
  const bool transposed = p->width == header->height && p->height == header->width;
  if (!as_declared && !transposed) {
    return absl::InvalidArgumentError(absl::StrCat(name, ": decoded ", p->width, " x ", p->height,
                                                   " pixels, the header declares ", header->width,
                                                   " x ", header->height));
  }
  if (absl::Status s = p->Validate(); !s.ok()) {
    return absl::InternalError(
        absl::StrCat(name, ": decoder gave an invalid photo: ", s.message()));
  }
  return p;
}

absl::StatusOr<Photo> ReadPhoto(const std::string& path, const PhotoReadOptions& o) {
  absl::StatusOr<std::string> bytes =
      ReadFileToString(path, static_cast<std::size_t>(std::max<std::int64_t>(1, o.max_file_bytes)));
  if (!bytes.ok()) return bytes.status();
  return DecodePhoto(*bytes, path, o);
}

absl::Status PhotoWriteOptions::Validate() const {
  if (jpeg_quality < 1 || jpeg_quality > 100) {
    return absl::InvalidArgumentError(absl::StrCat("jpeg_quality ", jpeg_quality, " (1-100)"));
  }
  if (png_compression < 0 || png_compression > 9) {
    return absl::InvalidArgumentError(absl::StrCat("png_compression ", png_compression, " (0-9)"));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::string> EncodePhoto(const Photo& photo, absl::string_view format,
                                        const PhotoWriteOptions& o) {
  if (absl::Status s = o.Validate(); !s.ok()) return s;
  if (absl::Status s = photo.Validate(); !s.ok()) return s;
  const std::string f = absl::AsciiStrToLower(format);
  if (f == "png") return internal::EncodePng(photo, o.png_compression);
  if (f == "jpg" || f == "jpeg") return internal::EncodeJpeg(photo, o.jpeg_quality);
  if (f == "tif" || f == "tiff") return internal::EncodeTiff(photo);
  return absl::InvalidArgumentError(
      absl::StrCat("image format '", format, "' is not png, jpg or tiff"));
}

absl::Status WritePhoto(const std::string& path, const Photo& photo) {
  const std::size_t dot = path.find_last_of('.');
  if (dot == std::string::npos || path.find('/', dot) != std::string::npos) {
    return absl::InvalidArgumentError(
        absl::StrCat("image path '", path, "' has no extension (.png, .jpg or .tiff)"));
  }
  absl::StatusOr<std::string> bytes = EncodePhoto(photo, path.substr(dot + 1));
  if (!bytes.ok()) return bytes.status();
  return WriteFileAtomic(path, *bytes);
}

}  // namespace inkcell::inspection
