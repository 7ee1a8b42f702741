// Image reading: round trips of every supported format, a malformed-image corpus, and hand-built
// files of a few hundred bytes whose headers declare huge or unparseable images: they are refused
// before the pixel decoder ever runs.
#include "services/inspection/core/image_io.h"

#include <cstdint>
#include <cstring>
#include <initializer_list>
#include <string>
#include <vector>

#include "gtest/gtest.h"

namespace inkcell::inspection {
namespace {

Photo Gradient(int w, int h, int channels, int bits) {
  Photo p = MakePhoto(w, h, channels, bits);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < channels; ++c) {
        const std::size_t i = (static_cast<std::size_t>(y) * w + x) * channels + c;
        const int v = (x * 7 + y * 3 + c * 50) % 256;
        if (bits == 8) {
          p.data[i] = static_cast<std::uint8_t>(v);
        } else {
          const std::uint16_t s = static_cast<std::uint16_t>(v * 257 + 1);
          std::memcpy(p.data.data() + 2 * i, &s, 2);
        }
      }
  return p;
}

TEST(ImageIoTest, LosslessRoundTrips) {
  for (const char* fmt : {"png", "tiff"}) {
    for (int channels : {1, 3}) {
      for (int bits : {8, 16}) {
        const Photo p = Gradient(37, 21, channels, bits);
        auto bytes = EncodePhoto(p, fmt);
        ASSERT_TRUE(bytes.ok()) << bytes.status();
        auto back = DecodePhoto(*bytes, "x");
        ASSERT_TRUE(back.ok()) << fmt << " " << back.status();
        EXPECT_EQ(back->channels, channels);
        EXPECT_EQ(back->bit_depth, bits);
        EXPECT_EQ(back->data, p.data) << fmt << " channels " << channels << " bits " << bits;
      }
    }
  }
}

TEST(ImageIoTest, JpegIsReadAndSixteenBitJpegRefused) {
  const Photo p = Gradient(64, 48, 3, 8);
  auto bytes = EncodePhoto(p, "jpg");
  ASSERT_TRUE(bytes.ok());
  auto back = DecodePhoto(*bytes, "x.jpg");
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->width, 64);
  EXPECT_EQ(back->channels, 3);
  EXPECT_FALSE(EncodePhoto(Gradient(8, 8, 3, 16), "jpg").ok());
  EXPECT_FALSE(EncodePhoto(p, "bmp").ok());
}

TEST(ImageIoTest, MalformedCorpusGivesClearErrors) {
  const std::string png = *EncodePhoto(Gradient(40, 30, 3, 8), "png");
  const std::string jpg = *EncodePhoto(Gradient(40, 30, 3, 8), "jpg");
  const std::string tif = *EncodePhoto(Gradient(40, 30, 3, 8), "tiff");
  std::string huge = png;  // IHDR claims 100000 × 100000
  for (int k : {16, 20}) {
    huge[k] = 0;
    huge[k + 1] = 1;
    huge[k + 2] = static_cast<char>(0x86);
    huge[k + 3] = static_cast<char>(0xA0);
  }
  std::string flipped = png;
  for (std::size_t i = 60; i < flipped.size(); i += 7) flipped[i] ^= 0x5A;
  const std::pair<const char*, std::string> corpus[] = {
      {"empty", ""},
      {"text", "hello, I am not an image"},
      {"bmp", "BM\x36\x00\x00\x00"},
      {"png signature only", png.substr(0, 8)},
      {"png truncated header", png.substr(0, 20)},
      {"png truncated data", png.substr(0, png.size() / 2)},
      {"png huge", huge},
      {"png corrupt", flipped},
      {"jpeg truncated", jpg.substr(0, 40)},
      {"tiff truncated", tif.substr(0, 16)},
      {"tiny", *EncodePhoto(Gradient(4, 4, 1, 8), "png")},
  };
  for (const auto& [name, bytes] : corpus) {
    // The decoder libraries print nothing of their own: our one-line error is the only output.
    ::testing::internal::CaptureStderr();
    auto r = DecodePhoto(bytes, name);
    EXPECT_EQ(::testing::internal::GetCapturedStderr(), "") << name;
    EXPECT_FALSE(r.ok()) << name;
    if (!r.ok()) {
      EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << name;
      EXPECT_NE(std::string(r.status().message()).find(name), std::string::npos)
          << name << ": " << r.status();
    }
  }
  EXPECT_EQ(ReadPhoto("/nonexistent/x.png").status().code(), absl::StatusCode::kNotFound);
}

