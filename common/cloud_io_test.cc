#include "common/cloud_io.h"

#include <unistd.h>

#include <algorithm>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "absl/strings/escaping.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/test_util.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "lzf.h"

namespace inkcell {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

// ---------------------------------------------------------------------------------------------
// Helpers
// ---------------------------------------------------------------------------------------------

// Builds binary payloads with an explicit byte order, independent of the host.
class Buf {
 public:
  explicit Buf(bool big_endian = false) : big_(big_endian) {}
  Buf& S(absl::string_view s) {
    out_.append(s.data(), s.size());
    return *this;
  }
  template <typename T>
  Buf& P(T v) {
    char b[sizeof(T)];
    std::memcpy(b, &v, sizeof(T));
    if (big_ != (std::endian::native == std::endian::big)) std::reverse(b, b + sizeof(T));
    out_.append(b, sizeof(T));
    return *this;
  }
  Buf& P3f(float x, float y, float z) { return P(x).P(y).P(z); }
  const std::string& str() const { return out_; }

 private:
  bool big_;
  std::string out_;
};

std::string WriteTemp(absl::string_view leaf, absl::string_view bytes) {
  const std::string path = test::TempPath("cloud_io", leaf);
  std::FILE* f = std::fopen(path.c_str(), "wb");
  EXPECT_NE(f, nullptr) << path;
  if (f != nullptr) {
    std::fwrite(bytes.data(), 1, bytes.size(), f);
    std::fclose(f);
  }
  return path;
}

std::string ReadAll(const std::string& path) {
  std::string out;
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (f == nullptr) return out;
  char buf[4096];
  std::size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) out.append(buf, n);
  std::fclose(f);
  return out;
}

std::string PlyHead(absl::string_view format, absl::string_view decls) {
  return absl::StrCat("ply\nformat ", format, " 1.0\n", decls, "end_header\n");
}

constexpr absl::string_view kXyzFloat =
    "element vertex 2\nproperty float x\nproperty float y\nproperty float z\n";

// LZF block of `in` from liblzf's compressor, the one PCL's writer carries a copy of.
std::string LzfCompress(absl::string_view in) {
  std::string out(in.size() + in.size() / 16 + 64, '\0');
  const unsigned n = lzf_compress(in.data(), static_cast<unsigned>(in.size()), out.data(),
                                  static_cast<unsigned>(out.size()));
  EXPECT_GT(n, 0u) << "lzf_compress of " << in.size() << " bytes";
  out.resize(n);
  return out;
}

std::string PcdHead(absl::string_view fields, absl::string_view size, absl::string_view type,
                    absl::string_view count, std::size_t n, absl::string_view data) {
  return absl::StrCat("# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS ", fields,
                      "\nSIZE ", size, "\nTYPE ", type, "\nCOUNT ", count, "\nWIDTH ", n,
                      "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS ", n, "\nDATA ", data, "\n");
}

// binary_compressed block around an already field-major payload.
std::string PcdCompressed(const std::string& head, const std::string& raw, const std::string& lzf) {
  return Buf()
      .S(head)
      .P(static_cast<std::uint32_t>(lzf.size()))
      .P(static_cast<std::uint32_t>(raw.size()))
      .S(lzf)
      .str();
}

std::vector<Eigen::Vector3f> Pts(std::initializer_list<Eigen::Vector3f> p) { return p; }

// ---------------------------------------------------------------------------------------------
// Round trips and valid files
// ---------------------------------------------------------------------------------------------

TEST(CloudIoTest, FormatNames) {
  EXPECT_EQ(CloudFormatName(CloudFormat::kAuto), "auto");
  EXPECT_EQ(CloudFormatName(CloudFormat::kPly), "ply");
  EXPECT_EQ(CloudFormatName(CloudFormat::kPcd), "pcd");
  EXPECT_EQ(CloudFormatName(CloudFormat::kXyz), "xyz");
}

TEST(CloudIoTest, WritePlyRoundTripWithColorsAndLabels) {
  PointCloud in;
  for (int i = 0; i < 100; ++i) {
    in.points.emplace_back(0.25f * i, -1e-3f * i, 1e6f + i);
    in.colors.push_back(Rgb{static_cast<std::uint8_t>(i), 200, static_cast<std::uint8_t>(255 - i)});
    in.labels.push_back(i % 2 == 0 ? -i : 100000 * i);
  }
  const std::string path = test::TempPath("cloud_io", "roundtrip.ply");
  ASSERT_TRUE(WritePly(path, in, {}).ok());
  EXPECT_TRUE(absl::StartsWith(ReadAll(path), "ply\nformat binary_little_endian 1.0\n"));
  CloudReadReport report;
  absl::StatusOr<PointCloud> out = ReadPointCloud(path, {}, &report);
  ASSERT_TRUE(out.ok()) << out.status();
  EXPECT_EQ(out->points, in.points);
  EXPECT_EQ(out->colors, in.colors);
  EXPECT_EQ(out->labels, in.labels);
  EXPECT_EQ(report.format, CloudFormat::kPly);
  EXPECT_EQ(report.encoding, "binary_little_endian");
  EXPECT_EQ(report.declared_points, 100u);
  EXPECT_EQ(report.points, 100u);
  EXPECT_EQ(report.dropped_non_finite, 0u);

  // No temporary file left next to the output.
  const std::filesystem::path dir = std::filesystem::path(path).parent_path();
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    EXPECT_FALSE(absl::StrContains(entry.path().filename().string(), "roundtrip.ply.tmp"))
        << entry.path();
  }
  std::remove(path.c_str());
}

TEST(CloudIoTest, WritePlyOptionsOmitColorsAndLabels) {
  PointCloud in;
  in.points = Pts({{1, 2, 3}, {4, 5, 6}});
  in.colors = {Rgb{1, 2, 3}, Rgb{4, 5, 6}};
  in.labels = {7, 8};
  const std::string path = test::TempPath("cloud_io", "nocolor.ply");
  ASSERT_TRUE(WritePly(path, in, {.write_colors = false, .write_labels = false}).ok());
  EXPECT_FALSE(absl::StrContains(ReadAll(path), "red"));
  absl::StatusOr<PointCloud> out = ReadPointCloud(path, {});
  ASSERT_TRUE(out.ok()) << out.status();
  EXPECT_EQ(out->points, in.points);
  EXPECT_TRUE(out->colors.empty());
  EXPECT_TRUE(out->labels.empty());
  std::remove(path.c_str());
}

TEST(CloudIoTest, WritePlyRejectsInconsistentCloudAndBadPath) {
  PointCloud in;
  in.points = Pts({{1, 2, 3}, {4, 5, 6}});
  in.colors = {Rgb{1, 2, 3}};
  absl::Status s = WritePly(test::TempPath("cloud_io", "bad.ply"), in, {});
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(s.message()), HasSubstr("1 colours for 2 points"));
  in.colors.clear();
  in.labels = {1, 2, 3};
  s = WritePly(test::TempPath("cloud_io", "bad.ply"), in, {});
  EXPECT_THAT(std::string(s.message()), HasSubstr("3 labels for 2 points"));
  in.labels.clear();
  s = WritePly(test::TempPath("cloud_io", "no/such/dir/out.ply"), in, {});
  EXPECT_FALSE(s.ok());
  EXPECT_THAT(std::string(s.message()), HasSubstr("no/such/dir/out.ply"));
}

