// Binary dilation and erosion of a mask by a disc: exactly the pixels cv::dilate / cv::erode
// give with cv::getStructuringElement(cv::MORPH_ELLIPSE, {2r + 1, 2r + 1}) and the default
// border (outside the image counts as unset for a dilation, set for an erosion), computed on
// each row's runs of set pixels. OpenCV's morphology costs (2r + 1)² per pixel; this costs the
// number of runs times 2r + 1 per row: for a ball's outline (a few runs a row) on a 2592 × 1944
// image, r = 48 takes ~2 ms instead of ~360 ms.
//
//   Mask grown = DilateDisc(ball, 24);   // every pixel within the disc of radius 24 px
//   Mask inner = ErodeDisc(ball, 24);
#pragma once

#include "services/inspection/core/image.h"

namespace inkcell::inspection {

/// The mask grown by a disc of radius `r` pixels (r ≥ 0; 0 returns a copy).
Mask DilateDisc(const Mask& m, int r);

/// The mask shrunk by a disc of radius `r` pixels (r ≥ 0; 0 returns a copy).
Mask ErodeDisc(const Mask& m, int r);

}  // namespace inkcell::inspection