// ---- Hand-built files (written from the format specifications, independently of the parser) --

void Put16(std::string& s, std::uint32_t v, bool big = true) {
  if (big) {
    s += static_cast<char>(v >> 8);
    s += static_cast<char>(v);
  } else {
    s += static_cast<char>(v);
    s += static_cast<char>(v >> 8);
  }
}
void Put32(std::string& s, std::uint32_t v, bool big = true) {
  if (big) {
    Put16(s, v >> 16);
    Put16(s, v & 0xFFFF);
  } else {
    Put16(s, v & 0xFFFF, false);
    Put16(s, v >> 16, false);
  }
}

std::uint32_t BitwiseCrc(const std::string& bytes) {
  std::uint32_t c = 0xFFFFFFFFu;
  for (unsigned char b : bytes) {
    c ^= b;
    for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xEDB88320u & (0u - (c & 1)));
  }
  return ~c;
}

std::string PngChunk(const std::string& type, const std::string& data) {
  std::string s;
  Put32(s, static_cast<std::uint32_t>(data.size()));
  s += type + data;
  Put32(s, BitwiseCrc(type + data));
  return s;
}

// Signature, IHDR (RGB, 8 bits), one IDAT of `idat_bytes` zero bytes, IEND.
std::string Png(std::uint32_t w, std::uint32_t h, std::size_t idat_bytes = 16, int colour = 2,
                int depth = 8) {
  std::string ihdr;
  Put32(ihdr, w);
  Put32(ihdr, h);
  ihdr += static_cast<char>(depth);
  ihdr += static_cast<char>(colour);
  ihdr += std::string(3, '\0');
  return std::string("\x89PNG\r\n\x1a\n", 8) + PngChunk("IHDR", ihdr) +
         PngChunk("IDAT", std::string(idat_bytes, '\0')) + PngChunk("IEND", "");
}

std::string JpegSegment(unsigned marker, const std::string& body) {
  std::string s = "\xFF";
  s += static_cast<char>(marker);
  Put16(s, static_cast<std::uint32_t>(body.size() + 2));
  return s + body;
}

// SOI, APP0 (JFIF), DQT, SOFn with `components` components (first 2x2 sampled), SOS, a few bytes
// of entropy-coded data, EOI.
std::string Jpeg(std::uint32_t w, std::uint32_t h, unsigned sof = 0xC0, int precision = 8,
                 int components = 3) {
  std::string s = "\xFF\xD8";
  s += JpegSegment(0xE0, std::string("JFIF\0\x01\x02\0\0\x01\0\x01\0\0", 14));
  s += JpegSegment(0xDB, std::string(1, '\0') + std::string(64, '\x01'));
  std::string frame;
  frame += static_cast<char>(precision);
  Put16(frame, h);
  Put16(frame, w);
  frame += static_cast<char>(components);
  for (int c = 0; c < components; ++c) {
    frame += static_cast<char>(c + 1);
    frame += static_cast<char>(c == 0 ? 0x22 : 0x11);
    frame += '\0';
  }
  s += JpegSegment(sof, frame);
  std::string scan;
  scan += static_cast<char>(components);
  for (int c = 0; c < components; ++c) {
    scan += static_cast<char>(c + 1);
    scan += '\0';
  }
  scan += std::string("\x00\x3F\x00", 3);
  s += JpegSegment(0xDA, scan);
  return s + std::string(32, '\x55') + "\xFF\xD9";
}

struct TiffEntry {
  std::uint16_t tag, type;
  std::uint32_t count, value;  // value held in the entry (SHORT left-justified)
};