TEST(CloudIoTest, MissingFileIsNotFound) {
  const std::string path = test::TempPath("cloud_io", "does_not_exist.ply");
  absl::StatusOr<PointCloud> out = ReadPointCloud(path, {});
  EXPECT_EQ(out.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(std::string(out.status().message()), HasSubstr(path));
}

TEST(CloudIoTest, AsciiPlyWithExtraPropertiesColorsAndCrLf) {
  const std::string text =
      "ply\r\nformat ascii 1.0\r\ncomment made by hand\r\nobj_info scanner X\r\n"
      "element vertex 3\r\nproperty float x\r\nproperty float y\r\nproperty float z\r\n"
      "property float nx\r\nproperty uchar red\r\nproperty uchar green\r\nproperty uchar blue\r\n"
      "property double intensity\r\nproperty int label\r\n"
      "element face 1\r\nproperty list uchar int vertex_indices\r\nend_header\r\n"
      "1.5 -2.25 3e2 0.1 255 0 7 0.5 -4\r\n"
      "+4 5 6 0.2 1 2 3 1e-3 12\r\n"
      "7 8 9 0.3 10 20 30 -nan 0\r\n"
      "3 0 1 2\r\n";
  CloudReadReport report;
  absl::StatusOr<PointCloud> out = ParsePointCloud(text, {}, "hand.ply", &report);
  ASSERT_TRUE(out.ok()) << out.status();
  EXPECT_EQ(out->points, Pts({{1.5f, -2.25f, 300.f}, {4, 5, 6}, {7, 8, 9}}));
  EXPECT_EQ(out->colors, (std::vector<Rgb>{{255, 0, 7}, {1, 2, 3}, {10, 20, 30}}));
  EXPECT_EQ(out->labels, (std::vector<std::int32_t>{-4, 12, 0}));
  EXPECT_EQ(report.encoding, "ascii");
  EXPECT_EQ(report.declared_points, 3u);
}

TEST(CloudIoTest, BigEndianDoublePlyWithFacesBeforeAndAfterVertices) {
  const std::string head = PlyHead("binary_big_endian",
                                   "element face 2\nproperty list uchar int vertex_indices\n"
                                   "element vertex 3\nproperty short confidence\n"
                                   "property double x\nproperty double y\nproperty double z\n"
                                   "property float nx\n"
                                   "element edge 1\nproperty int v1\nproperty int v2\n"
                                   "element material 1\nproperty list ushort uchar name\n");
  Buf b(/*big_endian=*/true);
  b.S(head);
  b.P<std::uint8_t>(3).P<std::int32_t>(0).P<std::int32_t>(1).P<std::int32_t>(2);
  b.P<std::uint8_t>(0);
  const double xyz[3][3] = {{0.1, -2.0, 1e10}, {110.5, 0, -0.0}, {-1e-5, 3.25, 7}};
  for (int i = 0; i < 3; ++i) {
    b.P<std::int16_t>(static_cast<std::int16_t>(-i)).P(xyz[i][0]).P(xyz[i][1]).P(xyz[i][2]);
    b.P(0.5f);
  }
  b.P<std::int32_t>(0).P<std::int32_t>(1);
  b.P<std::uint16_t>(4).S("gold");
  CloudReadReport report;
  absl::StatusOr<PointCloud> out = ParsePointCloud(b.str(), {}, "be.ply", &report);
  ASSERT_TRUE(out.ok()) << out.status();
  ASSERT_EQ(out->size(), 3u);
  for (int i = 0; i < 3; ++i) {
    for (int c = 0; c < 3; ++c) EXPECT_EQ(out->points[i][c], static_cast<float>(xyz[i][c]));
  }
  EXPECT_TRUE(out->colors.empty());
  EXPECT_EQ(report.encoding, "binary_big_endian");
}

TEST(CloudIoTest, BinaryPlyWithAnEmptyElementWithoutPropertiesIsRead) {
  // Found by the cloud_io fuzzer: skipping "element face 0" with no properties divided by its
  // zero stride (SIGFPE / SIGILL, the scan daemon died on a 140-byte upload).
  for (const char* other : {"element face 0\n", "element face 0\nelement edge 0\n"}) {
    Buf b;
    b.S(PlyHead("binary_little_endian",
                std::string("element vertex 1\nproperty float x\nproperty float y\n"
                            "property float z\n") +
                    other));
    b.P(1.0f).P(2.0f).P(3.0f);
    absl::StatusOr<PointCloud> out = ParsePointCloud(b.str(), {}, "empty_element.ply");
    ASSERT_TRUE(out.ok()) << out.status();
    EXPECT_EQ(out->points, std::vector<Eigen::Vector3f>{Eigen::Vector3f(1, 2, 3)});
  }
}

TEST(CloudIoTest, LittleEndianPlyWithListInsideVertex) {
  const std::string head = PlyHead("binary_little_endian",
                                   "element vertex 3\nproperty list uchar float samples\n"
                                   "property float x\nproperty uchar red\nproperty uchar green\n"
                                   "property uchar blue\nproperty float y\nproperty float z\n"
                                   "property list int ushort more\nproperty ushort label\n");
  Buf b;
  b.S(head);
  for (int i = 0; i < 3; ++i) {
    b.P<std::uint8_t>(static_cast<std::uint8_t>(i));
    for (int k = 0; k < i; ++k) b.P(1.0f * k);
    b.P(1.0f * i).P<std::uint8_t>(10).P<std::uint8_t>(20).P<std::uint8_t>(30);
    b.P(2.0f * i).P(3.0f * i);
    b.P<std::int32_t>(2).P<std::uint16_t>(9).P<std::uint16_t>(9);
    b.P<std::uint16_t>(static_cast<std::uint16_t>(65535 - i));
  }
  absl::StatusOr<PointCloud> out = ParsePointCloud(b.str(), {}, "lists.ply");
  ASSERT_TRUE(out.ok()) << out.status();
  EXPECT_EQ(out->points, Pts({{0, 0, 0}, {1, 2, 3}, {2, 4, 6}}));
  EXPECT_EQ(out->colors, (std::vector<Rgb>(3, Rgb{10, 20, 30})));
  EXPECT_EQ(out->labels, (std::vector<std::int32_t>{65535, 65534, 65533}));
}

TEST(CloudIoTest, AsciiPlyWithListInsideVertexAndIntegerCoordinates) {
  const std::string text = PlyHead("ascii",
                                   "element vertex 2\nproperty short x\nproperty list uchar "
                                   "float n\nproperty int y\nproperty uchar z\n") +
                           "1 3 0.1 0.2 0.3 -2 255\n-7 0 8 9\n";
  absl::StatusOr<PointCloud> out = ParsePointCloud(text, {}, "intxyz.ply");
  ASSERT_TRUE(out.ok()) << out.status();
  EXPECT_EQ(out->points, Pts({{1, -2, 255}, {-7, 8, 9}}));
}

TEST(CloudIoTest, PcdAsciiWithExtraAndMultiCountFields) {
  const std::string text =
      PcdHead("x y z rgb hist label", "4 4 4 4 4 4", "F F F F F U", "1 1 1 1 3 1", 3, "ascii") +
      "1 2 3 4.2108e+06 0 0 0 5\n"
      "\n"
      "-1.5 2.5e-3 nan 0 1 2 3 6\n"
      "7 8 9 0 1 2 3 7\n";
  CloudReadOptions drop;
  drop.non_finite = NonFinitePolicy::kDrop;
  CloudReadReport report;
  absl::StatusOr<PointCloud> out = ParsePointCloud(text, drop, "a.pcd", &report);
  ASSERT_TRUE(out.ok()) << out.status();
  EXPECT_EQ(out->points, Pts({{1, 2, 3}, {7, 8, 9}}));
  EXPECT_EQ(report.format, CloudFormat::kPcd);
  EXPECT_EQ(report.encoding, "ascii");
  EXPECT_EQ(report.declared_points, 3u);
  EXPECT_EQ(report.points, 2u);
  EXPECT_EQ(report.dropped_non_finite, 1u);
}

TEST(CloudIoTest, PcdBinaryMixedTypesNoCountLine) {
  // No COUNT line (all 1), no POINTS line (WIDTH × HEIGHT), double y, organised 2 × 2.
  const std::string head =
      "VERSION .7\nFIELDS intensity x y z normal_x\nSIZE 2 4 8 4 4\nTYPE U F F F F\n"
      "WIDTH 2\nHEIGHT 2\nDATA binary\n";
  Buf b;
  b.S(head);
  for (int i = 0; i < 4; ++i) {
    b.P<std::uint16_t>(static_cast<std::uint16_t>(i)).P(1.0f + i).P(-0.1 * i).P(1e3f * i);
    b.P(0.0f);
  }
  CloudReadReport report;
  absl::StatusOr<PointCloud> out = ParsePointCloud(b.str(), {}, "b.pcd", &report);
  ASSERT_TRUE(out.ok()) << out.status();
  ASSERT_EQ(out->size(), 4u);
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(out->points[i], Eigen::Vector3f(1.0f + i, static_cast<float>(-0.1 * i), 1e3f * i));
  }
  EXPECT_EQ(report.encoding, "binary");
  EXPECT_EQ(report.declared_points, 4u);
}

