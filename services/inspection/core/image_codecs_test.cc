// Our image decoders and encoders (image_codecs.h, on libpng, libjpeg-turbo and libtiff) against
// an independent implementation of the same formats, OpenCV's imgcodecs: files written by each
// are read by the other, and the pixels must agree exactly (lossless formats) or be the same
// decode of the same bytes (JPEG). The product does not link imgcodecs; only this test does.
// clang-format off
#include <cstdio>  // jpeglib.h needs FILE and size_t first
#include <jpeglib.h>
// clang-format on
#include <png.h>
#include <tiffio.h>

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <random>
#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "gtest/gtest.h"
#include "opencv2/core.hpp"
#include "opencv2/imgcodecs.hpp"
#include "services/inspection/core/image_io.h"

namespace inkcell::inspection {
namespace {

// A textured photo: a gradient plus seeded noise, so that compression has real work.
Photo Texture(int w, int h, int channels, int bits, unsigned seed) {
  Photo p = MakePhoto(w, h, channels, bits);
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> noise(0, 40);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      for (int c = 0; c < channels; ++c) {
        const double v =
            (x * 3.0 + y * 2.0 + c * 50) / (3.0 * w + 2.0 * h + 100) * 200 + noise(rng);
        const std::size_t i = (static_cast<std::size_t>(y) * w + x) * channels + c;
        if (bits == 16) {
          const auto s = static_cast<std::uint16_t>(v * 257 + x % 7);
          std::memcpy(p.data.data() + 2 * i, &s, 2);
        } else {
          p.data[i] = static_cast<std::uint8_t>(v);
        }
      }
    }
  }
  return p;
}

// OpenCV's view of a photo (RGB → BGR), and back.
cv::Mat ToMat(const Photo& p) {
  const int type = CV_MAKETYPE(p.bit_depth == 16 ? CV_16U : CV_8U, p.channels);
  cv::Mat m(p.height, p.width, type, const_cast<std::uint8_t*>(p.data.data()));
  cv::Mat out;
  if (p.channels == 3) {
    cv::Mat planes[3];
    cv::split(m, planes);
    std::swap(planes[0], planes[2]);
    cv::merge(planes, 3, out);
  } else {
    out = m.clone();
  }
  return out;
}

std::string Encode(const cv::Mat& m, const char* ext, std::vector<int> params = {}) {
  std::vector<unsigned char> buf;
  EXPECT_TRUE(cv::imencode(ext, m, buf, params)) << ext;
  return std::string(buf.begin(), buf.end());
}

// Exact comparison of a photo with an OpenCV decode (BGR order for colour).
void ExpectSame(const Photo& p, const cv::Mat& m, const std::string& what) {
  ASSERT_FALSE(m.empty()) << what;
  ASSERT_EQ(p.width, m.cols) << what;
  ASSERT_EQ(p.height, m.rows) << what;
  ASSERT_EQ(p.channels, m.channels()) << what;
  ASSERT_EQ(p.bit_depth == 16 ? CV_16U : CV_8U, m.depth()) << what;
  const cv::Mat ours = ToMat(p);
  EXPECT_EQ(cv::norm(ours, m, cv::NORM_INF), 0.0) << what;
}

TEST(ImageCodecsTest, FilesWrittenByOpenCvDecodeToOpenCvsPixels) {
  for (int channels : {1, 3}) {
    for (int bits : {8, 16}) {
      const Photo src = Texture(67, 41, channels, bits, 7u + channels + bits);
      const cv::Mat m = ToMat(src);
      const std::string label = std::to_string(channels) + "ch " + std::to_string(bits) + "bit";
      for (const char* ext : {".png", ".tiff"}) {
        const std::string bytes = Encode(m, ext);
        auto ours = DecodePhoto(bytes, ext);
        ASSERT_TRUE(ours.ok()) << ext << " " << label << ": " << ours.status();
        ExpectSame(*ours,
                   cv::imdecode(std::vector<unsigned char>(bytes.begin(), bytes.end()),
                                cv::IMREAD_UNCHANGED),
                   std::string(ext) + " " + label);
        ExpectSame(*ours, m, std::string(ext) + " " + label + " (the source)");
      }
      if (bits == 8) {
        for (bool progressive : {false, true}) {
          const std::string bytes = Encode(
              m, ".jpg",
              {cv::IMWRITE_JPEG_QUALITY, 80, cv::IMWRITE_JPEG_PROGRESSIVE, progressive ? 1 : 0});
          auto ours = DecodePhoto(bytes, "x.jpg");
          ASSERT_TRUE(ours.ok()) << label << ": " << ours.status();
          ExpectSame(*ours,
                     cv::imdecode(std::vector<unsigned char>(bytes.begin(), bytes.end()),
                                  cv::IMREAD_UNCHANGED),
                     "jpg " + label + (progressive ? " progressive" : ""));
        }
      }
    }
  }
}

