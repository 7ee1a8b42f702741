// DilateDisc / ErodeDisc against OpenCV's morphology with its elliptic structuring element, the
// implementation they replace: the same pixels on masks with holes, thin parts and set pixels on
// the image border, for radii from 1 to the registration's largest.
#include "services/inspection/core/disc_morphology.h"

#include <random>

#include "gtest/gtest.h"
#include "opencv2/core.hpp"
#include "opencv2/imgproc.hpp"
#include "services/inspection/core/cv_view.h"

namespace inkcell::inspection {
namespace {

Mask Blobs(int w, int h, unsigned seed) {
  std::mt19937 rng(seed);
  cv::Mat m(h, w, CV_8U, cv::Scalar(0));
  std::uniform_int_distribution<int> x(-20, w + 20), y(-20, h + 20), rad(1, 60);
  for (int i = 0; i < 12; ++i) cv::circle(m, {x(rng), y(rng)}, rad(rng), 1, -1);
  for (int i = 0; i < 6; ++i) cv::circle(m, {x(rng), y(rng)}, rad(rng) / 2, 0, -1);   // holes
  for (int i = 0; i < 4; ++i) cv::line(m, {x(rng), y(rng)}, {x(rng), y(rng)}, 1, 1);  // thin
  std::uniform_int_distribution<int> px(0, w * h - 1);
  for (int i = 0; i < 40; ++i) m.data[px(rng)] = 1;  // single pixels
  Mask out = MakeMask(w, h);
  std::copy(m.data, m.data + out.data.size(), out.data.begin());
  return out;
}

using internal::View;

TEST(DiscMorphologyTest, SameAsOpenCvsEllipseMorphology) {
  for (unsigned seed = 1; seed <= 4; ++seed) {
    Mask m = Blobs(301, 203, seed);
    for (int r : {1, 2, 3, 7, 12, 24, 48}) {
      const cv::Mat se = cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * r + 1, 2 * r + 1});
      cv::Mat dil, ero;
      cv::dilate(View(m), dil, se);
      cv::erode(View(m), ero, se);
      Mask d = DilateDisc(m, r), e = ErodeDisc(m, r);
      EXPECT_EQ(cv::countNonZero(View(d) != dil), 0) << "dilate seed " << seed << " r " << r;
      EXPECT_EQ(cv::countNonZero(View(e) != ero), 0) << "erode seed " << seed << " r " << r;
      EXPECT_GT(CountSet(d), CountSet(m));
      EXPECT_LT(CountSet(e), CountSet(m));
    }
  }
}

TEST(DiscMorphologyTest, EdgeCases) {
  Mask empty = MakeMask(40, 30);
  EXPECT_EQ(CountSet(DilateDisc(empty, 5)), 0u);
  EXPECT_EQ(CountSet(ErodeDisc(empty, 5)), 0u);
  Mask full = MakeMask(40, 30);
  std::fill(full.data.begin(), full.data.end(), 255);         // any non-zero value is set
  EXPECT_EQ(CountSet(ErodeDisc(full, 5)), full.data.size());  // the border does not erode
  EXPECT_EQ(DilateDisc(full, 0).data[0], 1);
  Mask dot = MakeMask(40, 30);
  dot.Set(20, 15, true);
  // A radius-2 disc: rows of half width round(2·sqrt(1 - dy²/4)) = 0, 2, 2, 2, 0.
  EXPECT_EQ(CountSet(DilateDisc(dot, 2)), 1u + 5 + 5 + 5 + 1);
}

}  // namespace
}  // namespace inkcell::inspection