TEST(CloudIoTest, PcdBinaryCompressedRoundTripWithLiblzfCompressor) {
  // 2000 points on a grid: lots of repetition, so the block holds many back-references.
  const std::size_t n = 2000;
  std::vector<float> x(n), y(n), z(n), rgb(n, 0.f);
  std::vector<std::uint8_t> ring(n * 2);
  for (std::size_t i = 0; i < n; ++i) {
    x[i] = static_cast<float>(i % 50);
    y[i] = static_cast<float>(i / 50) * 0.5f;
    z[i] = 100.0f;
    ring[2 * i] = static_cast<std::uint8_t>(i % 7);
    ring[2 * i + 1] = 1;
  }
  // Field-major layout as PCL writes it: all x, all rgb, all y, all ring[2], all z.
  std::string raw;
  auto append = [&](const void* p, std::size_t bytes) {
    raw.append(static_cast<const char*>(p), bytes);
  };
  append(x.data(), n * 4);
  append(rgb.data(), n * 4);
  append(y.data(), n * 4);
  append(ring.data(), n * 2);
  append(z.data(), n * 4);
  const std::string lzf = LzfCompress(raw);
  EXPECT_LT(lzf.size(), raw.size() / 2);
  const std::string file = PcdCompressed(
      PcdHead("x rgb y ring z", "4 4 4 1 4", "F F F U F", "1 1 1 2 1", n, "binary_compressed"), raw,
      lzf);
  CloudReadReport report;
  absl::StatusOr<PointCloud> out = ParsePointCloud(file, {}, "c.pcd", &report);
  ASSERT_TRUE(out.ok()) << out.status();
  ASSERT_EQ(out->size(), n);
  for (std::size_t i = 0; i < n; ++i) {
    ASSERT_EQ(out->points[i], Eigen::Vector3f(x[i], y[i], z[i])) << i;
  }
  EXPECT_EQ(report.encoding, "binary_compressed");
}

TEST(CloudIoTest, PcdBinaryCompressedHandCraftedBlock) {
  // Four points (1, 1, 1): 48 bytes of the float 1.0f = 00 00 80 3f (LE).
  // Literal run of 4 bytes, then one long back-reference of 44 bytes at distance 4: length code 7
  // plus an extra byte 44 - 2 - 7 = 35, overlapping its own output.
  std::string lzf;
  lzf.push_back(3);
  lzf.append("\x00\x00\x80\x3f", 4);
  lzf.push_back(static_cast<char>(7 << 5));
  lzf.push_back(35);
  lzf.push_back(3);
  const std::string raw(48, '\0');  // only its size is used by PcdCompressed
  const std::string file =
      PcdCompressed(PcdHead("x y z", "4 4 4", "F F F", "1 1 1", 4, "binary_compressed"), raw, lzf);
  absl::StatusOr<PointCloud> out = ParsePointCloud(file, {}, "hand.pcd");
  ASSERT_TRUE(out.ok()) << out.status();
  EXPECT_EQ(out->points, std::vector<Eigen::Vector3f>(4, Eigen::Vector3f(1, 1, 1)));

  // Short back-reference form: "1.0f" literal then 8 bytes at distance 4 → one point (1, 1, 1).
  std::string short_ref;
  short_ref.push_back(3);
  short_ref.append("\x00\x00\x80\x3f", 4);
  short_ref.push_back(static_cast<char>(6 << 5));
  short_ref.push_back(3);
  out = ParsePointCloud(
      PcdCompressed(PcdHead("x y z", "4 4 4", "F F F", "1 1 1", 1, "binary_compressed"),
                    std::string(12, '\0'), short_ref),
      {}, "hand1.pcd");
  ASSERT_TRUE(out.ok()) << out.status();
  EXPECT_EQ(out->points, Pts({{1, 1, 1}}));
}

// Files written by PCL 1.13's pcl::io::savePCDFileBinaryCompressed, byte for byte (the header as
// text, the size prefix and LZF block as hex). Point i: x = 0.25 i, y = 3 - 1.5 i, z = sqrt(1 + i).
// PCL drops the "_" padding fields of PointXYZRGBNormal from the header and the block, and lays
// the block out field-major; the organised cloud is WIDTH 8 HEIGHT 5.
constexpr absl::string_view kPclXyzOrganisedLzfHex =
    "d8010000e0010000010000400001803e2005033f00004020030080200300a0200300c0200300e0200304004000"
    "001020030020200300302003004020030050200300602003007020030080200300882003009020030098200300"
    "a0200300a8200300b0200300b8200300c0200300c8200300d0200300d8200300e0200300e8200300f0200300f8"
    "2003040041000004200300082003000c2003001020030014200300182003001c2003406f408b400001c0bf208e"
    "03c0000090200300c0200300f020030410c100002820030040200300582003007020030084200300902003009c"
    "200300a8200300b4200300c0200300cc200300d8200300e4200300f0200300fc20030404c200000a2003001020"
    "0300162003001c20030022200300282003002e200300342003003a20030040200300462003004c200300522003"
    "00582003005e200308803ff304b53fd7b3dd612b0ebd1b0f4071c41c40fd532940f3043520df184040c2624a40"
    "95435440d7b35d405ac1664051776f40f6de77201b0c80407bf08340b6c387401a7c8b203b0c8f4076a49240e3"
    "1796407477992047009c202308a0402b2ba340e146a620530ca9404553ac406f45af40202bb2205f0cb54075d3"
    "b7402897ba408750bd202b0cc040fea5c240e142c54006d7c7207701ca40";
constexpr absl::string_view kPclXyzRgbNormalLzfHex =
    "2603000000050000010000400001803e2005033f00004020030080200300a0200300c0200300e0200304004000"
    "001020030020200300302003004020030050200300602003007020030080200300882003009020030098200300"
    "a0200300a8200300b0200300b8200300c0200300c8200300d0200300d8200300e0200300e8200300f0200300f8"
    "2003040041000004200300082003000c2003001020030014200300182003001c2003406f408b400001c0bf208e"
    "03c0000090200300c0200300f020030410c100002820030040200300582003007020030084200300902003009c"
    "200300a8200300b4200300c0200300cc200300d8200300e4200300f0200300fc20030404c200000a2003001020"
    "0300162003001c20030022200300282003002e200300342003003a20030040200300462003004c200300522003"
    "00582003005e200308803ff304b53fd7b3dd612b0ebd1b0f4071c41c40fd532940f3043520df184040c2624a40"
    "95435440d7b35d405ac1664051776f40f6de77201b0c80407bf08340b6c387401a7c8b203b0c8f4076a49240e3"
    "1796407477992047009c202308a0402b2ba340e146a620530ca9404553ac406f45af40202bb2205f0cb54075d3"
    "b7402897ba408750bd202b0cc040fea5c240e142c54006d7c7207700ca20131f00ff030201ff060402ff090603"
    "ff0c0804ff0f0a05ff120c06ff150e07ff18101f08ff1b1209ff1e140aff21160bff24180cff271a0dff2a1c0e"
    "ff2d1e0fff30201f10ff332211ff362412ff392613ff3c2814ff3f2a15ff422c16ff452e17ff48301f18ff4b32"
    "19ff4e341aff51361bff54381cff573a1dff5a3c1eff5d3e1fff60401d20ff634221ff664422ff694623ff6c48"
    "24ff6f4a25ff724c26ff754e27ff41d5e0ff00e02d0043afe09303235d09d7233c0ad7a33c8fc2f520070d233d"
    "cccc4c3d8fc2753d295c8f3d2017033deb51b8201304cc3dae47e120170df53db81e053e295c0f3e9999193e20"
    "3b0c3e7b142e3eeb51383e5c8f423e203b0c3e3d0a573eae47613e1e856b3e204724bb08803eb81e853e703d8a"
    "2037048f3ee17a94203b04993e52b89e203f04a33ec2f5a8204304ae3e3333b3204704b83ea470bd204b05c23e"
    "14aec73e";

