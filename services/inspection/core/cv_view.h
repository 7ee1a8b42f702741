// Private to the inspection core's .cc files that use OpenCV: our images as cv::Mat headers over
// their pixels (no copy; the Mat is valid while the image is and does not own its pixels).
//
//   cv::Mat m = internal::View(grey);  // CV_32F, grey.height × grey.width
#pragma once

#include "opencv2/core.hpp"
#include "services/inspection/core/image.h"

namespace inkcell::inspection::internal {

inline cv::Mat View(const GreyImage& g) {
  return cv::Mat(g.height, g.width, CV_32F, const_cast<float*>(g.data.data()));
}
inline cv::Mat View(Mask& m) { return cv::Mat(m.height, m.width, CV_8U, m.data.data()); }

}  // namespace inkcell::inspection::internal
