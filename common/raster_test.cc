#include "common/raster.h"

#include <png.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include "common/file_util.h"
#include "gtest/gtest.h"

namespace inkcell {
namespace {

constexpr Rgb kBlack{0, 0, 0};
constexpr Rgb kWhite{255, 255, 255};
constexpr Rgb kRed{255, 0, 0};

int CountColor(const Image& image, Rgb color) {
  int n = 0;
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < image.width; ++x) n += GetPixel(image, x, y) == color;
  }
  return n;
}

int CountNot(const Image& image, Rgb color) {
  return image.width * image.height - CountColor(image, color);
}

std::string TempPath(const std::string& name) {
  return (std::filesystem::path(::testing::TempDir()) / name).string();
}

TEST(RasterTest, MakeImageFillsAndRejectsBadSizes) {
  const Image image = MakeImage(4, 3, Rgb{1, 2, 3});
  EXPECT_EQ(image.width, 4);
  EXPECT_EQ(image.height, 3);
  ASSERT_EQ(image.rgb.size(), 36u);
  EXPECT_EQ(GetPixel(image, 3, 2), (Rgb{1, 2, 3}));
  EXPECT_TRUE(MakeImage(0, 3).rgb.empty());
  EXPECT_TRUE(MakeImage(3, -1).rgb.empty());
  EXPECT_EQ(MakeImage(-2, 5).width, 0);
}

TEST(RasterTest, SetPixelIgnoresOutsideAndBlendMixes) {
  Image image = MakeImage(3, 3);
  SetPixel(image, 1, 2, kRed);
  SetPixel(image, -1, 0, kRed);
  SetPixel(image, 3, 0, kRed);
  SetPixel(image, 0, 3, kRed);
  EXPECT_EQ(GetPixel(image, 1, 2), kRed);
  EXPECT_EQ(CountColor(image, kRed), 1);
  EXPECT_EQ(GetPixel(image, 7, 7), kBlack);  // outside reads as black

  BlendPixel(image, 0, 0, kWhite, 0.5);
  EXPECT_NEAR(GetPixel(image, 0, 0).r, 128, 1);
  BlendPixel(image, 0, 1, kWhite, 0.0);
  EXPECT_EQ(GetPixel(image, 0, 1), kBlack);
  BlendPixel(image, 0, 1, kWhite, 7.0);  // clamped to 1
  EXPECT_EQ(GetPixel(image, 0, 1), kWhite);
  BlendPixel(image, 9, 9, kWhite, 1.0);  // outside: no effect, no crash
  EXPECT_EQ(MixColor(kBlack, kWhite, 0.25), (Rgb{64, 64, 64}));
}

TEST(RasterTest, FillRectAndDrawImageClip) {
  Image image = MakeImage(10, 10);
  FillRect(image, -5, -5, 8, 8, kRed);
  EXPECT_EQ(CountColor(image, kRed), 9);
  Image dst = MakeImage(5, 5);
  DrawImage(dst, image, -1, -1);
  EXPECT_EQ(CountColor(dst, kRed), 4);
  EXPECT_EQ(GetPixel(dst, 1, 1), kRed);
  EXPECT_EQ(GetPixel(dst, 2, 2), kBlack);
}

TEST(RasterTest, DrawLineCoversTheSegmentWithItsThickness) {
  Image image = MakeImage(100, 50);
  DrawLine(image, 10, 20, 90, 20, kWhite, 5, /*antialias=*/false);
  for (int x = 10; x <= 90; ++x) {
    for (int y = 18; y <= 22; ++y) EXPECT_EQ(GetPixel(image, x, y), kWhite) << x << "," << y;
    EXPECT_EQ(GetPixel(image, x, 16), kBlack);
    EXPECT_EQ(GetPixel(image, x, 24), kBlack);
  }
  // Without anti-aliasing only the two colours appear.
  EXPECT_EQ(CountColor(image, kWhite) + CountColor(image, kBlack), 100 * 50);

  Image aa = MakeImage(100, 50);
  DrawLine(aa, 5, 5, 95, 45, kWhite, 3);
  EXPECT_EQ(GetPixel(aa, 50, 25), kWhite);  // on the line
  EXPECT_EQ(GetPixel(aa, 5, 45), kBlack);   // far from it
  int partial = 0;
  for (std::size_t i = 0; i < aa.rgb.size(); ++i) partial += aa.rgb[i] > 0 && aa.rgb[i] < 255;
  EXPECT_GT(partial, 0);  // anti-aliased edges

  // Entirely outside, huge or degenerate: no effect, no crash.
  Image none = MakeImage(10, 10);
  DrawLine(none, -100, -100, -50, -20, kWhite, 3);
  DrawLine(none, 1e300, 0, -1e300, 1e300, kWhite, 3);
  DrawLine(none, NAN, 0, 5, 5, kWhite, 3);
  EXPECT_EQ(CountNot(none, kBlack), 0);
  DrawLine(none, 5, 5, 5, 5, kWhite, 3);  // a dot
  EXPECT_EQ(GetPixel(none, 5, 5), kWhite);
}