// Header and one IFD at offset 8 (next IFD 0), then `tail` bytes of "strip data".
std::string Tiff(bool big, const std::vector<TiffEntry>& entries, std::size_t tail = 64) {
  std::string s = big ? std::string("MM\0*", 4) : std::string("II*\0", 4);
  Put32(s, 8, big);
  Put16(s, static_cast<std::uint32_t>(entries.size()), big);
  for (const TiffEntry& e : entries) {
    Put16(s, e.tag, big);
    Put16(s, e.type, big);
    Put32(s, e.count, big);
    if (e.type == 3 && e.count == 1) {
      Put16(s, e.value, big);
      Put16(s, 0, big);
    } else {
      Put32(s, e.value, big);
    }
  }
  Put32(s, 0, big);
  return s + std::string(tail, '\0');
}

// A strip TIFF of w x h, 8-bit grey, uncompressed, one strip at the end of the IFD.
std::vector<TiffEntry> GreyStrip(std::uint32_t w, std::uint32_t h, std::uint16_t size_type = 4) {
  return {{256, size_type, 1, w}, {257, size_type, 1, h}, {258, 3, 1, 8},
          {259, 3, 1, 1},         {262, 3, 1, 1},         {273, 4, 1, 8 + 2 + 9 * 12 + 4},
          {277, 3, 1, 1},         {278, 4, 1, h},         {279, 4, 1, w * h}};
}

std::vector<TiffEntry> With(std::vector<TiffEntry> e, TiffEntry replace_or_add) {
  for (TiffEntry& x : e) {
    if (x.tag == replace_or_add.tag) {
      x = replace_or_add;
      return e;
    }
  }
  e.push_back(replace_or_add);
  return e;
}

std::vector<TiffEntry> Without(std::vector<TiffEntry> e, std::uint16_t tag) {
  std::vector<TiffEntry> out;
  for (const TiffEntry& x : e)
    if (x.tag != tag) out.push_back(x);
  return out;
}

// Every file is refused with INVALID_ARGUMENT naming it and `why`, and the decoder never ran.
void ExpectRefusedBeforeDecoding(const std::vector<std::pair<std::string, std::string>>& corpus,
                                 const std::string& why) {
  for (const auto& [name, bytes] : corpus) {
    const std::int64_t runs = PixelDecoderRunsForTesting();
    auto header = ReadImageHeader(bytes, name);
    EXPECT_FALSE(header.ok()) << name;
    auto photo = DecodePhoto(bytes, name);
    ASSERT_FALSE(photo.ok()) << name;
    EXPECT_EQ(photo.status().code(), absl::StatusCode::kInvalidArgument) << name;
    const std::string msg(photo.status().message());
    EXPECT_EQ(msg.rfind(name + ": ", 0), 0u) << msg;
    EXPECT_NE(msg.find(why), std::string::npos) << name << ": " << msg;
    EXPECT_EQ(PixelDecoderRunsForTesting(), runs) << name << " reached the decoder";
  }
}

TEST(ImageIoTest, TinyFilesDeclaringHugeImagesAreRefusedBeforeTheDecoderRuns) {
  const std::vector<std::pair<std::string, std::string>> huge = {
      {"png 60000x60000", Png(60000, 60000)},
      {"png 2^31-1 wide", Png(0x7FFFFFFF, 1)},
      {"jpeg baseline 65535x65535", Jpeg(65535, 65535)},
      {"jpeg progressive 20000x20000", Jpeg(20000, 20000, 0xC2)},
      {"jpeg arithmetic 65535x1200", Jpeg(65535, 1200, 0xC9, 8, 1)},
      {"tiff le 60000x60000", Tiff(false, GreyStrip(60000, 60000))},
      {"tiff be 60000x60000", Tiff(true, GreyStrip(60000, 60000))},
      {"tiff be short 40000x40000", Tiff(true, GreyStrip(40000, 40000, 3))},
      {"tiff le 70000x10", Tiff(false, GreyStrip(70000, 10))},
  };
  for (const auto& [name, bytes] : huge) EXPECT_LT(bytes.size(), 400u) << name;
  // Above 65535 on a side is refused as such; otherwise the pixel limit names itself.
  ExpectRefusedBeforeDecoding({huge[0], huge[2], huge[3], huge[4], huge[5], huge[6], huge[7]},
                              "limit 67108864 pixels");
  ExpectRefusedBeforeDecoding({huge[1], huge[8]}, "each side must be in [1, 65535]");
  // The options' limit is the one applied.
  PhotoReadOptions small;
  small.max_pixels = 100 * 100;
  auto r = DecodePhoto(Jpeg(101, 100), "j", small);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(std::string(r.status().message()).find("101 x 100 pixels (limit 10000"),
            std::string::npos)
      << r.status();
}