std::string PclFile(absl::string_view fields, absl::string_view size, absl::string_view type,
                    absl::string_view count, absl::string_view width, absl::string_view height,
                    absl::string_view lzf_hex) {
  const std::string block = absl::HexStringToBytes(lzf_hex);
  return absl::StrCat("# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS ", fields,
                      "\nSIZE ", size, "\nTYPE ", type, "\nCOUNT ", count, "\nWIDTH ", width,
                      "\nHEIGHT ", height, "\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 40\n",
                      "DATA binary_compressed\n", block);
}

TEST(CloudIoTest, PcdBinaryCompressedAsPclWritesIt) {
  const std::string organised =
      PclFile("x y z", "4 4 4", "F F F", "1 1 1", "8", "5", kPclXyzOrganisedLzfHex);
  const std::string normals =
      PclFile("x y z rgb normal_x normal_y normal_z curvature", "4 4 4 4 4 4 4 4",
              "F F F U F F F F", "1 1 1 1 1 1 1 1", "40", "1", kPclXyzRgbNormalLzfHex);
  EXPECT_EQ(normals.size(), 1062u);  // the size of PCL's file
  for (const auto& [name, file] : {std::pair<std::string, std::string>{"organised.pcd", organised},
                                   {"normals.pcd", normals}}) {
    CloudReadReport report;
    absl::StatusOr<PointCloud> out = ParsePointCloud(file, {}, name, &report);
    ASSERT_TRUE(out.ok()) << name << ": " << out.status();
    ASSERT_EQ(out->size(), 40u) << name;
    for (int i = 0; i < 40; ++i) {
      EXPECT_EQ(out->points[i],
                Eigen::Vector3f(0.25f * i, -1.5f * i + 3, std::sqrt(1.0f + static_cast<float>(i))))
          << name << " point " << i;
    }
    EXPECT_EQ(report.encoding, "binary_compressed") << name;
  }
}

// liblzf decodes; every refusal must still be INVALID_ARGUMENT naming the file: every truncation
// of the block (with the size prefix adjusted so the earlier checks pass) and every single-byte
// corruption of a control byte.
TEST(CloudIoTest, PcdBinaryCompressedCorruptBlocksAreInvalidArgument) {
  std::string raw;
  for (int i = 0; i < 300; ++i) raw.push_back(static_cast<char>((i * 7) % 64));  // repeats
  raw.resize(600, '\x11');
  const std::string lzf = LzfCompress(raw);
  const std::string head = PcdHead("x y z", "4 4 4", "F F F", "1 1 1", 50, "binary_compressed");
  // Shorter cuts are refused before decoding (impossible compression ratio).
  for (std::size_t len = (raw.size() - 32) / 88 + 1; len < lzf.size(); ++len) {
    absl::StatusOr<PointCloud> out =
        ParsePointCloud(PcdCompressed(head, raw, lzf.substr(0, len)), {}, "cut.pcd");
    ASSERT_FALSE(out.ok()) << "block cut to " << len;
    EXPECT_EQ(out.status().code(), absl::StatusCode::kInvalidArgument) << len;
    EXPECT_THAT(std::string(out.status().message()), HasSubstr("cut.pcd")) << len;
    EXPECT_THAT(std::string(out.status().message()), HasSubstr("PCD binary_compressed data"))
        << len;
  }
  for (std::size_t at = 0; at < lzf.size(); ++at) {
    for (unsigned char v : {0x00, 0x1f, 0x20, 0xe0, 0xff}) {
      std::string bad = lzf;
      bad[at] = static_cast<char>(v);
      absl::StatusOr<PointCloud> out = ParsePointCloud(PcdCompressed(head, raw, bad), {}, "f.pcd");
      if (out.ok()) continue;  // a literal byte changed: still a valid block
      EXPECT_EQ(out.status().code(), absl::StatusCode::kInvalidArgument) << at;
      EXPECT_THAT(std::string(out.status().message()), HasSubstr("f.pcd")) << at;
    }
  }
}

TEST(CloudIoTest, XyzWithCommentsCommasTabsBomAndCrLf) {
  const std::string text =
      "\xEF\xBB\xBF# exported by scanner\r\n"
      "\r\n"
      "1,2,3\r\n"
      "  4, 5, 6, 0.5, 255\r\n"
      "\t7\t8\t9\r\n"
      "   # indented comment\n"
      "-1.5e2 +2 .25 extra text\n"
      "10 11 12";
  CloudReadReport report;
  absl::StatusOr<PointCloud> out = ParsePointCloud(text, {}, "scan.xyz", &report);
  ASSERT_TRUE(out.ok()) << out.status();
  EXPECT_EQ(out->points, Pts({{1, 2, 3}, {4, 5, 6}, {7, 8, 9}, {-150, 2, 0.25f}, {10, 11, 12}}));
  EXPECT_EQ(report.format, CloudFormat::kXyz);
  EXPECT_EQ(report.declared_points, 5u);
  EXPECT_EQ(report.points, 5u);
}

TEST(CloudIoTest, FormatDetection) {
  const std::string ply = PlyHead("ascii", kXyzFloat) + "1 2 3\n4 5 6\n";
  const std::string pcd = PcdHead("x y z", "4 4 4", "F F F", "1 1 1", 1, "ascii") + "1 2 3\n";
  const std::string pcd_fields_first =
      "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nDATA ascii\n"
      "1 2 3\n";
  CloudReadReport r;
  ASSERT_TRUE(ParsePointCloud(ply, {}, "", &r).ok());
  EXPECT_EQ(r.format, CloudFormat::kPly);
  ASSERT_TRUE(ParsePointCloud(ply, {}, "odd_name.xyz", &r).ok());  // content wins
  EXPECT_EQ(r.format, CloudFormat::kPly);
  ASSERT_TRUE(ParsePointCloud(pcd, {}, "scan.txt", &r).ok());
  EXPECT_EQ(r.format, CloudFormat::kPcd);
  ASSERT_TRUE(ParsePointCloud(pcd_fields_first, {}, "", &r).ok());
  EXPECT_EQ(r.format, CloudFormat::kPcd);
  ASSERT_TRUE(ParsePointCloud("1 2 3\n", {}, "", &r).ok());
  EXPECT_EQ(r.format, CloudFormat::kXyz);
  ASSERT_TRUE(ParsePointCloud("1 2 3\n", {}, "/data/v1.2/SCAN.CSV", &r).ok());
  EXPECT_EQ(r.format, CloudFormat::kXyz);
  ASSERT_TRUE(ParsePointCloud("1 2 3\n", {}, "/data/v1.2/scan", &r).ok());
  EXPECT_EQ(r.format, CloudFormat::kXyz);

  // An explicit format is obeyed: PLY text read as XYZ fails on the first line.
  CloudReadOptions as_xyz;
  as_xyz.format = CloudFormat::kXyz;
  absl::StatusOr<PointCloud> out = ParsePointCloud(ply, as_xyz, "x.ply", &r);
  EXPECT_EQ(out.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(out.status().message()), HasSubstr("XYZ line 1 has 1 column"));
}