TEST(RasterTest, DashedLineLeavesGapsAndCarriesPhase) {
  Image image = MakeImage(100, 10);
  const double phase = DrawDashedLine(image, 0, 5, 99, 5, kWhite, 1, 10, 10);
  EXPECT_EQ(GetPixel(image, 5, 5), kWhite);
  EXPECT_EQ(GetPixel(image, 15, 5), kBlack);
  EXPECT_EQ(GetPixel(image, 25, 5), kWhite);
  EXPECT_NEAR(phase, 19, 1e-9);
  Image cont = MakeImage(100, 10);
  DrawDashedLine(cont, 0, 5, 5, 5, kWhite, 1, 10, 10, /*phase=*/10);  // in a gap
  EXPECT_EQ(CountNot(cont, kBlack), 0);
}

TEST(RasterTest, CircleAndTriangleAreas) {
  Image image = MakeImage(100, 100);
  FillCircle(image, 50, 50, 20, kWhite);
  EXPECT_EQ(GetPixel(image, 50, 50), kWhite);
  EXPECT_EQ(GetPixel(image, 50, 75), kBlack);
  double sum = 0;
  for (std::size_t i = 0; i < image.rgb.size(); i += 3) sum += image.rgb[i] / 255.0;
  EXPECT_NEAR(sum, M_PI * 400, 0.02 * M_PI * 400);

  Image ring = MakeImage(100, 100);
  DrawCircle(ring, 50, 50, 20, kWhite, 2);
  EXPECT_EQ(GetPixel(ring, 50, 50), kBlack);
  EXPECT_GT(GetPixel(ring, 70, 50).r, 200);

  Image tri = MakeImage(100, 100);
  FillTriangle(tri, 10, 10, 90, 10, 10, 90, kWhite);  // area 3200
  sum = 0;
  for (std::size_t i = 0; i < tri.rgb.size(); i += 3) sum += tri.rgb[i] / 255.0;
  EXPECT_NEAR(sum, 3200, 0.03 * 3200);
  Image tri2 = MakeImage(100, 100);
  FillTriangle(tri2, 10, 10, 10, 90, 90, 10, kWhite);  // other winding, same triangle
  EXPECT_EQ(tri.rgb, tri2.rgb);
  Image flat = MakeImage(10, 10);
  FillTriangle(flat, 0, 0, 5, 5, 9, 9, kWhite);  // degenerate
  EXPECT_EQ(CountNot(flat, kBlack), 0);
}

TEST(RasterTest, ArrowHeadPointsAlongItsDirection) {
  Image image = MakeImage(60, 60);
  DrawArrowHead(image, 50, 30, 1, 0, 20, 16, kWhite);  // pointing +x, base at x = 30
  EXPECT_EQ(GetPixel(image, 35, 30), kWhite);
  EXPECT_EQ(GetPixel(image, 32, 36), kWhite);  // wide near the base
  EXPECT_EQ(GetPixel(image, 48, 36), kBlack);  // narrow near the tip
  EXPECT_EQ(GetPixel(image, 25, 30), kBlack);  // behind the base
  Image none = MakeImage(10, 10);
  DrawArrowHead(none, 5, 5, 0, 0, 5, 5, kWhite);
  EXPECT_EQ(CountNot(none, kBlack), 0);
}