TEST(ImageCodecsTest, AlphaIsDropped) {
  for (int bits : {8, 16}) {
    const Photo rgb = Texture(33, 20, 3, bits, 3);
    cv::Mat bgr = ToMat(rgb), bgra;
    cv::Mat alpha(bgr.rows, bgr.cols, bgr.depth(), cv::Scalar(bits == 16 ? 1000 : 77));
    cv::Mat planes[4];
    cv::split(bgr, planes);
    planes[3] = alpha;
    cv::merge(planes, 4, bgra);
    for (const char* ext : {".png", ".tiff"}) {
      auto ours = DecodePhoto(Encode(bgra, ext), ext);
      ASSERT_TRUE(ours.ok()) << ext << ": " << ours.status();
      ExpectSame(*ours, bgr, std::string(ext) + " RGBA " + std::to_string(bits));
    }
  }
}

TEST(ImageCodecsTest, FilesWeWriteDecodeToTheSamePixelsInOpenCv) {
  for (int channels : {1, 3}) {
    for (int bits : {8, 16}) {
      const Photo src = Texture(52, 37, channels, bits, 11u + channels * bits);
      for (const char* fmt : {"png", "tiff"}) {
        auto bytes = EncodePhoto(src, fmt);
        ASSERT_TRUE(bytes.ok()) << bytes.status();
        const cv::Mat theirs = cv::imdecode(
            std::vector<unsigned char>(bytes->begin(), bytes->end()), cv::IMREAD_UNCHANGED);
        ExpectSame(src, theirs,
                   std::string(fmt) + " " + std::to_string(channels) + "ch " +
                       std::to_string(bits) + "bit");
      }
      if (bits == 8) {
        PhotoWriteOptions o;
        o.jpeg_quality = 70;
        auto bytes = EncodePhoto(src, "jpg", o);
        ASSERT_TRUE(bytes.ok()) << bytes.status();
        auto ours = DecodePhoto(*bytes, "x.jpg");
        ASSERT_TRUE(ours.ok()) << ours.status();
        ExpectSame(*ours,
                   cv::imdecode(std::vector<unsigned char>(bytes->begin(), bytes->end()),
                                cv::IMREAD_UNCHANGED),
                   "our jpg " + std::to_string(channels) + "ch");
        // The same libjpeg settings as OpenCV's writer at that quality: the same pixels.
        const std::string cv_jpg = Encode(ToMat(src), ".jpg", {cv::IMWRITE_JPEG_QUALITY, 70});
        ExpectSame(*ours,
                   cv::imdecode(std::vector<unsigned char>(cv_jpg.begin(), cv_jpg.end()),
                                cv::IMREAD_UNCHANGED),
                   "our jpg vs OpenCV's at quality 70, " + std::to_string(channels) + "ch");
      }
    }
  }
}