TEST(CloudIoTest, NonFiniteDropKeepsColorsAlignedAndCounts) {
  const std::string text = PlyHead("ascii",
                                   "element vertex 5\nproperty float x\nproperty float y\n"
                                   "property float z\nproperty uchar red\nproperty uchar green\n"
                                   "property uchar blue\n") +
                           "0 0 0 0 0 0\nnan 1 1 1 1 1\n2 2 2 2 2 2\n3 inf 3 3 3 3\n4 4 4 4 4 4\n";
  CloudReadOptions drop;
  drop.non_finite = NonFinitePolicy::kDrop;
  CloudReadReport report;
  absl::StatusOr<PointCloud> out = ParsePointCloud(text, drop, "nan.ply", &report);
  ASSERT_TRUE(out.ok()) << out.status();
  EXPECT_EQ(out->points, Pts({{0, 0, 0}, {2, 2, 2}, {4, 4, 4}}));
  EXPECT_EQ(out->colors, (std::vector<Rgb>{{0, 0, 0}, {2, 2, 2}, {4, 4, 4}}));
  EXPECT_EQ(report.declared_points, 5u);
  EXPECT_EQ(report.points, 3u);
  EXPECT_EQ(report.dropped_non_finite, 2u);

  // Binary: a double beyond float range counts as non-finite too.
  Buf b;
  b.S(PlyHead("binary_little_endian",
              "element vertex 3\nproperty double x\nproperty double y\nproperty double z\n"));
  b.P(1.0).P(2.0).P(3.0).P(1e300).P(0.0).P(0.0).P(4.0).P(5.0).P(6.0);
  out = ParsePointCloud(b.str(), drop, "big.ply", &report);
  ASSERT_TRUE(out.ok()) << out.status();
  EXPECT_EQ(out->points, Pts({{1, 2, 3}, {4, 5, 6}}));
  EXPECT_EQ(report.dropped_non_finite, 1u);
  out = ParsePointCloud(b.str(), {}, "big.ply", &report);
  EXPECT_EQ(out.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(out.status().message()),
              HasSubstr("point 1 (0-based) has a non-finite coordinate"));

  // XYZ and PCD binary under drop.
  out = ParsePointCloud("1 2 3\nnan 0 0\n-inf 1 1\n", drop, "d.xyz", &report);
  ASSERT_TRUE(out.ok()) << out.status();
  EXPECT_EQ(report.dropped_non_finite, 2u);
  EXPECT_EQ(report.points, 1u);
  Buf p;
  p.S(PcdHead("x y z", "4 4 4", "F F F", "1 1 1", 2, "binary"));
  p.P3f(std::numeric_limits<float>::quiet_NaN(), 0, 0).P3f(1, 2, 3);
  out = ParsePointCloud(p.str(), drop, "d.pcd", &report);
  ASSERT_TRUE(out.ok()) << out.status();
  EXPECT_EQ(out->points, Pts({{1, 2, 3}}));
  EXPECT_EQ(report.dropped_non_finite, 1u);
}

TEST(CloudIoTest, TrailingWhitespaceAfterBinaryPayloadIsTolerated) {
  Buf b;
  b.S(PlyHead("binary_little_endian", kXyzFloat)).P3f(1, 2, 3).P3f(4, 5, 6).S("\r\n");
  absl::StatusOr<PointCloud> out = ParsePointCloud(b.str(), {}, "nl.ply");
  ASSERT_TRUE(out.ok()) << out.status();
  EXPECT_EQ(out->size(), 2u);
}

TEST(CloudIoTest, FiveHundredThousandPointBinaryPlyIsFast) {
  const std::size_t n = 500'000;
  PointCloud in;
  in.points.reserve(n);
  std::mt19937 rng(42);
  std::uniform_real_distribution<float> u(-110.f, 110.f);
  for (std::size_t i = 0; i < n; ++i) in.points.emplace_back(u(rng), u(rng), u(rng));
  const std::string path = test::TempPath("cloud_io", "big.ply");
  ASSERT_TRUE(WritePly(path, in, {}).ok());

  const auto t0 = std::chrono::steady_clock::now();
  absl::StatusOr<PointCloud> out = ReadPointCloud(path, {});
  const auto t1 = std::chrono::steady_clock::now();
  ASSERT_TRUE(out.ok()) << out.status();
  EXPECT_EQ(out->points, in.points);

  const std::string bytes = ReadAll(path);
  const auto t2 = std::chrono::steady_clock::now();
  out = ParsePointCloud(bytes, {}, path);
  const auto t3 = std::chrono::steady_clock::now();
  ASSERT_TRUE(out.ok());
  const double read_ms = std::chrono::duration<double, std::milli>(t1 - t0).count();
  const double parse_ms = std::chrono::duration<double, std::milli>(t3 - t2).count();
  std::printf("500k-point binary PLY: ReadPointCloud %.2f ms (file + parse), parse %.2f ms\n",
              read_ms, parse_ms);
  // Loose bound: the machine is shared and the ASan build runs this test too.
  EXPECT_LT(parse_ms, 1000.0);
  std::remove(path.c_str());
}

// ---------------------------------------------------------------------------------------------
// Robustness: every prefix and many seeded mutations of valid files must give OK or
// INVALID_ARGUMENT, never a crash (the ASan build makes out-of-bounds reads fatal).
// ---------------------------------------------------------------------------------------------

std::vector<std::pair<std::string, std::string>> ValidSamples() {
  std::vector<std::pair<std::string, std::string>> s;
  s.emplace_back("a.ply", PlyHead("ascii",
                                  "element vertex 2\nproperty float x\nproperty float y\n"
                                  "property float z\nproperty list uchar int idx\n"
                                  "element face 1\nproperty list uchar int v\n") +
                              "1 2 3 2 0 1\n4 5 6 0\n3 0 1 1\n");
  Buf le;
  le.S(PlyHead("binary_little_endian",
               "element vertex 2\nproperty float x\nproperty float y\nproperty float z\n"
               "property uchar red\nproperty uchar green\nproperty uchar blue\n"
               "element face 1\nproperty list uchar int v\n"));
  le.P3f(1, 2, 3).S("abc").P3f(4, 5, 6).S("def").P<std::uint8_t>(2).P(0).P(1);
  s.emplace_back("b.ply", le.str());
  Buf lst(/*big_endian=*/true);
  lst.S(PlyHead("binary_big_endian",
                "element vertex 2\nproperty list int double q\nproperty double x\n"
                "property double y\nproperty double z\n"));
  lst.P<std::int32_t>(1).P(9.0).P(1.0).P(2.0).P(3.0).P<std::int32_t>(0).P(4.0).P(5.0).P(6.0);
  s.emplace_back("c.ply", lst.str());
  s.emplace_back("d.pcd", PcdHead("x y z h", "4 4 4 2", "F F F U", "1 1 1 2", 2, "ascii") +
                              "1 2 3 4 5\n6 7 8 9 10\n");
  Buf bin;
  bin.S(PcdHead("x y z", "4 4 8", "F F F", "1 1 1", 2, "binary")).P(1.f).P(2.f).P(3.0);
  bin.P(4.f).P(5.f).P(6.0);
  s.emplace_back("e.pcd", bin.str());
  std::string raw;
  for (int i = 0; i < 30; ++i) raw += std::string("\x00\x00\x80\x3f", 4);
  s.emplace_back("f.pcd",
                 PcdCompressed(PcdHead("x y z", "4 4 4", "F F F", "1 1 1", 10, "binary_compressed"),
                               raw, LzfCompress(raw)));
  s.emplace_back("g.xyz", "# c\n1,2,3\n4 5 6 7\n");
  return s;
}

TEST(CloudIoRobustnessTest, ValidSamplesParse) {
  for (const auto& [name, bytes] : ValidSamples()) {
    absl::StatusOr<PointCloud> out = ParsePointCloud(bytes, {}, name);
    EXPECT_TRUE(out.ok()) << name << ": " << out.status();
  }
}

// Mutations per seed; raise it for a longer local fuzz run (-DINKCELL_CLOUD_IO_MUTATIONS=100000).
#ifndef INKCELL_CLOUD_IO_MUTATIONS
#define INKCELL_CLOUD_IO_MUTATIONS 400
#endif

struct Seed {
  std::string name;
  std::string bytes;
  bool prefixes;  // also try every prefix
  int mutations;
};

std::vector<Seed> RobustnessSeeds();  // valid samples + the malformed corpus, defined below