TEST(ImageIoTest, PngTooShortToHoldItsDeclaredPixelsIsRefusedBeforeTheDecoderRuns) {
  // 8000 x 8000 RGB is within the pixel limit, but 16 bytes of deflate data can expand to at
  // most ~16 KB, not 192 MB: the file cannot be what it claims.
  ExpectRefusedBeforeDecoding({{"png 8000x8000 in 16 bytes", Png(8000, 8000)}},
                              "too few to hold them");
  EXPECT_TRUE(ReadImageHeader(Png(64, 64, 13000), "enough").ok());
}

TEST(ImageIoTest, UnparseableHeadersAreRefusedBeforeTheDecoderRuns) {
  std::string bad_crc = Png(64, 64, 13000);
  bad_crc[20] ^= 1;
  std::string second_ihdr = Png(64, 64, 13000);
  second_ihdr.insert(33, second_ihdr.substr(8, 25));
  std::string no_iend = Png(64, 64, 13000);
  no_iend.resize(no_iend.size() - 12);
  std::string overrun = Png(64, 64, 13000);
  overrun[36] = 0x7F;  // the IDAT length's high byte
  const std::string jpg = Jpeg(64, 64);
  std::string jpeg_overrun = jpg;
  jpeg_overrun[4] = '\x7F';  // APP0 length 0x7F10
  std::string jpeg_no_frame = std::string("\xFF\xD8", 2) + jpg.substr(jpg.find("\xFF\xDA"));
  std::string jpeg_two_frames = jpg;
  const std::size_t sof = jpg.find("\xFF\xC0");
  jpeg_two_frames.insert(sof, jpg.substr(sof, 19));
  std::string jpeg_eoi_first = std::string("\xFF\xD8\xFF\xD9", 4) + jpg.substr(2);
  std::string jpeg_garbage = jpg.substr(0, 2) + "\xFF\xE0\x00\x10zzzzzzzzzzzzzz" + "zz";
  const std::vector<TiffEntry> strip = GreyStrip(64, 64);
  ExpectRefusedBeforeDecoding(
      {
          {"png bad crc", bad_crc},
          {"png second ihdr", second_ihdr},
          {"png no iend", no_iend},
          {"png chunk overrun", overrun},
          {"png no idat",
           std::string("\x89PNG\r\n\x1a\n", 8) + Png(64, 64).substr(8, 25) + PngChunk("IEND", "")},
          {"png colour 2 depth 4", Png(64, 64, 13000, 2, 4)},
          {"png zero width", Png(0, 64, 13000)},
          {"jpeg segment overrun", jpeg_overrun},
          {"jpeg scan without frame", jpeg_no_frame},
          {"jpeg two frames", jpeg_two_frames},
          {"jpeg eoi first", jpeg_eoi_first},
          {"jpeg truncated in header", jpg.substr(0, 30)},
          {"jpeg garbage after segment", jpeg_garbage},
          {"jpeg lossless", Jpeg(64, 64, 0xC3)},
          {"jpeg hierarchical", Jpeg(64, 64, 0xC5)},
          {"jpeg 12-bit", Jpeg(64, 64, 0xC1, 12)},
          {"jpeg 2 components", Jpeg(64, 64, 0xC0, 8, 2)},
          {"jpeg zero height (DNL)", Jpeg(64, 0)},
          {"tiff ifd beyond file", Tiff(false, strip).replace(4, 1, "\xF0")},
          {"tiff truncated ifd", Tiff(false, strip, 0).substr(0, 60)},
          {"tiff no width", Tiff(true, Without(strip, 256))},
          {"tiff no strips", Tiff(true, Without(strip, 273))},
          {"tiff two widths", Tiff(false, With(strip, {300, 3, 1, 1}))
                                  .replace(8 + 2 + 9 * 12, 2, std::string("\x00\x01", 2))},
          {"tiff 255 samples", Tiff(false, With(strip, {277, 3, 1, 255}))},
          {"tiff 32-bit samples", Tiff(false, With(strip, {258, 3, 1, 32}))},
          {"tiff float width", Tiff(false, With(strip, {256, 11, 1, 0x42800000}))},
          {"tiff ojpeg", Tiff(true, With(strip, {259, 3, 1, 6}))},
          {"tiff huge tiles",
           Tiff(false, With(With(With(Without(strip, 273), {322, 4, 1, 65536}), {323, 4, 1, 65536}),
                            {324, 4, 1, 200}))},
          {"tiff tiles without offsets",
           Tiff(false, With(With(strip, {322, 3, 1, 64}), {323, 3, 1, 64}))},
          {"tiff rows per strip 0", Tiff(true, With(strip, {278, 4, 1, 0}))},
          {"tiff bits beyond file", Tiff(false, With(strip, {258, 3, 3, 0xFFFFFF00}))},
      },
      "");
}