TEST(ImageCodecsTest, TruncatedAndCorruptDataIsRefusedNotPadded) {
  const Photo src = Texture(64, 64, 3, 8, 5);
  for (const char* fmt : {"png", "jpg", "tiff"}) {
    auto bytes = EncodePhoto(src, fmt);
    ASSERT_TRUE(bytes.ok()) << bytes.status();
    // Cut inside the pixel data: libjpeg alone would fill the missing rows with grey.
    const std::string cut = bytes->substr(0, bytes->size() * 2 / 3);
    auto p = DecodePhoto(cut, "cut");
    EXPECT_EQ(p.status().code(), absl::StatusCode::kInvalidArgument) << fmt;
    EXPECT_TRUE(absl::StartsWith(p.status().message(), "cut: ")) << p.status();
    // Bytes flipped in the middle of the data.
    std::string flipped = *bytes;
    for (std::size_t i = flipped.size() / 2; i < flipped.size() / 2 + 64; ++i) flipped[i] ^= 0x5A;
    auto q = DecodePhoto(flipped, "flipped");
    if (std::string(fmt) == "png") {
      // zlib's and the chunk's CRC catch it.
      EXPECT_EQ(q.status().code(), absl::StatusCode::kInvalidArgument) << fmt;
    } else {
      // JPEG and LZW have no checksum: either refused or decoded to the right size.
      if (q.ok()) {
        EXPECT_EQ(q->width, 64) << fmt;
      }
    }
  }
}

TEST(ImageCodecsTest, WriteOptionsAreChecked) {
  const Photo src = Texture(16, 16, 1, 8, 1);
  PhotoWriteOptions o;
  o.jpeg_quality = 0;
  EXPECT_EQ(EncodePhoto(src, "jpg", o).status().code(), absl::StatusCode::kInvalidArgument);
  o = {};
  o.png_compression = 10;
  EXPECT_EQ(EncodePhoto(src, "png", o).status().code(), absl::StatusCode::kInvalidArgument);
  // A higher zlib level writes a smaller file of the same pixels.
  const Photo tex = Texture(200, 120, 3, 8, 2);
  o = {};
  o.png_compression = 9;
  auto small = EncodePhoto(tex, "png", o);
  auto fast = EncodePhoto(tex, "png");
  ASSERT_TRUE(small.ok() && fast.ok());
  EXPECT_LT(small->size(), fast->size());
  auto back = DecodePhoto(*small, "s");
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(back->data, tex.data);
}