TEST(CloudIoRobustnessTest, PrefixesAndMutationsNeverCrash) {
  std::mt19937 rng(1234);
  const char kInteresting[] = {'\0', '\n', ' ', '-', '9', 'e', '\xff', '\x7f', '\x80', '.'};
  std::size_t ok = 0, invalid = 0;
  for (const Seed& seed : RobustnessSeeds()) {
    const std::string& name = seed.name;
    auto check = [&](const std::string& b, const std::string& what) {
      absl::StatusOr<PointCloud> out = ParsePointCloud(b, {}, name);
      if (out.ok()) {
        ++ok;
        EXPECT_FALSE(out->empty());
        return;
      }
      ++invalid;
      EXPECT_EQ(out.status().code(), absl::StatusCode::kInvalidArgument)
          << name << " " << what << ": " << out.status();
      EXPECT_THAT(std::string(out.status().message()), HasSubstr(name));
    };
    if (seed.prefixes) {
      for (std::size_t len = 0; len < seed.bytes.size(); ++len) {
        check(seed.bytes.substr(0, len), absl::StrCat("prefix ", len));
      }
    }
    if (seed.bytes.empty()) continue;
    for (int m = 0; m < seed.mutations; ++m) {
      std::string b = seed.bytes;
      const int edits = 1 + static_cast<int>(rng() % 3);
      for (int e = 0; e < edits; ++e) {
        const std::size_t at = rng() % b.size();
        if (rng() % 2 == 0) {
          b[at] = kInteresting[rng() % sizeof kInteresting];
        } else {
          b[at] = static_cast<char>(rng() & 0xff);
        }
      }
      check(b, absl::StrCat("mutation ", m));
    }
  }
  EXPECT_GT(ok, 0u);
  EXPECT_GT(invalid, 0u);
}

// ---------------------------------------------------------------------------------------------
// Malformed corpus: exact code and a message substring, through memory and through a file.
// ---------------------------------------------------------------------------------------------

struct BadCase {
  std::string name;  // test name; the file is name + ext
  std::string ext;
  std::string bytes;
  std::string substr;
  CloudReadOptions options;
  absl::StatusCode code = absl::StatusCode::kInvalidArgument;
};