TEST(RasterTest, FontHasDistinctGlyphsForPrintableAscii) {
  std::set<std::string> seen;  // glyph bitmaps as bytes
  for (char c = 33; c < 127; ++c) {
    Image image = MakeImage(6, 9);
    DrawText(image, 0, 0, std::string(1, c), kWhite);
    EXPECT_GT(CountNot(image, kBlack), 0) << "glyph '" << c << "' is empty";
    EXPECT_TRUE(seen.insert(std::string(image.rgb.begin(), image.rgb.end())).second)
        << "glyph '" << c << "' duplicates another";
  }
  Image space = MakeImage(6, 9);
  DrawText(space, 0, 0, " ", kWhite);
  EXPECT_EQ(CountNot(space, kBlack), 0);
  for (const char* special : {"\xC2\xB0", "\xCE\xB8", "\xCF\x86", "\x01", "\xE2\x82\xAC"}) {
    Image image = MakeImage(6, 9);
    DrawText(image, 0, 0, special, kWhite);
    EXPECT_GT(CountNot(image, kBlack), 0);
  }
}

TEST(RasterTest, TextMetricsAndScaling) {
  EXPECT_EQ(TextAdvance(2), 12);
  EXPECT_EQ(TextHeight(3), 21);
  EXPECT_EQ(TextWidth("", 2), 0);
  EXPECT_EQ(TextWidth("ab", 1), 11);
  EXPECT_EQ(TextWidth("ab\nlonger", 2), 6 * 12 - 2);
  EXPECT_EQ(TextWidth("\xCE\xB8 (deg)", 1), TextWidth("x (deg)", 1));  // θ is one character

  Image small = MakeImage(40, 20), big = MakeImage(80, 40);
  const int end = DrawText(small, 1, 1, "Ag", kWhite, 1);
  EXPECT_EQ(end, 1 + 12);
  DrawText(big, 2, 2, "Ag", kWhite, 2);
  EXPECT_EQ(CountNot(big, kBlack), 4 * CountNot(small, kBlack));

  Image outlined = MakeImage(40, 20, Rgb{0, 0, 255});
  DrawTextOutlined(outlined, 2, 2, "I", kWhite, kBlack, 2);
  EXPECT_GT(CountColor(outlined, kWhite), 0);
  EXPECT_GT(CountColor(outlined, kBlack), 0);
  // Clipped text: no crash.
  DrawText(outlined, -30, -5, "clipped text", kWhite, 3);
}

TEST(RasterTest, ColormapsRunFromBlueToYellow) {
  for (Colormap map : {Colormap::kParula, Colormap::kViridis}) {
    const Rgb lo = MapColor(0, map), hi = MapColor(1, map);
    EXPECT_GT(lo.b, lo.r);
    EXPECT_GT(lo.b, lo.g);
    EXPECT_GT(hi.r, 200);
    EXPECT_GT(hi.g, 200);
    EXPECT_LT(hi.b, 60);
    EXPECT_EQ(MapColor(-3, map), lo);
    EXPECT_EQ(MapColor(7, map), hi);
    EXPECT_EQ(MapColor(NAN, map), lo);
    // Brightness grows along the map.
    double last = -1;
    for (int k = 0; k <= 10; ++k) {
      const Rgb c = MapColor(k / 10.0, map);
      const double luma = 0.2126 * c.r + 0.7152 * c.g + 0.0722 * c.b;
      EXPECT_GT(luma, last - 1) << k;
      last = luma;
    }
  }
}

Image TestPattern() {
  Image image = MakeImage(37, 23);
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < image.width; ++x) {
      SetPixel(image, x, y,
               Rgb{static_cast<std::uint8_t>(x * 7), static_cast<std::uint8_t>(y * 11),
                   static_cast<std::uint8_t>((x * y) & 255)});
    }
  }
  return image;
}