// Files of layouts neither our writer nor OpenCV's makes, written with the reference libraries
// directly: a palette PNG with transparency, grey + alpha PNG, 2-bit grey PNG, Adam7-interlaced
// PNG, a 1-bit and a palette TIFF, a tiled 16-bit TIFF, a CMYK JPEG (as Adobe writes it).
std::string PngOf(int w, int h, int colour, int depth, bool interlace,
                  const std::vector<std::uint8_t>& rows_bytes, int palette_size = 0) {
  std::string out;
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png_create_info_struct(png);
  png_set_write_fn(
      png, &out,
      [](png_structp p, png_bytep d, png_size_t n) {
        static_cast<std::string*>(png_get_io_ptr(p))->append(reinterpret_cast<char*>(d), n);
      },
      nullptr);
  png_set_IHDR(png, info, w, h, depth, colour, interlace ? PNG_INTERLACE_ADAM7 : PNG_INTERLACE_NONE,
               PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  std::vector<png_color> pal;
  std::vector<png_byte> trans;
  for (int i = 0; i < palette_size; ++i) {
    pal.push_back({static_cast<png_byte>(i * 7), static_cast<png_byte>(255 - i * 5),
                   static_cast<png_byte>(i * 13)});
    trans.push_back(static_cast<png_byte>(i * 9));
  }
  if (palette_size > 0) {
    png_set_PLTE(png, info, pal.data(), palette_size);
    png_set_tRNS(png, info, trans.data(), palette_size, nullptr);
  }
  png_write_info(png, info);
  const std::size_t row = rows_bytes.size() / h;
  std::vector<png_bytep> rows(h);
  for (int y = 0; y < h; ++y) rows[y] = const_cast<png_bytep>(rows_bytes.data() + y * row);
  png_write_image(png, rows.data());
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return out;
}

std::string TiffOf(int w, int h, int spp, int bps, int photometric, int tile,
                   const std::vector<std::uint8_t>& bytes, int compression = COMPRESSION_NONE) {
  // libtiff writes to a file; the test reads it back into memory.
  const std::string path = ::testing::TempDir() + "/codec_test.tiff";
  TIFF* t = TIFFOpen(path.c_str(), "w");
  TIFFSetField(t, TIFFTAG_IMAGEWIDTH, w);
  TIFFSetField(t, TIFFTAG_IMAGELENGTH, h);
  TIFFSetField(t, TIFFTAG_SAMPLESPERPIXEL, spp);
  TIFFSetField(t, TIFFTAG_BITSPERSAMPLE, bps);
  TIFFSetField(t, TIFFTAG_PHOTOMETRIC, photometric);
  TIFFSetField(t, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG);
  TIFFSetField(t, TIFFTAG_COMPRESSION, compression);
  std::vector<std::uint16_t> r(1 << bps), g(1 << bps), b(1 << bps);
  if (photometric == PHOTOMETRIC_PALETTE) {
    for (int i = 0; i < (1 << bps); ++i) {
      r[i] = static_cast<std::uint16_t>(i * 257 * 3 % 65536);
      g[i] = static_cast<std::uint16_t>(65535 - i * 257);
      b[i] = static_cast<std::uint16_t>(i * 1000 % 65536);
    }
    TIFFSetField(t, TIFFTAG_COLORMAP, r.data(), g.data(), b.data());
  }
  const std::size_t row = bytes.size() / h;
  if (tile > 0) {
    TIFFSetField(t, TIFFTAG_TILEWIDTH, tile);
    TIFFSetField(t, TIFFTAG_TILELENGTH, tile);
    const std::size_t px = row / w;
    std::vector<std::uint8_t> buf(static_cast<std::size_t>(tile) * tile * px);
    for (int y0 = 0; y0 < h; y0 += tile) {
      for (int x0 = 0; x0 < w; x0 += tile) {
        std::fill(buf.begin(), buf.end(), 0);
        for (int y = 0; y < tile && y0 + y < h; ++y) {
          for (int x = 0; x < tile && x0 + x < w; ++x) {
            std::memcpy(&buf[(static_cast<std::size_t>(y) * tile + x) * px],
                        &bytes[(y0 + y) * row + (x0 + x) * px], px);
          }
        }
        TIFFWriteTile(t, buf.data(), x0, y0, 0, 0);
      }
    }
  } else {
    TIFFSetField(t, TIFFTAG_ROWSPERSTRIP, 4);
    std::vector<std::uint8_t> line(row);
    for (int y = 0; y < h; ++y) {
      std::memcpy(line.data(), bytes.data() + y * row, row);
      TIFFWriteScanline(t, line.data(), y, 0);
    }
  }
  TIFFClose(t);
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

std::string CmykJpegOf(int w, int h, const std::vector<std::uint8_t>& cmyk) {
  jpeg_compress_struct c{};
  jpeg_error_mgr err{};
  c.err = jpeg_std_error(&err);
  jpeg_create_compress(&c);
  unsigned char* buf = nullptr;
  unsigned long size = 0;  // NOLINT(runtime/int)
  jpeg_mem_dest(&c, &buf, &size);
  c.image_width = w;
  c.image_height = h;
  c.input_components = 4;
  c.in_color_space = JCS_CMYK;
  jpeg_set_defaults(&c);
  jpeg_set_quality(&c, 90, TRUE);
  c.write_Adobe_marker = TRUE;
  jpeg_start_compress(&c, TRUE);
  for (int y = 0; y < h; ++y) {
    JSAMPROW row = const_cast<unsigned char*>(&cmyk[static_cast<std::size_t>(y) * w * 4]);
    jpeg_write_scanlines(&c, &row, 1);
  }
  jpeg_finish_compress(&c);
  jpeg_destroy_compress(&c);
  std::string out(reinterpret_cast<char*>(buf), size);
  std::free(buf);
  return out;
}

cv::Mat CvDecode(const std::string& bytes) {
  return cv::imdecode(std::vector<unsigned char>(bytes.begin(), bytes.end()), cv::IMREAD_COLOR);
}

// Compares in RGB 8-bit: OpenCV's IMREAD_COLOR form (BGR, 8-bit) of the same file.
void ExpectColourSame(const Photo& p, const cv::Mat& bgr, const std::string& what, double tol) {
  ASSERT_FALSE(bgr.empty()) << what;
  ASSERT_EQ(p.width, bgr.cols) << what;
  ASSERT_EQ(p.height, bgr.rows) << what;
  double worst = 0;
  for (int y = 0; y < p.height; ++y) {
    for (int x = 0; x < p.width; ++x) {
      for (int c = 0; c < 3; ++c) {
        const int ch = p.channels == 3 ? c : 0;
        const double ours = p.Sample(x, y, ch) * 255;
        const double theirs = bgr.at<cv::Vec3b>(y, x)[2 - c];
        worst = std::max(worst, std::abs(ours - theirs));
      }
    }
  }
  EXPECT_LE(worst, tol) << what;
}

TEST(ImageCodecsTest, LayoutsOtherWritersMakeDecodeAsOpenCvReadsThem) {
  const int w = 37, h = 23;
  std::mt19937 rng(4);
  std::uniform_int_distribution<int> byte(0, 255);
  auto random_bytes = [&](std::size_t n, int mask = 255) {
    std::vector<std::uint8_t> v(n);
    for (auto& b : v) b = static_cast<std::uint8_t>(byte(rng) & mask);
    return v;
  };
  struct Case {
    std::string name, bytes;
    int channels, bits;
  };
  std::vector<Case> cases = {
      {"palette PNG with tRNS",
       PngOf(w, h, PNG_COLOR_TYPE_PALETTE, 8, false, random_bytes(w * h, 15), 16), 3, 8},
      {"grey + alpha PNG",
       PngOf(w, h, PNG_COLOR_TYPE_GRAY_ALPHA, 8, false, random_bytes(w * h * 2)), 1, 8},
      {"2-bit grey PNG",
       PngOf(w, h, PNG_COLOR_TYPE_GRAY, 2, false, random_bytes(((w * 2 + 7) / 8) * h)), 1, 8},
      {"interlaced RGB PNG", PngOf(w, h, PNG_COLOR_TYPE_RGB, 8, true, random_bytes(w * h * 3)), 3,
       8},
      {"1-bit TIFF", TiffOf(w, h, 1, 1, PHOTOMETRIC_MINISBLACK, 0, random_bytes(((w + 7) / 8) * h)),
       1, 8},
      {"palette TIFF",
       TiffOf(w, h, 1, 8, PHOTOMETRIC_PALETTE, 0, random_bytes(w * h), COMPRESSION_LZW), 3, 8},
      {"min-is-white TIFF", TiffOf(w, h, 1, 8, PHOTOMETRIC_MINISWHITE, 0, random_bytes(w * h)), 1,
       8},
      {"tiled 8-bit RGB TIFF",
       TiffOf(w, h, 3, 8, PHOTOMETRIC_RGB, 16, random_bytes(w * h * 3), COMPRESSION_ADOBE_DEFLATE),
       3, 8},
  };
  for (const Case& c : cases) {
    auto ours = DecodePhoto(c.bytes, c.name);
    ASSERT_TRUE(ours.ok()) << c.name << ": " << ours.status();
    EXPECT_EQ(ours->channels, c.channels) << c.name;
    EXPECT_EQ(ours->bit_depth, c.bits) << c.name;
    ExpectColourSame(*ours, CvDecode(c.bytes), c.name, 0);
  }
  // A tiled 16-bit grey TIFF: the samples exactly as stored (OpenCV's IMREAD_UNCHANGED).
  std::vector<std::uint8_t> grey16 = random_bytes(w * h * 2);
  const std::string tiled16 = TiffOf(w, h, 1, 16, PHOTOMETRIC_MINISBLACK, 16, grey16);
  auto t16 = DecodePhoto(tiled16, "tiled 16-bit TIFF");
  ASSERT_TRUE(t16.ok()) << t16.status();
  ExpectSame(*t16,
             cv::imdecode(std::vector<unsigned char>(tiled16.begin(), tiled16.end()),
                          cv::IMREAD_UNCHANGED),
             "tiled 16-bit TIFF");
  // CMYK as Adobe writes it (inverted): we convert R = C·K / 255, OpenCV by K − ((255 − C)·K >> 8),
  // which is up to two levels off that.
  const std::string cmyk = CmykJpegOf(w, h, random_bytes(w * h * 4));
  auto j = DecodePhoto(cmyk, "CMYK JPEG");
  ASSERT_TRUE(j.ok()) << j.status();
  EXPECT_EQ(j->channels, 3);
  ExpectColourSame(*j, CvDecode(cmyk), "CMYK JPEG", 2);
}

}  // namespace
}  // namespace inkcell::inspection