TEST(ImageIoTest, TiffWhoseOrientationTransposesItDecodes) {
  // Found by the image_decode fuzzer: a TIFF with Orientation 5-8 decodes transposed (8 x 9 for a
  // declared 9 x 8); that is the declared image, turned, not another one.
  std::vector<TiffEntry> e = GreyStrip(9, 8);
  e.push_back({274, 3, 1, 8});  // Orientation: rotate 90 degrees
  e = With(e, {273, 4, 1, 8 + 2 + 10 * 12 + 4});
  std::string tiff = Tiff(false, e, 0);
  for (int i = 0; i < 72; ++i) tiff += static_cast<char>(i * 3);
  auto p = DecodePhoto(tiff, "turned.tiff");
  ASSERT_TRUE(p.ok()) << p.status();
  EXPECT_EQ(static_cast<std::int64_t>(p->width) * p->height, 72);
  EXPECT_TRUE((p->width == 9 && p->height == 8) || (p->width == 8 && p->height == 9));
}

TEST(ImageIoTest, HeadersOfRealFilesOfEveryFormatMatchWhatDecodes) {
  for (const char* fmt : {"png", "jpg", "tiff"}) {
    for (int channels : {1, 3}) {
      for (int bits : {8, 16}) {
        if (std::string(fmt) == "jpg" && bits == 16) continue;
        const Photo p = Gradient(45, 27, channels, bits);
        auto bytes = EncodePhoto(p, fmt);
        ASSERT_TRUE(bytes.ok()) << bytes.status();
        auto h = ReadImageHeader(*bytes, "x");
        ASSERT_TRUE(h.ok()) << fmt << " " << h.status();
        EXPECT_EQ(h->width, 45) << fmt;
        EXPECT_EQ(h->height, 27) << fmt;
        EXPECT_EQ(h->channels, channels) << fmt;
        EXPECT_EQ(h->bits_per_sample, bits) << fmt;
        const std::int64_t runs = PixelDecoderRunsForTesting();
        auto back = DecodePhoto(*bytes, "x");
        ASSERT_TRUE(back.ok()) << fmt << " " << back.status();
        EXPECT_EQ(back->width, 45);
        EXPECT_EQ(PixelDecoderRunsForTesting(), runs + 1);
      }
    }
  }
  // Hand-built headers of plausible files parse too (both TIFF byte orders, SHORT sizes, fill
  // bytes before a JPEG marker).
  EXPECT_TRUE(ReadImageHeader(Tiff(false, GreyStrip(64, 48, 3)), "t").ok());
  auto be = ReadImageHeader(Tiff(true, GreyStrip(64, 48)), "t");
  ASSERT_TRUE(be.ok()) << be.status();
  EXPECT_EQ(be->width, 64);
  EXPECT_EQ(be->height, 48);
  std::string filled = Jpeg(640, 480);
  filled.insert(filled.find("\xFF\xC0"), "\xFF\xFF");
  auto j = ReadImageHeader(filled, "j");
  ASSERT_TRUE(j.ok()) << j.status();
  EXPECT_EQ(j->format, ImageFormat::kJpeg);
  EXPECT_EQ(j->width, 640);
  EXPECT_EQ(j->height, 480);
}

}  // namespace
}  // namespace inkcell::inspection
