// SegmentInk: the ink of the registered after image, with its sub-pixel fraction and the
// covered part of the grooves (segmentation.h).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <optional>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "opencv2/core.hpp"
#include "opencv2/imgproc.hpp"
#include "services/inspection/core/refusal.h"
#include "services/inspection/core/segmentation.h"
#include "services/inspection/core/segmentation_internal.h"

namespace inkcell::inspection {
namespace {

using segmentation_internal::BoxMeansScratch;
using segmentation_internal::DropSmallCv;
using segmentation_internal::MaskedBoxMeans;
using segmentation_internal::Median;
using segmentation_internal::Sample;
using segmentation_internal::Sized;
using segmentation_internal::Square;
using segmentation_internal::View;
using segmentation_internal::WorkBox;

// The work images of one SegmentInk call, each the size of the grooves' box (CV_8U masks are
// 0/255). All are alive together, so each has its own buffer.
struct InkScratch {
  BoxMeansScratch means;              // the local means' own images (both calls, one at a time)
  cv::Mat compared, panel_compared;   // CV_8U: ball ∩ valid, and its panel pixels
  cv::Mat matched, ratio;             // CV_32F: the after image matched to before, its ratio
  cv::Mat sure, unchanged;            // CV_8U: surely inked; unchanged panel (the local gain's)
  cv::Mat mean_matched, mean_before;  // CV_32F: local means of the two for the local gain
  cv::Mat sure_inner;                 // CV_8U: the sure ink's interior
  cv::Mat ink_level, ink_fallback;    // CV_32F: the local ink level, and its median where unknown
  cv::Mat sums;                       // CV_32FC3: change, groove capacity, groove fraction
  cv::Mat mask, inner, outer;         // CV_8U: the ink mask, its interior and its band
  cv::Mat edge_full, edge_centre;     // CV_8U: whole groove pixels, and the grooves' centres
  cv::Mat edge_inked, edge_bare;      // CV_8U: near inked / bare groove centre pixels
  cv::Mat edge_groove;                // CV_8U: groove pixels and the pixels next to them
  cv::Mat edge_compared;              // CV_8U: the compared pixels the edge check looks at
};

// The grooves' edges against their centres, where the ink is: the change summed over the
// groove-edge pixels and the panel pixels next to them (where the warp spreads it) against
// their groove capacity, as a share of the same at the inked groove centres. Ink narrower than
// the groove leaves a bare strip of a fraction of a pixel along each edge, which the 3 × 3
// covered part below cannot see (covered_tolerance): 5.6 mm ink in a 6 mm groove (0.24 px
// strips at 7.3 px) reads 0.90, ink filling the groove 0.97-1.01 (0.93 after JPEG + blur).
// `g` is the groove fraction, `cmp` the compared pixels, `sums` (change, groove capacity, groove
// fraction) before its 3 × 3 smoothing, `gw` the groove width, px. nullopt: too little edge or
// inked centre to judge (a few groove widths of each).
std::optional<double> InkEdgeDarkening(const cv::Mat& g, const cv::Mat& cmp, const cv::Mat& sums,
                                       double gw, InkScratch& work) {
  const cv::Size size = g.size();
  cv::Mat &full = Sized(work.edge_full, size, CV_8U),
          &centre = Sized(work.edge_centre, size, CV_8U),
          &inked = Sized(work.edge_inked, size, CV_8U), &bare = Sized(work.edge_bare, size, CV_8U),
          &any_groove = Sized(work.edge_groove, size, CV_8U);
  for (int y = 0; y < size.height; ++y) {
    const float* pf = g.ptr<float>(y);
    const std::uint8_t* c = cmp.ptr<std::uint8_t>(y);
    std::uint8_t *fu = full.ptr<std::uint8_t>(y), *ag = any_groove.ptr<std::uint8_t>(y);
    for (int x = 0; x < size.width; ++x) {
      fu[x] = pf[x] >= 0.999f && c[x] != 0 ? 255 : 0;
      ag[x] = pf[x] > 0 ? 255 : 0;
    }
  }
  cv::erode(full, centre, Square(3));
  for (int y = 0; y < size.height; ++y) {
    const float* q = sums.ptr<float>(y);
    const std::uint8_t* ce = centre.ptr<std::uint8_t>(y);
    std::uint8_t *ik = inked.ptr<std::uint8_t>(y), *ba = bare.ptr<std::uint8_t>(y);
    for (int x = 0; x < size.width; ++x) {
      const bool is_inked = q[3 * x] > 0.5f * std::max(q[3 * x + 1], 1e-4f);
      ik[x] = ce[x] != 0 && is_inked ? 255 : 0;
      ba[x] = ce[x] != 0 && !is_inked ? 255 : 0;
    }
  }
  // Edge pixels near inked centre pixels and away from bare ones (the end of an inked stretch
  // is no bare strip).
  const cv::Mat near_kernel = Square((static_cast<int>(gw) | 1) + 2);
  cv::dilate(inked, inked, near_kernel);  // in place: the centre's ink state is read below
  cv::dilate(bare, bare, near_kernel);
  cv::dilate(any_groove, any_groove, Square(3));
  double centre_change = 0, centre_capacity = 0, edge_change = 0, edge_capacity = 0;
  for (int y = 0; y < size.height; ++y) {
    const float *q = sums.ptr<float>(y), *pf = g.ptr<float>(y);
    const std::uint8_t *c = cmp.ptr<std::uint8_t>(y), *ce = centre.ptr<std::uint8_t>(y),
                       *ik = inked.ptr<std::uint8_t>(y), *ba = bare.ptr<std::uint8_t>(y),
                       *ag = any_groove.ptr<std::uint8_t>(y);
    for (int x = 0; x < size.width; ++x) {
      if (c[x] == 0 || ik[x] == 0 || ba[x] != 0) continue;
      if (ce[x] != 0) {
        centre_change += q[3 * x];
        centre_capacity += q[3 * x + 1];
      } else if (pf[x] > 0) {
        edge_change += q[3 * x];
        edge_capacity += q[3 * x + 1];
      } else if (ag[x] != 0) {
        edge_change += q[3 * x];  // the panel next to the edge: the warp's spread
      }
    }
  }
  // Only with enough edge to judge (a few groove widths of it on each side).
  const double min_capacity = 0.02 * 8 * gw;
  if (edge_capacity > min_capacity && centre_capacity > min_capacity && centre_change > 0) {
    return (edge_change / edge_capacity) / (centre_change / centre_capacity);
  }
  return std::nullopt;
}

}  // namespace

absl::Status InkOptions::Validate() const {
  if (!(sure_ink_ratio > 0 && sure_ink_ratio < 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("sure_ink_ratio ", sure_ink_ratio, " not in (0, 1)"));
  }
  if (!(min_ink_fraction >= 0 && min_ink_fraction < 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("min_ink_fraction ", min_ink_fraction, " not in [0, 1)"));
  }
  if (!(min_component_factor >= 0 && min_component_factor < 1000)) {
    return absl::InvalidArgumentError(
        absl::StrCat("min_component_factor ", min_component_factor, " not in [0, 1000)"));
  }
  if (!(covered_tolerance >= 0 && covered_tolerance < 0.9)) {
    return absl::InvalidArgumentError(
        absl::StrCat("covered_tolerance ", covered_tolerance, " not in [0, 0.9)"));
  }
  if (!(min_groove_colour >= 0 && min_groove_colour < 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("min_groove_colour ", min_groove_colour, " not in [0, 1)"));
  }
  if (!(ink_window_factor >= 0.5 && ink_window_factor <= 10)) {
    return absl::InvalidArgumentError(
        absl::StrCat("ink_window_factor ", ink_window_factor, " not in [0.5, 10]"));
  }
  if (!(min_edge_darkening >= 0 && min_edge_darkening < 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("min_edge_darkening ", min_edge_darkening, " not in [0, 1)"));
  }
  if (edge_band_px < 1 || edge_band_px > 8) {
    return absl::InvalidArgumentError(
        absl::StrCat("edge_band_px ", edge_band_px, " not in [1, 8]"));
  }
  return absl::OkStatus();
}

absl::StatusOr<InkSegmentation> SegmentInk(const GreyImage& before, const GreyImage& after,
                                           const Mask& valid, const BallRegion& ball,
                                           const GrooveSegmentation& grooves, const InkOptions& o) {
  if (absl::Status s = o.Validate(); !s.ok()) return s;
  const int w = before.width, h = before.height;
  if (after.width != w || after.height != h || valid.width != w || valid.height != h ||
      ball.roi.width != w || ball.roi.height != h || grooves.mask.width != w ||
      grooves.mask.height != h) {
    return absl::InvalidArgumentError(
        "before, after, valid, ball and groove images differ in size");
  }
  const double gw = std::max(grooves.width_px, 1.5);
  // The grooves' box (it holds the ball's bounding box).
  const PixelBox& gb = grooves.box;
  const cv::Rect box(gb.x0, gb.y0, gb.width, gb.height);
  const std::size_t nb = static_cast<std::size_t>(box.width) * box.height;
  if (box.empty() || (box & cv::Rect(0, 0, w, h)) != box ||
      (box & WorkBox(ball, w, h, 0, 1)) != WorkBox(ball, w, h, 0, 1) ||
      grooves.fraction.data.size() != nb || grooves.panel.data.size() != nb ||
      grooves.floor.data.size() != nb) {
    return absl::InvalidArgumentError("the groove segmentation is not of this ball's box");
  }
  const cv::Size size = box.size();
  const cv::Mat B = View(before)(box), A = View(after)(box);
  const cv::Mat P = View(grooves.panel), G = View(grooves.floor);
  const cv::Mat g = View(grooves.fraction);
  const cv::Mat roi_v = cv::Mat(h, w, CV_8U, const_cast<std::uint8_t*>(ball.roi.data.data()))(box);
  const cv::Mat valid_v = cv::Mat(h, w, CV_8U, const_cast<std::uint8_t*>(valid.data.data()))(box);
  InkSegmentation out;
  out.mask = MakeMask(w, h);
  out.box = gb;
  out.fraction = GreyImage{box.width, box.height, std::vector<float>(nb, 0.0f)};
  out.covered = out.fraction;
  InkScratch work;
  // The compared pixels (ball ∩ valid) and among them the panel pixels (0/255).
  cv::Mat &cmp = Sized(work.compared, size, CV_8U),
          &panel_cmp = Sized(work.panel_compared, size, CV_8U);
  int cmp_n = 0;
  for (int y = 0; y < size.height; ++y) {
    const std::uint8_t *r = roi_v.ptr<std::uint8_t>(y), *v = valid_v.ptr<std::uint8_t>(y);
    const float *pg = g.ptr<float>(y), *pb = B.ptr<float>(y);
    std::uint8_t *c = cmp.ptr<std::uint8_t>(y), *pc = panel_cmp.ptr<std::uint8_t>(y);
    for (int x = 0; x < size.width; ++x) {
      const bool in = r[x] != 0 && v[x] != 0;
      cmp_n += in;
      c[x] = in ? 255 : 0;
      pc[x] = in && pg[x] == 0 && pb[x] > 0.02f ? 255 : 0;
    }
  }
  // Robust global brightness match on panel pixels: gain from the median ratio, then least
  // squares on the pixels that agree with it (the unchanged ones).
  std::vector<float> xs = Sample(B, panel_cmp, 3), ys = Sample(A, panel_cmp, 3);
  if (xs.size() < 64) {
    return absl::FailedPreconditionError(
        "too few registered pixels on the ball to compare before and after");
  }
  std::vector<float> q(xs.size());
  for (std::size_t i = 0; i < xs.size(); ++i) q[i] = ys[i] / xs[i];
  double gain = Median(q), offset = 0;
  for (std::size_t i = 0; i < xs.size(); ++i) q[i] = std::abs(ys[i] - gain * xs[i]);
  std::vector<float> qq = q;
  const double mad = 1.4826 * Median(qq) + 1e-4;
  double sx = 0, sy = 0, sxx = 0, sxy = 0, cnt = 0;
  for (std::size_t i = 0; i < xs.size(); ++i) {
    if (q[i] > 3 * mad) continue;
    sx += xs[i];
    sy += ys[i];
    sxx += xs[i] * xs[i];
    sxy += xs[i] * ys[i];
    cnt += 1;
  }
  const double det = cnt * sxx - sx * sx;
  if (cnt > 32 && det > 1e-9) {
    const double a = (cnt * sxy - sx * sy) / det;
    if (a > 0.2 && a < 5) {
      gain = a;
      offset = (sy - a * sx) / cnt;
    }
  }
  out.stats.gain = gain;
  out.stats.offset = offset;
  // The matched after image An = (A − offset) / gain, its ratio to the before image and the
  // surely inked pixels.
  cv::Mat &An = Sized(work.matched, size, CV_32F), &ratio = Sized(work.ratio, size, CV_32F),
          &sure = Sized(work.sure, size, CV_8U);
  int sure_n = 0;
  {
    const double alpha = 1.0 / gain, beta = -offset / gain;
    const float sure_ratio = static_cast<float>(o.sure_ink_ratio);
    for (int y = 0; y < size.height; ++y) {
      const float *pa = A.ptr<float>(y), *pb = B.ptr<float>(y);
      const std::uint8_t* c = cmp.ptr<std::uint8_t>(y);
      float *an = An.ptr<float>(y), *rt = ratio.ptr<float>(y);
      std::uint8_t* su = sure.ptr<std::uint8_t>(y);
      for (int x = 0; x < size.width; ++x) {
        an[x] = static_cast<float>(pa[x] * alpha + beta);
        rt[x] = an[x] / std::max(pb[x], 1e-3f);
        const bool s = rt[x] < sure_ratio && c[x] != 0;
        sure_n += s;
        su[x] = s ? 255 : 0;
      }
    }
  }
  if (sure_n < std::max<double>(16, o.min_ink_fraction * cmp_n)) return out;
  // A smooth local gain on unchanged panel pixels (clipping, shading that changed a little with
  // the camera's motion).
  cv::Mat& unchanged = Sized(work.unchanged, size, CV_8U);
  cv::dilate(sure, unchanged, Square(std::max(3, static_cast<int>(gw) | 1)));  // near ink
  for (int y = 0; y < size.height; ++y) {
    const std::uint8_t* pc = panel_cmp.ptr<std::uint8_t>(y);
    const float* rt = ratio.ptr<float>(y);
    std::uint8_t* u = unchanged.ptr<std::uint8_t>(y);
    for (int x = 0; x < size.width; ++x) {
      u[x] = pc[x] != 0 && rt[x] > 0.8f && rt[x] < 1.25f && u[x] == 0 ? 255 : 0;
    }
  }
  const int down = std::max(1, static_cast<int>(std::lround(gw / 5)));
  cv::Mat &mean_a = Sized(work.mean_matched, size, CV_32F),
          &mean_b = Sized(work.mean_before, size, CV_32F);
  MaskedBoxMeans(An, B, unchanged, 4 * gw, down, An, &mean_a, &mean_b, work.means);
  {
    float lo = 1, hi = 1;
    bool any = false;
    for (int y = 0; y < size.height; ++y) {
      const float *ma = mean_a.ptr<float>(y), *mb = mean_b.ptr<float>(y);
      const std::uint8_t* c = cmp.ptr<std::uint8_t>(y);
      float* an = An.ptr<float>(y);
      for (int x = 0; x < size.width; ++x) {
        float local = ma[x] / std::max(mb[x], 1e-3f);
        if (local < 0.5f || local > 2.0f) local = 1.0f;
        if (c[x] != 0) {
          lo = any ? std::min(lo, local) : local;
          hi = any ? std::max(hi, local) : local;
          any = true;
        }
        an[x] /= local;
      }
    }
    out.stats.local_gain_min = lo;
    out.stats.local_gain_max = hi;
  }
  // The ink's level, locally (a highlight on the ink), from the surely inked interior pixels.
  cv::Mat& sure_inner = Sized(work.sure_inner, size, CV_8U);
  cv::erode(sure, sure_inner, Square(3));
  std::vector<float> sv = Sample(An, sure_inner, 2);
  if (sv.size() < 16) sv = Sample(An, sure, 1);
  const double ink_level = Median(sv);
  out.stats.ink_level = ink_level;
  cv::Mat& I = Sized(work.ink_level, size, CV_32F);
  cv::Mat& ink_fallback = Sized(work.ink_fallback, size, CV_32F);
  ink_fallback.setTo(ink_level);
  MaskedBoxMeans(An, cv::Mat(), sure_inner, o.ink_window_factor * gw, down, ink_fallback, &I,
                 nullptr, work.means);
  // The inked fraction b: ink covers the groove part of a pixel (fraction g) first, then the
  // panel part: Δ = min(b, g)·(G − I) + max(b − g, 0)·(P − I).
  //    The interpolating warp spread the after image's edges over about two pixels while the
  //    before image's stayed sharp, so the change and the groove's share are compared summed
  //    over 3 × 3 pixels (a sum the spreading keeps).
  // Per pixel: the change Δ, the groove part's capacity g·(G − I) and the groove fraction g,
  // one 3-channel image so the 3 × 3 sums take one pass.
  cv::Mat& sums = Sized(work.sums, size, CV_32FC3);
  for (int y = 0; y < size.height; ++y) {
    const float *pb = B.ptr<float>(y), *an = An.ptr<float>(y), *pg = G.ptr<float>(y),
                *pi = I.ptr<float>(y), *pf = g.ptr<float>(y);
    float* q = sums.ptr<float>(y);
    for (int x = 0; x < size.width; ++x, q += 3) {
      q[0] = pb[x] - an[x];
      // The physical groove fraction (the band's estimates can leave [0, 1], see the sub-pixel
      // fractions above).
      q[2] = std::min(std::max(pf[x], 0.0f), 1.0f);
      q[1] = q[2] * std::max(pg[x] - pi[x], 0.02f);
    }
  }
  // Ink narrower than the groove: refused, not judged nearly full (InkEdgeDarkening).
  if (o.min_edge_darkening > 0) {
    cv::Mat edge_cmp = cmp;
    if (grooves.edge_judged.width == w && grooves.edge_judged.height == h) {
      const cv::Mat judged =
          cv::Mat(h, w, CV_8U, const_cast<std::uint8_t*>(grooves.edge_judged.data.data()))(box);
      cv::bitwise_and(cmp, judged, work.edge_compared);
      edge_cmp = work.edge_compared;
    }
    if (const std::optional<double> edge_ratio = InkEdgeDarkening(g, edge_cmp, sums, gw, work);
        edge_ratio.has_value()) {
      out.stats.edge_darkening = *edge_ratio;
      if (*edge_ratio < o.min_edge_darkening) {
        return Refuse(
            Refusal::kInkEdgeUnresolved,
            absl::StrFormat(
                "the ink darkens the grooves' edge pixels %.3f as much as their centres (at "
                "least %.3f for ink that fills the groove): the ink leaves a bare strip along "
                "the groove edges narrower than a pixel (ink narrower than the groove), which "
                "the coverage cannot measure",
                *edge_ratio, o.min_edge_darkening));
      }
    }
  }
  cv::boxFilter(sums, sums, CV_32F, cv::Size(3, 3));
  // b, the mask b > 1/2 and the covered part g · c, c = the share of the groove part the ink
  // darkened, with the tolerance (see InkOptions::covered_tolerance); b and the covered part go
  // into channels 0 and 1 (not needed after).
  cv::Mat& m = Sized(work.mask, size, CV_8U);
  {
    const float keep = static_cast<float>(1.0 - o.covered_tolerance);
    for (int y = 0; y < size.height; ++y) {
      const float *pp = P.ptr<float>(y), *pg = G.ptr<float>(y), *pi = I.ptr<float>(y),
                  *pf = g.ptr<float>(y);
      const std::uint8_t* c = cmp.ptr<std::uint8_t>(y);
      float* q = sums.ptr<float>(y);
      std::uint8_t* pm = m.ptr<std::uint8_t>(y);
      for (int x = 0; x < size.width; ++x, q += 3) {
        const float d = q[0], cp = q[1], gs = q[2];
        const float GI = std::max(pg[x] - pi[x], 0.02f), PI = std::max(pp[x] - pi[x], 0.02f);
        const float b = d > cp ? (d - cp) / PI + gs : d / GI;
        const float cov = std::min(std::max(d / std::max(cp * keep, 1e-4f), 0.0f), 1.0f);
        pm[x] = b > 0.5f && c[x] != 0 ? 255 : 0;
        q[0] = b;
        q[1] = pf[x] * cov;  // g may be slightly < 0 or > 1 on the band
      }
    }
  }
  DropSmallCv(m, o.min_component_factor * gw * gw);
  cv::Mat &inner = Sized(work.inner, size, CV_8U), &outer = Sized(work.outer, size, CV_8U);
  cv::erode(m, inner, Square(3));
  cv::dilate(m, outer, Square(2 * o.edge_band_px + 1));
  // Fractions (see the sub-pixel fractions above) and the covered part where the pixel carries
  // ink.
  // into the full-size results.
  for (int y = 0; y < size.height; ++y) {
    const std::uint8_t *pi = inner.ptr<std::uint8_t>(y), *po = outer.ptr<std::uint8_t>(y),
                       *c = cmp.ptr<std::uint8_t>(y), *pm = m.ptr<std::uint8_t>(y);
    const float* q = sums.ptr<float>(y);
    const std::size_t row = static_cast<std::size_t>(y + box.y) * w + box.x;
    float* fr = out.fraction.data.data() + static_cast<std::size_t>(y) * size.width;
    float* cv_out = out.covered.data.data() + static_cast<std::size_t>(y) * size.width;
    std::uint8_t* mk = out.mask.data.data() + row;
    for (int x = 0; x < size.width; ++x) {
      float f = 0;
      if (c[x] != 0) {
        if (pi[x] != 0) {
          f = 1;
        } else if (po[x] != 0) {
          f = std::min(std::max(q[3 * x], -1.0f), 2.0f);
        }
      }
      fr[x] = f;
      cv_out[x] = f <= 0 ? 0.0f : q[3 * x + 1];
      mk[x] = pm[x] != 0 ? 1 : 0;
    }
  }
  return out;
}

}  // namespace inkcell::inspection
