// The ONNX segmenter against a tiny model the test builds itself (testdata/
// make_test_segmenter.py, via Debian's /usr/bin/python3 with python3-onnx): one fixed 3 × 3
// convolution whose masks can be predicted exactly.
#include "services/inspection/core/onnx_segmenter.h"

#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <string>

#include "gtest/gtest.h"
#include "services/inspection/core/image.h"

namespace inkcell::inspection {

// Builds the model into the test's temp dir; "" (with `why`) when it cannot. Also used by
// inspection_test.cc.
std::string BuildTestSegmenter(std::string* why) {
  if (::access("/usr/bin/python3", X_OK) != 0) {
    *why = "/usr/bin/python3 is missing (Debian's python3 with python3-onnx builds the model)";
    return "";
  }
  const std::string out = ::testing::TempDir() + "/inkcell_test_segmenter.onnx";
  const std::string cmd = std::string("/usr/bin/python3 '") + INKCELL_ONNX_BUILDER + "' '" + out +
                          "' 2> '" + out + ".err'";
  const int st = std::system(cmd.c_str());
  const int rc = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  if (rc == 3) {
    *why = "python3-onnx / python3-numpy are not installed for /usr/bin/python3";
    return "";
  }
  if (rc != 0) {
    *why = "the model builder failed (see " + out + ".err)";
    return "";
  }
  return out;
}

namespace {

// 40 × 30 RGB: red 0.2 in columns 10..15 (a "groove"), 0.8 elsewhere; green 0 in rows 5..12
// of columns 20..31 ("ink"), 0.5 elsewhere.
Photo TestPhoto() {
  Photo p = MakePhoto(40, 30, 3, 8);
  for (int y = 0; y < 30; ++y)
    for (int x = 0; x < 40; ++x) {
      std::uint8_t* px = &p.data[(static_cast<std::size_t>(y) * 40 + x) * 3];
      px[0] = (x >= 10 && x <= 15) ? 51 : 204;
      px[1] = (y >= 5 && y <= 12 && x >= 20 && x <= 31) ? 0 : 128;
      px[2] = 100;
    }
  return p;
}

TEST(OnnxSegmenterTest, TinyModelGivesThePredictedMasks) {
  std::string why;
  const std::string model = BuildTestSegmenter(&why);
  if (model.empty()) GTEST_SKIP() << why;
  absl::StatusOr<OnnxSegmenter> seg = OnnxSegmenter::Load(model, {});
  ASSERT_TRUE(seg.ok()) << seg.status();
  const Photo p = TestPhoto();
  absl::StatusOr<Mask> groove = seg->Segment(p, OnnxSegmenter::kGroove);
  absl::StatusOr<Mask> ink = seg->Segment(p, OnnxSegmenter::kInk);
  ASSERT_TRUE(groove.ok()) << groove.status();
  ASSERT_TRUE(ink.ok()) << ink.status();
  // A 3 × 3 mean keeps a band's edge where it is for these contrasts (see the builder). The
  // convolution pads with zeros (dark), so the one-pixel image border is left out.
  for (int y = 1; y < 29; ++y)
    for (int x = 1; x < 39; ++x) {
      EXPECT_EQ(groove->at(x, y), x >= 10 && x <= 15) << x << "," << y;
      EXPECT_EQ(ink->at(x, y), y >= 5 && y <= 12 && x >= 20 && x <= 31) << x << "," << y;
    }
  // A fixed input size: the image is resized to it and the logits back; a grey 16-bit photo is
  // replicated into the three channels.
  OnnxOptions fixed;
  fixed.input_width = 80;
  fixed.input_height = 60;
  absl::StatusOr<OnnxSegmenter> seg2 = OnnxSegmenter::Load(model, fixed);
  ASSERT_TRUE(seg2.ok()) << seg2.status();
  absl::StatusOr<Mask> g2 = seg2->Segment(p, OnnxSegmenter::kGroove);
  ASSERT_TRUE(g2.ok()) << g2.status();
  for (int y = 2; y < 28; ++y)
    for (int x = 2; x < 38; ++x) EXPECT_EQ(g2->at(x, y), x >= 10 && x <= 15) << x << "," << y;
  Photo grey = MakePhoto(20, 10, 1, 16);
  auto* s16 = reinterpret_cast<std::uint16_t*>(grey.data.data());
  for (int i = 0; i < 200; ++i) s16[i] = (i % 20) < 5 ? 6553 : 60000;
  absl::StatusOr<Mask> g3 = seg->Segment(grey, OnnxSegmenter::kGroove);
  ASSERT_TRUE(g3.ok()) << g3.status();
  for (int y = 1; y < 9; ++y)
    for (int x = 1; x < 19; ++x) EXPECT_EQ(g3->at(x, y), x < 5) << x << "," << y;
  // Errors: channel, missing and unreadable files.
  EXPECT_EQ(seg->Segment(p, 2).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(OnnxSegmenter::Load("/nonexistent/m.onnx", {}).status().code(),
            absl::StatusCode::kNotFound);
  absl::StatusOr<OnnxSegmenter> bad = OnnxSegmenter::Load(model + ".err", {});
  EXPECT_FALSE(bad.ok());
}

}  // namespace
}  // namespace inkcell::inspection
