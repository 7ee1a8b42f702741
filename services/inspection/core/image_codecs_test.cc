// Our image decoders and encoders (image_codecs.h, on libpng, libjpeg-turbo and libtiff) against
// an independent implementation of the same formats, OpenCV's imgcodecs: files written by each
// are read by the other, and the pixels must agree exactly (lossless formats) or be the same
// decode of the same bytes (JPEG). The product does not link imgcodecs; only this test does.
#include <cstdint>
#include <cstring>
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

}  // namespace
}  // namespace inkcell::inspection