std::vector<BadCase> Corpus() {
  std::vector<BadCase> c;
  // The corpus checks the messages a user sees for their own file, quoted tokens included.
  auto add = [&](std::string name, std::string ext, std::string bytes, std::string substr,
                 CloudReadOptions options = {}) {
    options.quote_content = true;
    c.push_back(
        BadCase{std::move(name), std::move(ext), std::move(bytes), std::move(substr), options});
  };
  CloudReadOptions unlimited;
  unlimited.max_points = std::numeric_limits<std::size_t>::max();
  CloudReadOptions max2;
  max2.max_points = 2;
  CloudReadOptions drop;
  drop.non_finite = NonFinitePolicy::kDrop;
  const std::string le = "binary_little_endian";
  const std::string xyz_props = "property float x\nproperty float y\nproperty float z\n";

  // --- generic / detection
  add("EmptyFile", ".ply", "", "file is empty (0 bytes)");
  add("EmptyFileNoExtension", "", "", "file is empty");
  add("BinaryNeitherFormat", "",
      std::string("\x7f"
                  "ELF\x02\x01\x01\x00\x00\x00",
                  10),
      "binary content that is neither PLY nor PCD");
  add("UnknownExtension", ".stl", "solid ball\nfacet normal 0 0 1\n",
      "extension '.stl' is not one of");

  // --- PLY header
  add("OnlyPly", ".ply", "ply", "no 'end_header' line");
  add("OnlyPlyNewline", ".ply", "ply\n", "no 'end_header' line");
  add("MissingEndHeader", ".ply", "ply\nformat ascii 1.0\nelement vertex 1\n" + xyz_props,
      "no 'end_header' line");
  add("WrongMagic", ".ply", "plx\nformat ascii 1.0\nend_header\n",
      "first line must be 'ply', got 'plx'");
  add("MissingFormat", ".ply", "ply\nelement vertex 1\n" + xyz_props + "end_header\n1 2 3\n",
      "no 'format' line");
  add("UnknownEncoding", ".ply", PlyHead("binary_middle_endian", kXyzFloat),
      "unknown format 'binary_middle_endian'");
  add("UnsupportedVersion", ".ply", "ply\nformat ascii 2.0\nend_header\n",
      "unsupported PLY version '2.0'");
  add("MalformedElementLine", ".ply", PlyHead("ascii", "element vertex\n" + xyz_props),
      "header line 3: malformed 'element' line 'element vertex'");
  add("NegativeCount", ".ply", PlyHead("ascii", "element vertex -3\n" + xyz_props),
      "count '-3' is not a non-negative integer");
  add("CountOverflowsUint64", ".ply",
      PlyHead("ascii", "element vertex 99999999999999999999999\n" + xyz_props),
      "count '99999999999999999999999' is not a non-negative integer");
  add("UnknownKeyword", ".ply", PlyHead("ascii", "colour red\n" + std::string(kXyzFloat)),
      "malformed header line 'colour red' (unknown keyword 'colour')");
  add("PropertyBeforeElement", ".ply", PlyHead("ascii", xyz_props),
      "'property' before any 'element'");
  add("UnknownPropertyType", ".ply",
      PlyHead(le, "element vertex 1\nproperty float128 x\nproperty float y\nproperty float z\n"),
      "unknown property type 'float128' for property 'x'");
  add("UnknownListItemType", ".ply",
      PlyHead(le, std::string(kXyzFloat) + "property list uchar quad q\n"),
      "unknown property type 'quad' for the items of list property 'q'");
  add("ListCountTypeFloat", ".ply",
      PlyHead(le, std::string(kXyzFloat) + "property list float int q\n"),
      "the count type must be an integer type");
  add("ListPropertyAsCoordinate", ".ply",
      PlyHead(le,
              "element vertex 1\nproperty list uchar float x\nproperty float y\n"
              "property float z\n"),
      "vertex property 'x' is a list");
  add("DuplicateProperty", ".ply", PlyHead("ascii", std::string(kXyzFloat) + "property float x\n"),
      "property 'x' declared twice in element 'vertex'");
  add("DuplicateElement", ".ply",
      PlyHead("ascii", std::string(kXyzFloat) + "element vertex 1\nproperty float x\n"),
      "element 'vertex' declared twice");
  add("MissingZ", ".ply",
      PlyHead("ascii", "element vertex 1\nproperty float x\nproperty float y\n") + "1 2\n",
      "has no property 'z'");
  add("NoVertexElement", ".ply",
      PlyHead("ascii", "element face 1\nproperty list uchar int v\n") + "0\n",
      "no 'element vertex'");
  add("ElementWithoutProperties", ".ply",
      PlyHead("ascii", "element junk 5\n" + std::string(kXyzFloat)),
      "element 'junk' has 5 instances but no properties");

  // --- PLY counts
  add("ZeroVertices", ".ply", PlyHead(le, "element vertex 0\n" + xyz_props), "declares 0 points");
  add("HugeCountAboveMaxPoints", ".ply",
      PlyHead(le, "element vertex 1000000000000\n" + xyz_props) + std::string(12, '\0'),
      "declares 1000000000000 points, above the limit max_points=20000000");
  add("HugeCountBinaryNoLimit", ".ply",
      PlyHead(le, "element vertex 1000000000000\n" + xyz_props) + std::string(24, '\0'),
      "truncated: 'element vertex 1000000000000' needs at least 1000000000000 × 12 bytes but only "
      "24 bytes",
      unlimited);
  add("HugeCountAsciiNoLimit", ".ply",
      PlyHead("ascii", "element vertex 1000000000000\n" + xyz_props) + "1 2 3\n4 5 6\n",
      "declares 1000000000000 lines but the file ends after 2", unlimited);
  add("HugeFaceCountBinary", ".ply",
      PlyHead(le, "element vertex 1\n" + xyz_props +
                      "element face 1000000000000\nproperty list uchar int v\n") +
          std::string(12, '\0') + std::string(3, '\0'),
      "truncated in element 'face' instance 3 of 1000000000000", unlimited);
  add("CountAboveMaxPoints", ".ply",
      PlyHead("ascii", "element vertex 3\n" + xyz_props) + "1 2 3\n4 5 6\n7 8 9\n",
      "declares 3 points, above the limit max_points=2", max2);
  add("TruncatedBinaryPayload", ".ply",
      Buf().S(PlyHead(le, kXyzFloat)).P3f(1, 2, 3).P(4.f).P(5.f).str(),
      "needs at least 2 × 12 bytes but only 20 bytes follow the header");
  add("BinaryPayloadLongerThanDeclared", ".ply",
      Buf().S(PlyHead(le, kXyzFloat)).P3f(1, 2, 3).P3f(4, 5, 6).P3f(7, 8, 9).str(),
      "12 bytes after the declared elements; the declared counts (vertex 2) do not match");
  add("TruncatedFaceAfterVertices", ".ply",
      Buf()
          .S(PlyHead(le, std::string(kXyzFloat) + "element face 1\nproperty list uchar int v\n"))
          .P3f(1, 2, 3)
          .P3f(4, 5, 6)
          .P<std::uint8_t>(3)
          .P<std::int32_t>(0)
          .str(),
      "list 'v' of 3 items runs past the end of the file");
  add("VertexListRunsPastEnd", ".ply",
      Buf()
          .S(PlyHead(le, "element vertex 1\n" + xyz_props + "property list uchar float samples\n"))
          .P3f(1, 2, 3)
          .P<std::uint8_t>(200)
          .P(1.f)
          .str(),
      "vertex 0: list 'samples' of 200 items runs past the end");
  add("NegativeListLength", ".ply",
      Buf(true)
          .S(PlyHead("binary_big_endian",
                     "element vertex 1\n" + xyz_props + "property list int float samples\n"))
          .P3f(1, 2, 3)
          .P<std::int32_t>(-5)
          .str(),
      "list 'samples' has negative length -5");
  add("LabelOutOfInt32", ".ply",
      Buf()
          .S(PlyHead(le, "element vertex 1\n" + xyz_props + "property uint label\n"))
          .P3f(1, 2, 3)
          .P<std::uint32_t>(4000000000u)
          .str(),
      "label 4000000000 does not fit a 32-bit signed integer");

  // --- PLY ascii body
  add("FewerAsciiLinesThanDeclared", ".ply",
      PlyHead("ascii", "element vertex 3\n" + xyz_props) + "1 2 3\n4 5 6\n",
      "element 'vertex' declares 3 lines but the file ends after 2");
  add("MoreAsciiLinesThanDeclared", ".ply", PlyHead("ascii", kXyzFloat) + "1 2 3\n4 5 6\n7 8 9\n",
      "more lines than the header declares (line 10: '7 8 9')");
  add("NonNumericToken", ".ply", PlyHead("ascii", kXyzFloat) + "1 2 3\n4 abc 6\n",
      "line 9: vertex 1 property 'y' (float) is not a valid number: 'abc'");
  add("TooFewValues", ".ply", PlyHead("ascii", kXyzFloat) + "1 2 3\n4 5\n",
      "vertex 1 has too few values (nothing for property 'z')");
  add("TooManyValues", ".ply", PlyHead("ascii", kXyzFloat) + "1 2 3 4\n4 5 6\n",
      "vertex 0 has more values than its 3 properties (extra '4')");
  add("ColorOutOfRange", ".ply",
      PlyHead("ascii", "element vertex 1\n" + xyz_props +
                           "property uchar red\nproperty uchar green\nproperty uchar blue\n") +
          "1 2 3 256 0 0\n",
      "property 'red' (uchar) is not a valid number: '256'");
  add("BadListLengthAscii", ".ply",
      PlyHead("ascii", "element vertex 1\n" + xyz_props + "property list uchar int q\n") +
          "1 2 3 x\n",
      "list 'q' length 'x' is not a valid uchar");
  add("NanUnderReject", ".ply", PlyHead("ascii", kXyzFloat) + "1 2 3\n4 nan 6\n",
      "point 1 (0-based) has a non-finite coordinate (x=4 y=nan z=6)");
  add("InfBinaryUnderReject", ".ply",
      Buf()
          .S(PlyHead(le, kXyzFloat))
          .P3f(std::numeric_limits<float>::infinity(), 0, 0)
          .P3f(1, 2, 3)
          .str(),
      "point 0 (0-based) has a non-finite coordinate (x=inf");
  add("AllNanUnderDrop", ".ply", PlyHead("ascii", kXyzFloat) + "nan 0 0\n0 -inf 0\n",
      "all 2 points have non-finite coordinates", drop);

  // --- PCD
  const std::string xyz_pcd = PcdHead("x y z", "4 4 4", "F F F", "1 1 1", 2, "ascii");
  add("PcdMissingFields", ".pcd",
      "VERSION 0.7\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA ascii\n1 2 3\n",
      "PCD header has no FIELDS line");
  add("PcdMissingData", ".pcd", "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\n",
      "PCD header has no DATA line");
  add("PcdUnknownData", ".pcd", "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nDATA zip\n",
      "unknown DATA encoding 'zip'");
  add("PcdUnknownKeyword", ".pcd", "VERSION 0.7\nFIELDS x y z\nCOLOUR 1\n",
      "PCD header line 3: malformed header line 'COLOUR 1' (unknown keyword 'COLOUR')");
  add("PcdWidthTimesHeightNotPoints", ".pcd",
      "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 640\nHEIGHT 480\n"
      "POINTS 1000\nDATA binary\n",
      "WIDTH × HEIGHT = 640 × 480 = 307200 does not match POINTS 1000");
  add("PcdSizeCountMismatch", ".pcd", PcdHead("x y z", "4 4", "F F F", "1 1 1", 1, "ascii"),
      "FIELDS has 3 entries but SIZE has 2");
  add("PcdBadSize", ".pcd", PcdHead("x y z", "4 4 3", "F F F", "1 1 1", 1, "ascii"),
      "field 'z' has SIZE '3'");
  add("PcdHalfFloat", ".pcd", PcdHead("x y z", "4 4 2", "F F F", "1 1 1", 1, "ascii"),
      "field 'z' has TYPE F with SIZE 2");
  add("PcdIntegerX", ".pcd", PcdHead("x y z", "4 4 4", "U F F", "1 1 1", 1, "ascii"),
      "field 'x' must be TYPE F, SIZE 4 or 8, COUNT 1; got TYPE U");
  add("PcdXCountTwo", ".pcd", PcdHead("x y z", "4 4 4", "F F F", "2 1 1", 1, "ascii"),
      "got TYPE F SIZE 4 COUNT 2");
  add("PcdMissingZ", ".pcd", PcdHead("x y intensity", "4 4 4", "F F F", "1 1 1", 1, "ascii"),
      "FIELDS (x y intensity) has no 'z' field");
  add("PcdZeroPoints", ".pcd", PcdHead("x y z", "4 4 4", "F F F", "1 1 1", 0, "binary"),
      "declares 0 points");
  add("PcdAboveMaxPoints", ".pcd",
      PcdHead("x y z", "4 4 4", "F F F", "1 1 1", 3, "ascii") + "1 2 3\n1 2 3\n1 2 3\n",
      "PCD header declares 3 points, above the limit max_points=2", max2);
  add("PcdMalformedWidth", ".pcd", "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH ten\n",
      "malformed header line 'WIDTH ten'");
  add("PcdAsciiFewerLines", ".pcd", xyz_pcd + "1 2 3\n",
      "header declares 2 points but the file has 1 data lines");
  add("PcdAsciiMoreLines", ".pcd", xyz_pcd + "1 2 3\n4 5 6\n7 8 9\n",
      "more lines than the 2 points declared");
  add("PcdAsciiNonNumeric", ".pcd", xyz_pcd + "1 2 3\n4 5 six\n",
      "point 1 field 'z' is not a number: 'six'");
  add("PcdAsciiNanUnderReject", ".pcd", xyz_pcd + "nan nan nan\n4 5 6\n",
      "point 0 (0-based) has a non-finite coordinate");
  add("PcdBinaryTruncated", ".pcd",
      Buf().S(PcdHead("x y z", "4 4 4", "F F F", "1 1 1", 2, "binary")).P3f(1, 2, 3).str(),
      "PCD binary data truncated: header declares 2 points × 12 bytes but only 12 bytes");
  add("PcdBinaryHugePoints", ".pcd",
      PcdHead("x y z", "4 4 4", "F F F", "1 1 1", 1000000000000, "binary") + "xxxx",
      "above the limit max_points");
  add("PcdBinaryLonger", ".pcd",
      Buf().S(PcdHead("x y z", "4 4 4", "F F F", "1 1 1", 1, "binary")).P3f(1, 2, 3).P(9.f).str(),
      "PCD binary data is 16 bytes but POINTS 1 × 12 bytes = 12");
  const std::string head1 = PcdHead("x y z", "4 4 4", "F F F", "1 1 1", 1, "binary_compressed");
  add("PcdCompressedNoPrefix", ".pcd", head1 + "\x01\x02", "need at least the 8-byte size prefix");
  add("PcdCompressedSizeTooBig", ".pcd",
      Buf().S(head1).P<std::uint32_t>(1000).P<std::uint32_t>(12).S("abc").str(),
      "compressed size 1000 exceeds the 3 bytes that follow");
  add("PcdCompressedWrongUncompressedSize", ".pcd",
      Buf().S(head1).P<std::uint32_t>(3).P<std::uint32_t>(4000000000u).S("abc").str(),
      "uncompressed size 4000000000 does not match POINTS × point size = 1 × 12 = 12");
  add("PcdCompressedImpossibleRatio", ".pcd",
      Buf()
          .S(PcdHead("x y z", "4 4 4", "F F F", "1 1 1", 1000000, "binary_compressed"))
          .P<std::uint32_t>(2)
          .P<std::uint32_t>(12000000)
          .S("\x01\x02")
          .str(),
      "uncompressed size 12000000 is impossible for a compressed size of 2");
  add("LzfBackReferenceBeforeStart", ".pcd",
      Buf().S(head1).P<std::uint32_t>(2).P<std::uint32_t>(12).S(std::string("\x20\x00", 2)).str(),
      "back-reference 1 bytes back from output offset 0 points before the start of the output");
  add("LzfLiteralPastEnd", ".pcd",
      Buf()
          .S(head1)
          .P<std::uint32_t>(4)
          .P<std::uint32_t>(12)
          .S("\x1f"
             "abc")
          .str(),
      "literal run past the end of the compressed block");
  add("PcdCompressedTrailingBytes", ".pcd",
      Buf()
          .S(head1)
          .P<std::uint32_t>(4)
          .P<std::uint32_t>(12)
          .S(std::string("\x00"
                         "a\xe0\x10",
                         4))
          .S("x")
          .str(),
      "PCD binary_compressed has 1 bytes after the compressed block");
  add("LzfOutputOverflow", ".pcd",
      Buf()
          .S(head1)
          .P<std::uint32_t>(5)
          .P<std::uint32_t>(12)
          .S(std::string("\x00"
                         "a\xe0\x10\x00",
                         5))
          .str(),
      "output longer than the declared uncompressed size");
  add("LzfShortOutput", ".pcd",
      Buf()
          .S(head1)
          .P<std::uint32_t>(4)
          .P<std::uint32_t>(12)
          .S("\x02"
             "abc")
          .str(),
      "decompresses to 3 bytes but the header declares 12");
  add("LzfTruncatedBackReference", ".pcd",
      Buf()
          .S(head1)
          .P<std::uint32_t>(3)
          .P<std::uint32_t>(12)
          .S(std::string("\x00"
                         "a\xe0",
                         3))
          .str(),
      "back-reference length past the end of the block");

  // --- XYZ
  add("XyzTwoColumns", ".xyz", "1 2 3\n4 5\n", "XYZ line 2 has 2 columns, need at least 3");
  add("XyzTwoColumnsCsv", ".csv", "1,2\n", "XYZ line 1 has 2 columns");
  add("XyzZeroPoints", ".xyz", "# only a comment\n\n   \n# another\n", "XYZ has no points");
  add("XyzNonNumeric", ".xyz", "1 2 3\n1 two 3\n",
      "XYZ line 2 column 2 (y) is not a number: 'two'");
  add("XyzHeaderRow", ".csv", "x,y,z\n1,2,3\n", "XYZ line 1 column 1 (x) is not a number: 'x'");
  add("XyzInfUnderReject", ".xyz", "1 2 3\n1 2 inf\n", "point 1 (0-based) has a non-finite");
  add("XyzAboveMaxPoints", ".xyz", "1 2 3\n4 5 6\n7 8 9\n", "XYZ has more than max_points=2", max2);
  add("XyzDoubleSign", ".xyz", "+-1 2 3\n", "column 1 (x) is not a number: '+-1'");
  return c;
}

