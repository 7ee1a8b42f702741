// float_image.h against OpenCV's own results (the definitions it follows) and against what a
// streak must do to a point of light.
#include "services/inspection/core/float_image.h"

#include <cmath>
#include <random>

#include "gtest/gtest.h"
#include "opencv2/core.hpp"
#include "opencv2/imgproc.hpp"
#include "services/inspection/core/onnx_window.h"

namespace inkcell::inspection {
namespace {

FloatImage Noise(int w, int h, int c, unsigned seed) {
  FloatImage img(w, h, c);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  for (float& v : img.data) v = u(rng);
  return img;
}

cv::Mat AsMat(const FloatImage& img) {
  return cv::Mat(img.height, img.width, CV_32FC(img.channels), const_cast<float*>(img.data.data()))
      .clone();
}

// The largest difference between an image and an OpenCV result of the same size.
double MaxDiff(const FloatImage& ours, const cv::Mat& theirs) {
  EXPECT_EQ(ours.width, theirs.cols);
  EXPECT_EQ(ours.height, theirs.rows);
  EXPECT_EQ(ours.channels, theirs.channels());
  if (ours.width != theirs.cols || ours.height != theirs.rows) return 1e9;
  double worst = 0;
  for (int y = 0; y < ours.height; ++y) {
    const float* a = ours.row(y);
    const float* b = theirs.ptr<float>(y);
    for (int j = 0; j < ours.width * ours.channels; ++j) {
      worst = std::max(worst, static_cast<double>(std::abs(a[j] - b[j])));
    }
  }
  return worst;
}

TEST(ResizeArea, IsOpenCvsInterAreaShrinkingAndEnlarging) {
  struct Case {
    int w, h, c, out_w, out_h;
  } cases[] = {
      {305, 305, 3, 256, 256},    // the network's window at 480 × 360
      {2075, 2075, 3, 256, 256},  // at 2592 × 1944
      {512, 512, 1, 256, 256},    // an integer factor
      {513, 300, 1, 256, 100},    // a factor just above 2, different per axis
      {200, 200, 3, 256, 256},    // a small ball: enlarged
      {300, 200, 1, 256, 256},    // shrunk along x, enlarged along y
      {7, 5, 2, 3, 2},            // tiny
      {1, 1, 1, 4, 4},
  };
  unsigned seed = 1;
  for (const Case& k : cases) {
    SCOPED_TRACE(testing::Message()
                 << k.w << "x" << k.h << "x" << k.c << " -> " << k.out_w << "x" << k.out_h);
    const FloatImage img = Noise(k.w, k.h, k.c, seed++);
    cv::Mat theirs;
    cv::resize(AsMat(img), theirs, cv::Size(k.out_w, k.out_h), 0, 0, cv::INTER_AREA);
    EXPECT_LT(MaxDiff(ResizeArea(img, k.out_w, k.out_h), theirs), 2e-6);
  }
}

TEST(ResizeArea, KeepsTheMeanOfAWholeShrink) {
  const FloatImage img = Noise(768, 768, 1, 9);
  double in = 0, out = 0;
  for (float v : img.data) in += v;
  const FloatImage small = ResizeArea(img, 256, 256);
  for (float v : small.data) out += v;
  EXPECT_NEAR(in / img.data.size(), out / small.data.size(), 1e-6);
}

// The network's window (onnx_window.h) as the OpenCV pipeline it replaced made it: the window
// cut with the edge pixels repeated, scaled to [0, 1], area-resampled.
TEST(WindowInput, IsTheOpenCvPipelinesWindow) {
  struct Case {
    int channels, bit_depth;
    BallWindow w;
  } cases[] = {
      {3, 8, {-40, 30, 300, 256}},   // past the left edge
      {1, 8, {100, -20, 180, 256}},  // grey, enlarged, past the top
      {3, 16, {60, 50, 333, 128}},   // 16-bit, past the right and bottom edges
  };
  std::mt19937 rng(5);
  for (const Case& k : cases) {
    SCOPED_TRACE(testing::Message() << k.channels << " channels, " << k.bit_depth << " bit");
    Photo photo = MakePhoto(320, 240, k.channels, k.bit_depth);
    for (auto& b : photo.data) b = static_cast<std::uint8_t>(rng());
    const int type = CV_MAKETYPE(k.bit_depth == 16 ? CV_16U : CV_8U, k.channels);
    const cv::Mat view(photo.height, photo.width, type, photo.data.data());
    cv::Mat rgb, f, crop, small;
    if (k.channels == 1) {
      cv::cvtColor(view, rgb, cv::COLOR_GRAY2RGB);
    } else {
      rgb = view;
    }
    rgb.convertTo(f, CV_32F, 1.0 / photo.max_value());
    const cv::Rect want(k.w.x0, k.w.y0, k.w.side, k.w.side);
    const cv::Rect inside = want & cv::Rect(0, 0, f.cols, f.rows);
    cv::copyMakeBorder(f(inside), crop, inside.y - want.y, want.br().y - inside.br().y,
                       inside.x - want.x, want.br().x - inside.br().x, cv::BORDER_REPLICATE);
    cv::resize(crop, small, cv::Size(k.w.pixels, k.w.pixels), 0, 0, cv::INTER_AREA);
    const std::vector<float> ours = WindowInput(photo, k.w);
    const std::size_t plane = static_cast<std::size_t>(k.w.pixels) * k.w.pixels;
    ASSERT_EQ(ours.size(), 3 * plane);
    double worst = 0;
    for (int y = 0; y < k.w.pixels; ++y) {
      for (int x = 0; x < k.w.pixels; ++x) {
        for (int c = 0; c < 3; ++c) {
          worst = std::max(
              worst, static_cast<double>(
                         std::abs(ours[c * plane + static_cast<std::size_t>(y) * k.w.pixels + x] -
                                  small.ptr<float>(y)[3 * x + c])));
        }
      }
    }
    EXPECT_LT(worst, 2e-6);
  }
}

TEST(WindowFraction, IsTheMasksAreaShareWithNothingPastTheImage) {
  Mask m = MakeMask(100, 80);
  for (int y = 10; y < 70; ++y) {
    for (int x = 20; x < 100; ++x) m.Set(x, y, true);  // reaches the right edge
  }
  const BallWindow w{50, 0, 100, 25};  // 4 × 4 image pixels per window pixel, half past x = 100
  const std::vector<float> f = WindowFraction(m, w);
  ASSERT_EQ(f.size(), 25u * 25u);
  EXPECT_FLOAT_EQ(f[5 * 25 + 5], 1.0f);   // inside
  EXPECT_FLOAT_EQ(f[5 * 25 + 15], 0.0f);  // past the image: nothing, not the edge repeated
  EXPECT_FLOAT_EQ(f[2 * 25 + 5], 0.5f);   // rows 8-11: 10 and 11 set
  EXPECT_FLOAT_EQ(f[20 * 25 + 5], 0.0f);  // below the mask
}

TEST(BlurGaussian, IsOpenCvsGaussianBlurWithRepeatedEdges) {
  for (double sigma : {0.6, 1.1, 1.5, 2.7, 6.0}) {
    SCOPED_TRACE(sigma);
    FloatImage img = Noise(97, 64, 3, 3);
    cv::Mat theirs;
    cv::GaussianBlur(AsMat(img), theirs, cv::Size(), sigma, sigma, cv::BORDER_REPLICATE);
    BlurGaussian(&img, sigma);
    EXPECT_LT(MaxDiff(img, theirs), 2e-6);
  }
  FloatImage same = Noise(10, 10, 1, 4);
  const std::vector<float> before = same.data;
  BlurGaussian(&same, 0);
  EXPECT_EQ(same.data, before);
}

TEST(BlurStreak, SpreadsAPointAlongTheSegmentAndKeepsItsLight) {
  for (double deg : {0.0, 30.0, 90.0, 137.0}) {
    SCOPED_TRACE(deg);
    const double length = 9;
    FloatImage img(41, 41, 1);
    img.row(20)[20] = 1;
    BlurStreak(&img, length, deg);
    double total = 0, along_lo = 1e9, along_hi = -1e9, across = 0, along2 = 0;
    const double a = deg * M_PI / 180, ux = std::cos(a), uy = std::sin(a);
    for (int y = 0; y < 41; ++y) {
      for (int x = 0; x < 41; ++x) {
        const double v = img.row(y)[x];
        if (v <= 0) continue;
        total += v;
        const double dx = x - 20, dy = y - 20;
        along2 += v * (dx * ux + dy * uy) * (dx * ux + dy * uy);
        along_lo = std::min(along_lo, dx * ux + dy * uy);
        along_hi = std::max(along_hi, dx * ux + dy * uy);
        across = std::max(across, std::abs(-dx * uy + dy * ux));
      }
    }
    EXPECT_NEAR(total, 1.0, 1e-5);
    // The light covers the segment (and the pixels the bilinear split reaches past its ends) and
    // is spread evenly along it: a uniform segment's mean square is length² / 12.
    EXPECT_GT(along_hi - along_lo, length - 1.0);
    EXPECT_LT(along_hi - along_lo, length + 2 * (std::abs(ux) + std::abs(uy)));
    EXPECT_NEAR(along2 / total, length * length / 12, 0.05 * length * length / 12);
    EXPECT_LT(across, 1.5);
    EXPECT_NEAR(along_hi, -along_lo, 1e-9 + 1.5);  // centred
  }
  FloatImage flat(20, 10, 3);
  for (float& v : flat.data) v = 0.25f;
  BlurStreak(&flat, 7, 20);
  for (float v : flat.data) ASSERT_NEAR(v, 0.25f, 1e-6);
}

}  // namespace
}  // namespace inkcell::inspection
