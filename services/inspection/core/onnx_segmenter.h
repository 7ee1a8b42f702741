// An optional learned segmenter: an ONNX model run through OpenCV DNN (no ONNX Runtime).
//
// Model contract (what a model file must do to be usable here):
// - one input, float32, shape 1 × 3 × H × W: the image as RGB in [0, 1] (grey images are
//   replicated into the three channels). H × W is the image's own size unless the options give a
//   fixed input size, in which case the image is resized to it (bilinear) and the output resized
//   back to the image (bilinear, before thresholding);
// - one output, float32, shape 1 × 2 × H' × W' (H' × W' any size; it is resized to the image):
//   per-pixel logits, channel 0 "groove", channel 1 "ink". A pixel is in a class when its logit
//   is > 0 (sigmoid > 0.5).
// The groove mask comes from channel 0 of the before image, the ink mask from channel 1 of the
// after image registered onto the before image (as the paper's YOLOv8-seg model is used on both).
//
// The shipped segmenter (models/inspection/, trained by tools/train/train_segmenter.py) is run on
// a window around the ball (BallWindow: the ball's disc with a margin, resampled to a square of
// `pixels`, 256 for it) and gives fractions (sigmoid of the logits, resampled back), which the
// metrics count as area: SegmentWindow.
//
//   absl::StatusOr<OnnxSegmenter> seg = OnnxSegmenter::Load("model.onnx", {});
//   absl::StatusOr<Mask> grooves = seg->Segment(before_photo, OnnxSegmenter::kGroove);
//   BallWindow w = WindowAroundBall(cx, cy, r, 256);
//   absl::StatusOr<GreyImage> groove_fraction = seg->SegmentWindow(before_photo, w,
//                                                                  OnnxSegmenter::kGroove);
#pragma once

#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "services/inspection/core/image.h"
#include "services/inspection/core/onnx_window.h"

namespace inkcell::inspection {

struct OnnxOptions {
  int input_width = 0;   ///< 0: the image's width (a fully convolutional model)
  int input_height = 0;  ///< 0: the image's height
  absl::Status Validate() const;
};

class OnnxSegmenter {
 public:
  static constexpr int kGroove = 0;  ///< output channel of the groove class
  static constexpr int kInk = 1;     ///< output channel of the ink class

  /// NOT_FOUND for a missing file; INVALID_ARGUMENT naming the file when OpenCV DNN cannot read
  /// it as an ONNX model.
  static absl::StatusOr<OnnxSegmenter> Load(const std::string& path, const OnnxOptions& options);

  /// The mask of class `channel` for a valid photo. INVALID_ARGUMENT when the model's output
  /// does not follow the contract (shape, channel count) or inference fails.
  absl::StatusOr<Mask> Segment(const Photo& photo, int channel) const;

  /// Both classes' fractions (sigmoid of the logits) in a window of a valid photo, resampled
  /// back to the window's image pixels: {groove, ink}, each side × side (pixel (i, j) is image
  /// pixel (x0 + i, y0 + j)). INVALID_ARGUMENT as Segment, or for an empty window.
  absl::StatusOr<std::pair<GreyImage, GreyImage>> SegmentWindow(const Photo& photo,
                                                                const BallWindow& window) const;

  OnnxSegmenter(OnnxSegmenter&&) noexcept;
  OnnxSegmenter& operator=(OnnxSegmenter&&) noexcept;
  ~OnnxSegmenter();

 private:
  struct Impl;
  explicit OnnxSegmenter(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace inkcell::inspection