std::vector<Seed> RobustnessSeeds() {
  std::vector<Seed> seeds;
  for (auto& [name, bytes] : ValidSamples()) {
    seeds.push_back({name, bytes, true, INKCELL_CLOUD_IO_MUTATIONS});
  }
  for (BadCase& bc : Corpus()) {
    seeds.push_back({bc.name + bc.ext, std::move(bc.bytes), false,
                     std::max(1, INKCELL_CLOUD_IO_MUTATIONS / 8)});
  }
  return seeds;
}

class CloudIoCorpusTest : public ::testing::TestWithParam<BadCase> {};

TEST_P(CloudIoCorpusTest, RefusedWithExactCodeAndMessage) {
  const BadCase& bc = GetParam();
  const std::string hint = bc.name + bc.ext;
  CloudReadReport report;
  absl::StatusOr<PointCloud> out = ParsePointCloud(bc.bytes, bc.options, hint, &report);
  ASSERT_FALSE(out.ok()) << "accepted " << out->size() << " points";
  EXPECT_EQ(out.status().code(), bc.code) << out.status();
  EXPECT_THAT(std::string(out.status().message()), HasSubstr(bc.substr));
  EXPECT_THAT(std::string(out.status().message()), HasSubstr(hint));

  // Same through a file: the message names the path.
  const std::string path = WriteTemp(hint, bc.bytes);
  out = ReadPointCloud(path, bc.options, &report);
  ASSERT_FALSE(out.ok());
  EXPECT_EQ(out.status().code(), bc.code) << out.status();
  EXPECT_THAT(std::string(out.status().message()), HasSubstr(bc.substr));
  EXPECT_THAT(std::string(out.status().message()), HasSubstr(path));
  std::remove(path.c_str());
}

INSTANTIATE_TEST_SUITE_P(Malformed, CloudIoCorpusTest, ::testing::ValuesIn(Corpus()),
                         [](const ::testing::TestParamInfo<BadCase>& info) {
                           return info.param.name;
                         });

TEST(CloudIoTest, DefaultMessagesNeverQuoteTheFilesContent) {
  // A daemon asked to read /etc/passwd as a scan must not hand its first line to the client.
  const std::string passwd = "root:x:0:0:root:/root:/bin/bash\ndaemon:x:1:1::/:/sbin/nologin\n";
  for (const char* hint : {"", "passwd", "passwd.ply", "passwd.xyz", "passwd.pcd"}) {
    absl::StatusOr<PointCloud> r = ParsePointCloud(passwd, CloudReadOptions{}, hint);
    ASSERT_FALSE(r.ok()) << hint;
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << hint;
    EXPECT_THAT(r.status().message(), Not(HasSubstr("root"))) << hint;
    EXPECT_THAT(r.status().message(), Not(HasSubstr("x:0"))) << hint;
  }
  CloudReadOptions quoting;
  quoting.quote_content = true;
  EXPECT_THAT(ParsePointCloud("plx\nformat ascii 1.0\n", quoting, "a.ply").status().message(),
              HasSubstr("'plx'"));
  EXPECT_THAT(ParsePointCloud("plx\nformat ascii 1.0\n", {}, "a.ply").status().message(),
              HasSubstr("<3 bytes, not shown>"));
}

}  // namespace
}  // namespace inkcell
