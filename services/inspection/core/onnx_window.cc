#include "services/inspection/core/onnx_window.h"

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "opencv2/core.hpp"
#include "opencv2/imgproc.hpp"

namespace inkcell::inspection {

namespace {

// The window's pixels of `img` (edge pixels repeated past the image), side × side.
cv::Mat WindowCrop(const cv::Mat& img, const BallWindow& w) {
  const cv::Rect want(w.x0, w.y0, w.side, w.side);
  const cv::Rect inside = want & cv::Rect(0, 0, img.cols, img.rows);
  cv::Mat crop;
  if (inside.empty()) return cv::Mat::zeros(w.side, w.side, img.type());
  cv::copyMakeBorder(img(inside), crop, inside.y - want.y, want.br().y - inside.br().y,
                     inside.x - want.x, want.br().x - inside.br().x, cv::BORDER_REPLICATE);
  return crop;
}

cv::Mat PhotoRgbFloat(const Photo& photo) {
  const int type = CV_MAKETYPE(photo.bit_depth == 16 ? CV_16U : CV_8U, photo.channels);
  const cv::Mat view(photo.height, photo.width, type, const_cast<std::uint8_t*>(photo.data.data()));
  cv::Mat rgb, f;
  if (photo.channels == 1) {
    cv::cvtColor(view, rgb, cv::COLOR_GRAY2RGB);
  } else {
    rgb = view;
  }
  rgb.convertTo(f, CV_32F, 1.0 / photo.max_value());
  return f;
}

}  // namespace

BallWindow WindowAroundBall(double cx, double cy, double r, int pixels, double margin) {
  BallWindow w;
  w.side = std::max(1, static_cast<int>(std::ceil(2 * margin * r)));
  w.x0 = static_cast<int>(std::floor(cx + 0.5 - 0.5 * w.side));
  w.y0 = static_cast<int>(std::floor(cy + 0.5 - 0.5 * w.side));
  w.pixels = pixels;
  return w;
}

std::vector<float> WindowInput(const Photo& photo, const BallWindow& w) {
  const cv::Mat crop = WindowCrop(PhotoRgbFloat(photo), w);
  cv::Mat small;
  cv::resize(crop, small, cv::Size(w.pixels, w.pixels), 0, 0, cv::INTER_AREA);
  std::vector<float> out(static_cast<std::size_t>(3) * w.pixels * w.pixels);
  const std::size_t plane = static_cast<std::size_t>(w.pixels) * w.pixels;
  for (int y = 0; y < w.pixels; ++y) {
    const float* row = small.ptr<float>(y);
    for (int x = 0; x < w.pixels; ++x)
      for (int c = 0; c < 3; ++c)
        out[c * plane + static_cast<std::size_t>(y) * w.pixels + x] = row[3 * x + c];
  }
  return out;
}

std::vector<float> WindowFraction(const Mask& mask, const BallWindow& w) {
  cv::Mat m(mask.height, mask.width, CV_8U, const_cast<std::uint8_t*>(mask.data.data())), f;
  m.convertTo(f, CV_32F);
  cv::Mat padded = cv::Mat::zeros(w.side, w.side, CV_32F);
  const cv::Rect want(w.x0, w.y0, w.side, w.side);
  const cv::Rect inside = want & cv::Rect(0, 0, f.cols, f.rows);
  if (!inside.empty()) f(inside).copyTo(padded(inside - want.tl()));
  cv::Mat small;
  cv::resize(padded, small, cv::Size(w.pixels, w.pixels), 0, 0, cv::INTER_AREA);
  return std::vector<float>(small.begin<float>(), small.end<float>());
}

}  // namespace inkcell::inspection
