// Image reading: round trips of every supported format and a malformed-image corpus.
#include "services/inspection/core/image_io.h"

#include <cstring>
#include <string>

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

}  // namespace
}  // namespace inkcell::inspection
