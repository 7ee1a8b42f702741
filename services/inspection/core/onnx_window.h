// The window around the ball the shipped segmenter sees (onnx_segmenter.h), and the network's
// input and training target through it: the contract between the inspection's network path and
// the renderer's training data (inkcell render --dataset), without OpenCV DNN.
//
//   BallWindow w = WindowAroundBall(cx, cy, r, 256);
//   std::vector<float> x = WindowInput(before_photo, w);       // 3 × 256 × 256, RGB in [0, 1]
//   std::vector<float> y = WindowFraction(true_groove_mask, w);  // 256 × 256 area fractions
#pragma once

#include <vector>

#include "services/inspection/core/image.h"

namespace inkcell::inspection {

/// A square window of the image around the ball: image pixels [x0, x0 + side) × [y0, y0 + side)
/// (it may reach past the image: the edge pixels are repeated there), seen by the network as
/// pixels × pixels (area resampling; image pixel (x, y) is at ((x − x0 + ½) · pixels / side − ½,
/// ...) in the window).
struct BallWindow {
  int x0 = 0, y0 = 0, side = 0;
  int pixels = 0;
};

/// The window of the disc (cx, cy, r) grown by `margin` (image px; the side is 2 · margin · r
/// rounded up), `pixels` wide for the network.
BallWindow WindowAroundBall(double cx, double cy, double r, int pixels, double margin = 1.06);

/// The network's input for a window: 3 × pixels × pixels floats (planar RGB in [0, 1]; a grey
/// photo is replicated), as SegmentWindow feeds it. Training data is made with the same
/// function (inkcell render --dataset).
std::vector<float> WindowInput(const Photo& photo, const BallWindow& window);

/// A mask seen through a window: its area fraction per window pixel in [0, 1] (pixels × pixels),
/// the training target of a true mask. Outside the image it is 0.
std::vector<float> WindowFraction(const Mask& mask, const BallWindow& window);

}  // namespace inkcell::inspection
