// The only translation unit that includes OpenCV DNN.
#include "services/inspection/core/onnx_segmenter.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <vector>

#include "absl/strings/str_cat.h"
#include "opencv2/core.hpp"
#include "opencv2/dnn.hpp"
#include "opencv2/imgproc.hpp"

namespace inkcell::inspection {

struct OnnxSegmenter::Impl {
  mutable cv::dnn::Net net;
  OnnxOptions options;
  std::string path;

  // The logits for `blob` (1 × 3 × H × W), checked against the contract (1 × 2 × H' × W').
  absl::StatusOr<cv::Mat> Forward(const cv::Mat& blob) const {
    cv::Mat out;
    try {
      net.setInput(blob);
      out = net.forward();
    } catch (const cv::Exception& e) {
      return absl::InvalidArgumentError(absl::StrCat(path, ": inference failed (", e.what(), ")"));
    }
    if (out.dims != 4 || out.size[0] != 1 || out.size[1] != 2 || out.size[2] < 1 ||
        out.size[3] < 1) {
      std::string shape;
      for (int i = 0; i < out.dims; ++i) absl::StrAppend(&shape, i ? " x " : "", out.size[i]);
      return absl::InvalidArgumentError(absl::StrCat(
          path, ": output shape ", shape, " does not follow the contract 1 x 2 x H x W"));
    }
    return out;
  }
};

absl::Status OnnxOptions::Validate() const {
  if (input_width < 0 || input_width > 16384 || input_height < 0 || input_height > 16384 ||
      ((input_width == 0) != (input_height == 0))) {
    return absl::InvalidArgumentError(absl::StrCat("input size ", input_width, " x ", input_height,
                                                   ": both 0 or both in [1, 16384]"));
  }
  return absl::OkStatus();
}

OnnxSegmenter::OnnxSegmenter(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
OnnxSegmenter::OnnxSegmenter(OnnxSegmenter&&) noexcept = default;
OnnxSegmenter& OnnxSegmenter::operator=(OnnxSegmenter&&) noexcept = default;
OnnxSegmenter::~OnnxSegmenter() = default;

absl::StatusOr<OnnxSegmenter> OnnxSegmenter::Load(const std::string& path,
                                                  const OnnxOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  if (!std::ifstream(path).good()) {
    return absl::NotFoundError(absl::StrCat("cannot open model '", path, "'"));
  }
  auto impl = std::make_unique<Impl>();
  impl->options = options;
  impl->path = path;
  try {
    impl->net = cv::dnn::readNetFromONNX(path);
  } catch (const cv::Exception& e) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": not a usable ONNX model (", e.what(), ")"));
  }
  if (impl->net.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": not a usable ONNX model (empty)"));
  }
  impl->net.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
  impl->net.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
  return OnnxSegmenter(std::move(impl));
}

absl::StatusOr<std::pair<GreyImage, GreyImage>> OnnxSegmenter::SegmentWindow(
    const Photo& photo, const BallWindow& w) const {
  if (absl::Status s = photo.Validate(); !s.ok()) return s;
  if (w.side < 1 || w.pixels < 8 || w.pixels > 4096 || w.side > 65536) {
    return absl::InvalidArgumentError(
        absl::StrCat("window side ", w.side, " px at ", w.pixels, " px: out of range"));
  }
  const std::vector<float> input = WindowInput(photo, w);
  const int sizes[] = {1, 3, w.pixels, w.pixels};
  const cv::Mat blob(4, sizes, CV_32F, const_cast<float*>(input.data()));
  absl::StatusOr<cv::Mat> forward = impl_->Forward(blob);
  if (!forward.ok()) return forward.status();
  cv::Mat& out = *forward;
  std::pair<GreyImage, GreyImage> result;
  for (int c = 0; c < 2; ++c) {
    const cv::Mat logits(out.size[2], out.size[3], CV_32F, out.ptr<float>(0, c));
    cv::Mat prob;
    cv::exp(-logits, prob);
    prob = 1.0 / (1.0 + prob);
    GreyImage& g = c == 0 ? result.first : result.second;
    g.width = g.height = w.side;
    g.data.resize(static_cast<std::size_t>(w.side) * w.side);
    cv::Mat back(w.side, w.side, CV_32F, g.data.data());
    cv::resize(prob, back, back.size(), 0, 0, cv::INTER_LINEAR);
  }
  return result;
}

absl::StatusOr<Mask> OnnxSegmenter::Segment(const Photo& photo, int channel) const {
  if (absl::Status s = photo.Validate(); !s.ok()) return s;
  if (channel != kGroove && channel != kInk) {
    return absl::InvalidArgumentError(absl::StrCat("channel ", channel, " is not 0 or 1"));
  }
  const int type = CV_MAKETYPE(photo.bit_depth == 16 ? CV_16U : CV_8U, photo.channels);
  const cv::Mat view(photo.height, photo.width, type, const_cast<std::uint8_t*>(photo.data.data()));
  cv::Mat rgb;
  if (photo.channels == 1) {
    cv::cvtColor(view, rgb, cv::COLOR_GRAY2RGB);
  } else {
    rgb = view;
  }
  cv::Mat f;
  rgb.convertTo(f, CV_32F, 1.0 / photo.max_value());
  const OnnxOptions& o = impl_->options;
  const cv::Size in_size = o.input_width > 0 ? cv::Size(o.input_width, o.input_height) : f.size();
  // blobFromImage: HWC → 1×C×H×W, no channel swap (the photo is already RGB).
  absl::StatusOr<cv::Mat> forward =
      impl_->Forward(cv::dnn::blobFromImage(f, 1.0, in_size, cv::Scalar(), false, false));
  if (!forward.ok()) return forward.status();
  cv::Mat& out = *forward;
  const cv::Mat logits(out.size[2], out.size[3], CV_32F, out.ptr<float>(0, channel));
  cv::Mat full;
  if (logits.size() != f.size()) {
    cv::resize(logits, full, f.size(), 0, 0, cv::INTER_LINEAR);
  } else {
    full = logits;
  }
  Mask m = MakeMask(photo.width, photo.height);
  for (int y = 0; y < photo.height; ++y) {
    const float* row = full.ptr<float>(y);
    for (int x = 0; x < photo.width; ++x)
      m.data[static_cast<std::size_t>(y) * photo.width + x] = row[x] > 0;
  }
  return m;
}

}  // namespace inkcell::inspection
