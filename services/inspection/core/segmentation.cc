// The helpers the three segmentation algorithms share (segmentation_internal.h), and the two small
// image functions of segmentation.h that are no algorithm: SpecularFreeGrey and Outline.
#include "services/inspection/core/segmentation.h"

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <vector>

#include "opencv2/core.hpp"
#include "opencv2/imgproc.hpp"
#include "services/inspection/core/segmentation_internal.h"

namespace inkcell::inspection::segmentation_internal {

double Median(std::vector<float>& v) {
  if (v.empty()) return 0;
  auto mid = v.begin() + v.size() / 2;
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

cv::Rect WorkBox(const BallRegion& ball, int width, int height, int pad, int multiple) {
  cv::Rect box = cv::Rect(ball.box_x0 - pad, ball.box_y0 - pad, ball.box_width + 2 * pad,
                          ball.box_height + 2 * pad) &
                 cv::Rect(0, 0, width, height);
  auto grow = [&](int& x0, int& len, int limit) {
    const int want = (len + multiple - 1) / multiple * multiple;
    if (want > limit) return;
    x0 = std::clamp(x0 - (want - len) / 2, 0, limit - want);
    len = want;
  };
  if (multiple > 1 && !box.empty()) {
    grow(box.x, box.width, width);
    grow(box.y, box.height, height);
  }
  return box;
}

void MaskedBoxMeans(const cv::Mat& value_a, const cv::Mat& value_b, const cv::Mat& weight,
                    double window, int down, const cv::Mat& fallback, cv::Mat* mean_a,
                    cv::Mat* mean_b, BoxMeansScratch& scratch, double min_support,
                    double fallback_scale) {
  const cv::Size size = value_a.size();
  const bool two = !value_b.empty() && mean_b != nullptr;
  cv::Mat &w = Sized(scratch.weight, size, CV_32F), &va = Sized(scratch.value_a, size, CV_32F);
  cv::Mat& vb = Sized(scratch.value_b, two ? size : cv::Size(1, 1), CV_32F);
  for (int y = 0; y < size.height; ++y) {
    const std::uint8_t* m = weight.ptr<std::uint8_t>(y);
    const float* a = value_a.ptr<float>(y);
    const float* b = two ? value_b.ptr<float>(y) : nullptr;
    float *pw = w.ptr<float>(y), *pa = va.ptr<float>(y);
    float* pb = two ? vb.ptr<float>(y) : nullptr;
    for (int x = 0; x < size.width; ++x) {
      const float on = m[x] != 0 ? 1.0f : 0.0f;  // any non-zero weight counts as 1
      pw[x] = on;
      pa[x] = a[x] * on;
      if (two) pb[x] = b[x] * on;
    }
  }
  cv::Size small = size;
  cv::Mat sa = va, sb = vb, sw = w, fb = fallback;
  if (down > 1) {
    small = cv::Size((size.width + down - 1) / down, (size.height + down - 1) / down);
    sa = Sized(scratch.small_a, small, CV_32F);
    sb = Sized(scratch.small_b, small, CV_32F);
    sw = Sized(scratch.small_weight, small, CV_32F);
    fb = Sized(scratch.small_fallback, small, CV_32F);
    cv::resize(va, sa, small, 0, 0, cv::INTER_AREA);
    if (two) cv::resize(vb, sb, small, 0, 0, cv::INTER_AREA);
    cv::resize(w, sw, small, 0, 0, cv::INTER_AREA);
    cv::resize(fallback, fb, small, 0, 0, cv::INTER_AREA);
  }
  const int k = std::max(3, static_cast<int>(std::lround(window / down)) | 1);
  auto box = [&](cv::Mat& m) {
    cv::boxFilter(m, m, CV_32F, cv::Size(k, k), cv::Point(-1, -1), true, cv::BORDER_REFLECT);
  };
  box(sa);
  if (two) box(sb);
  box(sw);
  const float support = static_cast<float>(min_support);
  const float fs = static_cast<float>(fallback_scale);
  for (int y = 0; y < small.height; ++y) {
    const float *pw = sw.ptr<float>(y), *f = fb.ptr<float>(y);
    float *pa = sa.ptr<float>(y), *pb = two ? sb.ptr<float>(y) : nullptr;
    for (int x = 0; x < small.width; ++x) {
      const float d = std::max(pw[x], 1e-6f);
      const bool fall = pw[x] < support;
      pa[x] = fall ? fs * f[x] : pa[x] / d;
      if (two) pb[x] = fall ? fs * f[x] : pb[x] / d;
    }
  }
  auto emit = [&](const cv::Mat& v, cv::Mat* mean) {
    if (down > 1) {
      cv::resize(v, *mean, size, 0, 0, cv::INTER_LINEAR);
    } else if (mean->empty()) {
      *mean = v.clone();  // not the scratch image
    } else {
      v.copyTo(*mean);
    }
  };
  emit(sa, mean_a);
  if (two) emit(sb, mean_b);
}

cv::Mat Square(int k) { return cv::getStructuringElement(cv::MORPH_RECT, cv::Size(k, k)); }

// Drops 8-connected components of a 0/255 mask smaller than `min_area` pixels. The masks are
// sparse: the components are found on the runs of set pixels of each row (union-find), which is
// much faster than labelling every pixel.
void DropSmallCv(cv::Mat& m, double min_area) {
  if (min_area <= 1) return;
  struct Run {
    int y, x0, x1;  // x1 inclusive
  };
  std::vector<Run> runs;
  std::vector<int> row_start(m.rows + 1);
  for (int y = 0; y < m.rows; ++y) {
    row_start[y] = static_cast<int>(runs.size());
    const std::uint8_t* row = m.ptr<std::uint8_t>(y);
    for (int x = 0; x < m.cols;) {
      if (row[x] == 0) {
        ++x;
        continue;
      }
      const int x0 = x;
      while (x < m.cols && row[x] != 0) ++x;
      runs.push_back({y, x0, x - 1});
    }
  }
  row_start[m.rows] = static_cast<int>(runs.size());
  std::vector<int> parent(runs.size());
  for (std::size_t i = 0; i < parent.size(); ++i) parent[i] = static_cast<int>(i);
  auto find = [&](int i) {
    while (parent[i] != i) {
      parent[i] = parent[parent[i]];
      i = parent[i];
    }
    return i;
  };
  for (int y = 1; y < m.rows; ++y) {
    // Runs of rows y − 1 and y touch (8-connected) when their column ranges, one grown by a
    // pixel, overlap.
    int i = row_start[y - 1], j = row_start[y];
    while (i < row_start[y] && j < row_start[y + 1]) {
      const Run &up = runs[i], &here = runs[j];
      if (up.x1 + 1 < here.x0) {
        ++i;
      } else if (here.x1 + 1 < up.x0) {
        ++j;
      } else {
        const int a = find(i), b = find(j);
        if (a != b) parent[std::max(a, b)] = std::min(a, b);
        if (up.x1 < here.x1) {
          ++i;
        } else {
          ++j;
        }
      }
    }
  }
  std::vector<double> area(runs.size(), 0.0);
  for (std::size_t i = 0; i < runs.size(); ++i) {
    area[find(static_cast<int>(i))] += runs[i].x1 - runs[i].x0 + 1;
  }
  for (std::size_t i = 0; i < runs.size(); ++i) {
    if (area[find(static_cast<int>(i))] >= min_area) continue;
    std::uint8_t* row = m.ptr<std::uint8_t>(runs[i].y);
    std::fill(row + runs[i].x0, row + runs[i].x1 + 1, std::uint8_t{0});
  }
}

std::vector<float> Sample(const cv::Mat& v, const cv::Mat& m, int step) {
  std::vector<float> out;
  for (int y = 0; y < v.rows; y += step) {
    const float* p = v.ptr<float>(y);
    const std::uint8_t* q = m.ptr<std::uint8_t>(y);
    for (int x = (y / step) % step; x < v.cols; x += step) {
      if (q[x]) out.push_back(p[x]);
    }
  }
  return out;
}

}  // namespace inkcell::inspection::segmentation_internal

namespace inkcell::inspection {

GreyImage SpecularFreeGrey(const Photo& p, const PixelBox* box) {
  if (p.channels != 3) return ToGrey(p);
  // luma − min = the luma weights (0.299, 0.587, 0.114) on the channels less their minimum.
  return WeightedGrey(p, box, kSpecularFreeWeights);
}

GreyImage WeightedGrey(const Photo& p, const PixelBox* box, const ChannelWeights& w) {
  if (p.channels != 3) return ToGrey(p);
  GreyImage g{p.width, p.height,
              std::vector<float>(static_cast<std::size_t>(p.width) * p.height, 0.0f)};
  int x0 = 0, y0 = 0, x1 = p.width, y1 = p.height;
  if (box != nullptr) {
    x0 = std::clamp(box->x0, 0, p.width);
    y0 = std::clamp(box->y0, 0, p.height);
    x1 = std::clamp(box->x0 + box->width, x0, p.width);
    y1 = std::clamp(box->y0 + box->height, y0, p.height);
  }
  const float scale = 1.0f / static_cast<float>(p.max_value());
  const float wr = w.red * scale, wg = w.green * scale, wb = w.blue * scale;
  for (int y = y0; y < y1; ++y) {
    float* out = g.data.data() + static_cast<std::size_t>(y) * p.width;
    const std::uint8_t* row = p.data.data() + static_cast<std::size_t>(y) * p.row_bytes();
    if (p.bit_depth == 16) {
      for (int x = x0; x < x1; ++x) {
        std::uint16_t v[3];
        std::memcpy(v, row + 6 * static_cast<std::size_t>(x), sizeof v);
        out[x] = WeightedSample(v[0], v[1], v[2], wr, wg, wb, w.less_min);
      }
    } else {
      for (int x = x0; x < x1; ++x) {
        const std::uint8_t* q = row + 3 * static_cast<std::size_t>(x);
        out[x] = WeightedSample(q[0], q[1], q[2], wr, wg, wb, w.less_min);
      }
    }
  }
  return g;
}

Mask Outline(const Mask& m) {
  Mask o = MakeMask(m.width, m.height);
  for (int y = 0; y < m.height; ++y) {
    for (int x = 0; x < m.width; ++x) {
      if (!m.at(x, y)) continue;
      const bool edge = x == 0 || y == 0 || x == m.width - 1 || y == m.height - 1 ||
                        !m.at(x - 1, y) || !m.at(x + 1, y) || !m.at(x, y - 1) || !m.at(x, y + 1);
      o.Set(x, y, edge);
    }
  }
  return o;
}

}  // namespace inkcell::inspection