TEST(RasterTest, PngRoundTripsExactly) {
  const Image image = TestPattern();
  absl::StatusOr<std::string> png = EncodePng(image);
  ASSERT_TRUE(png.ok()) << png.status();
  EXPECT_EQ(png->substr(1, 3), "PNG");
  absl::StatusOr<Image> back = DecodePng(*png);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->width, image.width);
  EXPECT_EQ(back->height, image.height);
  EXPECT_EQ(back->rgb, image.rgb);

  const std::string path = TempPath("raster_test_roundtrip.png");
  ASSERT_TRUE(WritePng(path, image).ok());
  absl::StatusOr<Image> read = ReadPng(path);
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_EQ(read->rgb, image.rgb);
  // Only the file itself: no temporary left behind.
  for (const auto& entry : std::filesystem::directory_iterator(::testing::TempDir())) {
    EXPECT_EQ(entry.path().string().find("raster_test_roundtrip.png.tmp"), std::string::npos);
  }
  std::filesystem::remove(path);
}

// Encodes with libpng's own writer in a format of our choice, to test the conversions.
std::string EncodeWithFormat(int width, int height, png_uint_32 format,
                             const std::vector<std::uint8_t>& pixels) {
  png_image png;
  std::memset(&png, 0, sizeof(png));
  png.version = PNG_IMAGE_VERSION;
  png.width = width;
  png.height = height;
  png.format = format;
  png_alloc_size_t size = 0;
  EXPECT_TRUE(png_image_write_get_memory_size(png, size, 0, pixels.data(), 0, nullptr));
  std::string out(size, '\0');
  EXPECT_TRUE(png_image_write_to_memory(&png, out.data(), &size, 0, pixels.data(), 0, nullptr));
  out.resize(size);
  return out;
}

TEST(RasterTest, DecodesGreyAndRgba) {
  absl::StatusOr<Image> grey =
      DecodePng(EncodeWithFormat(2, 1, PNG_FORMAT_GRAY, std::vector<std::uint8_t>{10, 200}));
  ASSERT_TRUE(grey.ok()) << grey.status();
  EXPECT_EQ(GetPixel(*grey, 0, 0), (Rgb{10, 10, 10}));
  EXPECT_EQ(GetPixel(*grey, 1, 0), (Rgb{200, 200, 200}));

  absl::StatusOr<Image> rgba = DecodePng(EncodeWithFormat(
      2, 1, PNG_FORMAT_RGBA, std::vector<std::uint8_t>{10, 20, 30, 255, 200, 100, 50, 0}));
  ASSERT_TRUE(rgba.ok()) << rgba.status();
  EXPECT_EQ(GetPixel(*rgba, 0, 0), (Rgb{10, 20, 30}));  // opaque: unchanged
  EXPECT_EQ(GetPixel(*rgba, 1, 0), kBlack);             // transparent: over black
}

TEST(RasterTest, PngErrors) {
  EXPECT_EQ(EncodePng(Image{}).status().code(), absl::StatusCode::kInvalidArgument);
  Image bad = MakeImage(4, 4);
  bad.rgb.pop_back();
  EXPECT_EQ(EncodePng(bad).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(WritePng(TempPath("raster_test_bad.png"), bad).code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_FALSE(std::filesystem::exists(TempPath("raster_test_bad.png")));
  EXPECT_EQ(WritePng("", TestPattern()).code(), absl::StatusCode::kInvalidArgument);

  const std::string missing_dir = TempPath("raster_test_no_such_dir/x.png");
  const absl::Status no_dir = WritePng(missing_dir, TestPattern());
  EXPECT_FALSE(no_dir.ok());
  EXPECT_FALSE(std::filesystem::exists(missing_dir));

  EXPECT_EQ(ReadPng(TempPath("raster_test_missing.png")).status().code(),
            absl::StatusCode::kNotFound);
  EXPECT_EQ(DecodePng("definitely not a png").status().code(), absl::StatusCode::kInvalidArgument);
  absl::StatusOr<std::string> png = EncodePng(TestPattern());
  ASSERT_TRUE(png.ok());
  EXPECT_FALSE(DecodePng(png->substr(0, png->size() / 2)).ok());  // truncated

  const std::string junk = TempPath("raster_test_junk.png");
  ASSERT_TRUE(WriteFileAtomic(junk, "\x89PNG\r\n\x1a\n garbage").ok());
  EXPECT_EQ(ReadPng(junk).status().code(), absl::StatusCode::kInvalidArgument);
  std::filesystem::remove(junk);
}

}  // namespace
}  // namespace inkcell
