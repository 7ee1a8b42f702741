// Private to the classical segmentation (segmentation*.cc): the OpenCV helpers its three
// algorithms share (FindBall in segmentation_ball.cc, SegmentGrooves in segmentation_grooves.cc,
// SegmentInk in segmentation_ink.cc). It includes OpenCV, so only those files include it.
#pragma once

#include <vector>

#include "opencv2/core.hpp"
#include "services/inspection/core/cv_view.h"
#include "services/inspection/core/image.h"
#include "services/inspection/core/segmentation.h"

namespace inkcell::inspection::segmentation_internal {

using internal::View;

// `m` as a `size` image of `type`, its content undefined (its pixels are kept when it already is
// one).
inline cv::Mat& Sized(cv::Mat& m, cv::Size size, int type) {
  m.create(size, type);
  return m;
}

// The median of `v` (reorders it); 0 when it is empty.
double Median(std::vector<float>& v);

// The working rectangle: the ball's bounding box, grown by `pad` pixels, inside the image, and
// grown further (where the image allows) to a multiple of `multiple` pixels both ways, so that
// the reduced-resolution steps divide it evenly (OpenCV's fast paths for integer scales).
cv::Rect WorkBox(const BallRegion& ball, int width, int height, int pad, int multiple);

// The work images of MaskedBoxMeans, owned by its caller (reused when the sizes repeat).
struct BoxMeansScratch {
  cv::Mat weight, value_a, value_b;                        // full size, CV_32F
  cv::Mat small_a, small_b, small_weight, small_fallback;  // at the reduced resolution, CV_32F
};

// Means of `value_a` (and `value_b`, which may be empty) over the pixels where `weight` (CV_8U,
// 0/non-zero) is set, in a box `window` pixels wide around every pixel, computed at 1/`down`
// resolution (the results are smooth) and upsampled bilinearly. Where fewer than `min_support`
// of the window's pixels are set the result is `fallback_scale` × `fallback` (a CV_32F image of
// the values' size). The weight's half of the work is done once for both values. Results (CV_32F,
// the values' size) go into *mean_a and *mean_b (may be null); views of a larger image of that
// size and type are written in place.
void MaskedBoxMeans(const cv::Mat& value_a, const cv::Mat& value_b, const cv::Mat& weight,
                    double window, int down, const cv::Mat& fallback, cv::Mat* mean_a,
                    cv::Mat* mean_b, BoxMeansScratch& scratch, double min_support = 0.02,
                    double fallback_scale = 1.0);

// A square structuring element k × k.
cv::Mat Square(int k);

// Drops 8-connected components of a 0/255 mask smaller than `min_area` pixels. The masks are
// sparse: the components are found on the runs of set pixels of each row (union-find), which is
// much faster than labelling every pixel.
void DropSmallCv(cv::Mat& m, double min_area);

// Sub-pixel fractions (SegmentGrooves, SegmentInk): pixels inside a mask's eroded interior are 1,
// pixels of the band around its boundary keep their estimate, the rest are 0. The estimate is
// NOT clamped to [0, 1] (only to [-1, 2] against outliers): a pure panel pixel in the band reads
// 0 ± its texture's error, and clamping that to 0 would add half the error's mean absolute value
// to every such pixel; unclamped the errors cancel in the sums.

// A subsample (every `step`-th pixel of every `step`-th row) of `v` where `m` is set.
std::vector<float> Sample(const cv::Mat& v, const cv::Mat& m, int step);

}  // namespace inkcell::inspection::segmentation_internal
