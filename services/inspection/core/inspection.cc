#include "services/inspection/core/inspection.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <numbers>
#include <optional>
#include <tuple>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/json_util.h"
#include "common/status_macros.h"
#include "common/stopwatch.h"
#include "nlohmann/json.hpp"
#include "opencv2/imgproc.hpp"
#include "services/inspection/core/groove_edge.h"
#include "services/inspection/core/ink_channel.h"
#include "services/inspection/core/refusal.h"

namespace inkcell::inspection {
namespace {

nlohmann::json RegionJson(const RegionMetrics& r) {
  return {{"coverage", r.coverage},
          {"overflow_of_ink", r.overflow_of_ink},
          {"overflow_of_groove", r.overflow_of_groove},
          {"groove_px", r.groove_px},
          {"ink_px", r.ink_px},
          {"covered_px", r.covered_px},
          {"missed_px", r.missed_px},
          {"overflow_px", r.overflow_px}};
}

// m &= with inside `box` (where m may be set; it must be clear outside).
void AndInto(Mask& m, const Mask& with, const PixelBox& box) {
  for (int y = box.y0; y < box.y0 + box.height; ++y) {
    const std::size_t row = static_cast<std::size_t>(y) * m.width;
    for (int x = box.x0; x < box.x0 + box.width; ++x) {
      m.data[row + x] = m.data[row + x] && with.data[row + x];
    }
  }
}

// The part of `m` inside `box`, as a box-sized mask.
Mask Crop(const Mask& m, const PixelBox& box) {
  Mask c = MakeMask(box.width, box.height);
  for (int y = 0; y < box.height; ++y) {
    const std::uint8_t* row =
        m.data.data() + static_cast<std::size_t>(y + box.y0) * m.width + box.x0;
    std::copy(row, row + box.width, c.data.begin() + static_cast<std::size_t>(y) * box.width);
  }
  return c;
}

// Median over (a subsample of) the mask's pixels inside `box` of the specular-free luma's share
// of the luma: how coloured the grooves are (SpecularFreeGrey: ≈ 2/3 for the rendered brown
// grooves, ≈ 0 for neutral ones); 0 when the mask is empty.
double ColourShare(const GreyImage& specular_free, const GreyImage& grey, const Mask& m,
                   const PixelBox& box) {
  std::vector<float> share;
  for (int y = box.y0; y < box.y0 + box.height; y += 2) {
    const std::size_t row = static_cast<std::size_t>(y) * m.width;
    for (int x = box.x0 + (y / 2) % 2; x < box.x0 + box.width; x += 2) {
      if (m.data[row + x] && grey.data[row + x] > 1e-3f) {
        share.push_back(specular_free.data[row + x] / grey.data[row + x]);
      }
    }
  }
  if (share.empty()) return 0;
  auto mid = share.begin() + share.size() / 2;
  std::nth_element(share.begin(), mid, share.end());
  return *mid;
}

// The bounding box of where H sends the corners of `box` (a homography sends the box to the
// quadrilateral of its corners' images), grown by `pad` pixels; the whole plane (clipped by the
// user) when a corner goes to infinity.
PixelBox MappedBox(const Eigen::Matrix3d& H, const PixelBox& box, int pad) {
  double x0 = 1e9, y0 = 1e9, x1 = -1e9, y1 = -1e9;
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector3d p(box.x0 + (i & 1 ? box.width : 0), box.y0 + (i & 2 ? box.height : 0), 1);
    const Eigen::Vector3d q = H * p;
    if (!(q.z() > 1e-9)) return PixelBox{-(1 << 29), -(1 << 29), 1 << 30, 1 << 30};
    x0 = std::min(x0, q.x() / q.z());
    x1 = std::max(x1, q.x() / q.z());
    y0 = std::min(y0, q.y() / q.z());
    y1 = std::max(y1, q.y() / q.z());
  }
  auto clampi = [](double v) { return static_cast<int>(std::clamp(v, -1e8, 1e8)); };
  return PixelBox{clampi(std::floor(x0)) - pad, clampi(std::floor(y0)) - pad,
                  clampi(std::ceil(x1 - x0)) + 2 * pad + 1,
                  clampi(std::ceil(y1 - y0)) + 2 * pad + 1};
}

// The colour of a ball's inspected disc (a subsample of its pixels): the median of the
// specular-free luma's share of the luma (see ColourShare: ≈ 2/3 for an orange or brown ball,
// ≈ 0 for a grey one), and the share of its pixels that are neutral (that share below
// `neutral`) and at least as bright as its median (a white ink, highlights).
struct BallColour {
  double colour_share = 0, bright_neutral = 0;
};
BallColour BallColourOf(const Photo& photo, const GreyImage& grey, const BallRegion& ball,
                        double neutral) {
  const PixelBox box{ball.box_x0, ball.box_y0, ball.box_width, ball.box_height};
  // SpecularFreeGrey's value at the pixels read only (a quarter of the box).
  std::vector<float> share, level;
  for (int y = box.y0; y < box.y0 + box.height; y += 2) {
    for (int x = box.x0 + (y / 2) % 2; x < box.x0 + box.width; x += 2) {
      if (!ball.roi.at(x, y)) continue;
      const float g = grey.at(x, y);
      const float sf = photo.channels == 3 ? WeightedGreyAt(photo, x, y, kSpecularFreeWeights) : g;
      share.push_back(g > 1e-3f ? sf / g : 0.0f);
      level.push_back(g);
    }
  }
  BallColour c;
  if (share.empty()) return c;
  std::vector<float> sorted = level;
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
  const float median_level = sorted[sorted.size() / 2];
  int n = 0;
  for (std::size_t i = 0; i < share.size(); ++i)
    n += share[i] < neutral && level[i] >= median_level;
  c.bright_neutral = static_cast<double>(n) / share.size();
  std::nth_element(share.begin(), share.begin() + share.size() / 2, share.end());
  c.colour_share = share[share.size() / 2];
  return c;
}

// A coloured ball is registered without its neutral part when the after image has at least this
// share more of its inspected disc bright and neutral than the before image (a white ink).
constexpr double kMinBrightNeutralGain = 0.01;
// ... counting as neutral the pixels whose specular-free share of the luma is below this: a white
// ink reads ≈ 0.02 (up to ≈ 0.1 under JPEG and its highlight), a coloured one 0.3 and more (a
// pink ink (0.68, 0.28, 0.38) reads 0.32: at the grooves' 0.25, JPEG noise and highlights made
// 4.5 % of random-1's disc "neutral", and it was registered without the inked grooves, 1.7 px
// off).
constexpr double kMaxWhiteInkColour = 0.12;

// The pixels the registration reads around a ball: its box grown by a sixth of its radius (the
// registration fills the backdrop from a ring of about an eighth of the radius around it).
PixelBox RegistrationBox(const BallRegion& ball) {
  const int pad = static_cast<int>(std::ceil(ball.radius_px / 6)) + 4;
  return PixelBox{ball.box_x0 - pad, ball.box_y0 - pad, ball.box_width + 2 * pad,
                  ball.box_height + 2 * pad};
}

// The after image's ball must be the before image's: the camera and the seat move little, so
// its outline's radius stays within this share.
constexpr double kMaxRadiusChange = 0.04;

// The model of `path`, loaded once per thread (a cv::dnn::Net is not for concurrent use; the
// inspection service runs pairs on a pool) and again when the file changes (size, modification
// time) or other options are asked for.
absl::StatusOr<const OnnxSegmenter*> CachedSegmenter(const std::string& path,
                                                     const OnnxOptions& options) {
  struct Entry {
    std::string path;
    OnnxOptions options;
    std::uintmax_t size = 0;
    std::filesystem::file_time_type mtime;
    std::optional<OnnxSegmenter> model;
  };
  thread_local Entry cached;
  std::error_code ec;
  const std::uintmax_t size = std::filesystem::file_size(path, ec);
  const auto mtime =
      ec ? std::filesystem::file_time_type{} : std::filesystem::last_write_time(path, ec);
  const bool same = cached.model && !ec && cached.path == path && cached.size == size &&
                    cached.mtime == mtime && cached.options.input_width == options.input_width &&
                    cached.options.input_height == options.input_height;
  if (!same) {
    cached.model.reset();
    absl::StatusOr<OnnxSegmenter> loaded = OnnxSegmenter::Load(path, options);
    if (!loaded.ok()) return loaded.status();
    cached = Entry{path, options, size, mtime, *std::move(loaded)};
  }
  return &*cached.model;
}

absl::Status CheckSameBall(const BallRegion& before, const BallRegion& after) {
  const double change = std::abs(after.radius_px / before.radius_px - 1);
  if (change > kMaxRadiusChange) {
    return Refuse(
        Refusal::kDifferentBall,
        absl::StrFormat("the after image's ball is %.1f px in radius, the before "
                        "image's %.1f px (%.1f %% apart, at most %.0f %% allowed)",
                        after.radius_px, before.radius_px, 100 * change, 100 * kMaxRadiusChange));
  }
  return absl::OkStatus();
}

// The groove's width in the image, px (given, or from the recipe's lengths and the outline).
double GrooveWidthPx(const GrooveOptions& g, const BallRegion& ball) {
  return g.groove_width_px > 0 ? g.groove_width_px
                               : g.groove_width_mm / g.ball_radius_mm * ball.radius_px;
}

// Something in front of the ball (a holder or gripper finger): it is not the ball's surface, so
// its pixels are no groove, no ink and no panel and are taken out of the inspected disc, like the
// pixels the after image does not cover. It is found where it crosses the ball's outline: there
// the outline has no colour step (the occluder is on both sides of it) and the outside stays
// alike farther out (it reaches in from beyond the ball); from those rays it is grown inwards
// over pixels that continue its colour smoothly; its colour must differ from the backdrop's. A
// region narrower than about two grooves is not kept (a dark groove meeting a dark backdrop at the
// rim), nor one that does not reach the inspected disc.
struct OccluderOptions {
  double probe_px = 4;             // the outline is compared this far inside and outside it
  double seed_step = 0.25;         // a ray's step below this share of the median step: occluded
  double grow_step = 0.03;         // the largest colour change between neighbours (3 × 3 means)
  double grow_range = 0.12;        // the largest colour change from the ray it was grown from
  double min_width = 2.0;          // the narrowest occluder kept, in groove widths
  double min_off_backdrop = 0.05;  // an occluder's colour differs this much from the backdrop
  int edge_px = 2;                 // its anti-aliased edge, also taken out
};

// The 3 × 3 mean colour around (x, y) (grey photos: the grey three times).
std::array<double, 3> MeanColour3(const Photo& photo, int x, int y) {
  std::array<double, 3> c{0, 0, 0};
  int n = 0;
  for (int dy = -1; dy <= 1; ++dy)
    for (int dx = -1; dx <= 1; ++dx) {
      const int px = std::clamp(x + dx, 0, photo.width - 1),
                py = std::clamp(y + dy, 0, photo.height - 1);
      for (int k = 0; k < 3; ++k) c[k] += photo.Sample(px, py, photo.channels == 3 ? k : 0);
      ++n;
    }
  for (double& v : c) v /= n;
  return c;
}

double ColourDistance(const std::array<double, 3>& a, const std::array<double, 3>& b) {
  return std::max({std::abs(a[0] - b[0]), std::abs(a[1] - b[1]), std::abs(a[2] - b[2])});
}

// The occluded part of the ball's disc (full-size mask, set only inside the ball's box).
Mask FindOccluder(const Photo& photo, const BallRegion& ball, double groove_px,
                  const OccluderOptions& o) {
  Mask occ = MakeMask(photo.width, photo.height);
  const double cx = ball.centre_x_px, cy = ball.centre_y_px, R = ball.radius_px;
  const double a = std::max(o.probe_px, 1.5 * ball.edge_sigma_px + 2);
  const int rays = std::max(90, static_cast<int>(2 * std::numbers::pi * R / 2));
  auto at = [&](double r, double t) {
    return std::pair<int, int>{static_cast<int>(std::lround(cx + r * std::cos(t))),
                               static_cast<int>(std::lround(cy + r * std::sin(t)))};
  };
  auto inside_image = [&](std::pair<int, int> p) {
    return p.first >= 1 && p.second >= 1 && p.first < photo.width - 1 &&
           p.second < photo.height - 1;
  };
  struct Ray {
    std::pair<int, int> in;
    std::array<double, 3> in_c, out_c, far_c;
    double step, outward;
  };
  std::vector<Ray> rim;
  std::vector<double> steps;
  for (int i = 0; i < rays; ++i) {
    const double t = 2 * std::numbers::pi * i / rays;
    const auto pi = at(R - a, t), po = at(R + a, t), pf = at(R + 3 * a, t);
    if (!inside_image(pi) || !inside_image(po) || !inside_image(pf)) continue;
    const auto ci = MeanColour3(photo, pi.first, pi.second);
    const auto co = MeanColour3(photo, po.first, po.second);
    const auto cf = MeanColour3(photo, pf.first, pf.second);
    rim.push_back(Ray{pi, ci, co, cf, ColourDistance(ci, co), ColourDistance(co, cf)});
    steps.push_back(rim.back().step);
  }
  if (steps.empty()) return occ;
  std::nth_element(steps.begin(), steps.begin() + steps.size() / 2, steps.end());
  const double seed_below = std::max(0.02, o.seed_step * steps[steps.size() / 2]);
  // The backdrop next to each ray: the far outside of the nearest rays on either side whose
  // outline has a clear step (the ball meets the backdrop there). A ray whose outside is about
  // that colour shows the backdrop meeting a rim as dark or as light as it (a shaded rim, a panel
  // of the backdrop's colour), not an occluder. Judged against the backdrop next to it, not the
  // median of the whole outline's outside: on a gradient a grey holder was as far from that
  // median as the backdrop itself, and it was judged against half the ball's contrast (a light
  // grey finger on a light gradient, random-1's, was not found at all).
  std::vector<int> clear_before(rim.size(), -1), clear_after(rim.size(), -1);
  {
    const int n = static_cast<int>(rim.size());
    int last = -1;
    for (int pass = 0; pass < 2; ++pass) {  // twice: the outline is closed
      for (int i = 0; i < n; ++i) {
        if (rim[i].step >= seed_below) last = i;
        clear_before[i] = last;
      }
    }
    last = -1;
    for (int pass = 0; pass < 2; ++pass) {
      for (int i = n - 1; i >= 0; --i) {
        if (rim[i].step >= seed_below) last = i;
        clear_after[i] = last;
      }
    }
  }
  auto off_local_backdrop = [&](std::size_t i) {  // 1e9 when no ray has a clear step
    double d = 1e9;
    for (int j : {clear_before[i], clear_after[i]})
      if (j >= 0) d = std::min(d, ColourDistance(rim[i].out_c, rim[j].far_c));
    return d;
  };
  // Grown inside the ball's disc, breadth first, each pixel from the ray it was reached from.
  const int x0 = ball.box_x0, y0 = ball.box_y0, bw = ball.box_width, bh = ball.box_height;
  std::vector<int> from(static_cast<std::size_t>(bw) * bh, -1);
  std::vector<std::array<double, 3>> colour(from.size());
  std::vector<bool> known(from.size(), false);
  auto colour_at = [&](int x, int y) -> const std::array<double, 3>& {
    const std::size_t k = static_cast<std::size_t>(y - y0) * bw + (x - x0);
    if (!known[k]) {
      colour[k] = MeanColour3(photo, x, y);
      known[k] = true;
    }
    return colour[k];
  };
  std::vector<std::pair<int, int>> queue;
  for (std::size_t i = 0; i < rim.size(); ++i) {
    const Ray& ray = rim[i];
    if (ray.step >= seed_below || ray.outward >= seed_below) continue;
    if (off_local_backdrop(i) < o.min_off_backdrop) continue;
    const auto [x, y] = ray.in;
    if (x < x0 || y < y0 || x >= x0 + bw || y >= y0 + bh || !ball.ball.at(x, y)) continue;
    const std::size_t k = static_cast<std::size_t>(y - y0) * bw + (x - x0);
    if (from[k] >= 0) continue;
    from[k] = static_cast<int>(i);
    queue.emplace_back(x, y);
  }
  for (std::size_t head = 0; head < queue.size(); ++head) {
    const auto [x, y] = queue[head];
    const std::array<double, 3> c = colour_at(x, y);
    const int seed = from[static_cast<std::size_t>(y - y0) * bw + (x - x0)];
    for (const auto& [dx, dy] : {std::pair{1, 0}, {-1, 0}, {0, 1}, {0, -1}}) {
      const int nx = x + dx, ny = y + dy;
      if (nx < x0 || ny < y0 || nx >= x0 + bw || ny >= y0 + bh || !ball.ball.at(nx, ny)) continue;
      const std::size_t k = static_cast<std::size_t>(ny - y0) * bw + (nx - x0);
      if (from[k] >= 0) continue;
      const std::array<double, 3>& n = colour_at(nx, ny);
      if (ColourDistance(n, c) > o.grow_step || ColourDistance(n, rim[seed].in_c) > o.grow_range) {
        continue;
      }
      from[k] = seed;
      queue.emplace_back(nx, ny);
    }
  }
  if (queue.empty()) return occ;
  // Narrow parts out (an opening by a disc about two grooves wide), the edge in.
  cv::Mat grown(bh, bw, CV_8U, cv::Scalar(0));
  for (const auto& [x, y] : queue) grown.at<std::uint8_t>(y - y0, x - x0) = 255;
  const int d = std::max(3, static_cast<int>(std::lround(o.min_width * groove_px)) | 1);
  cv::morphologyEx(grown, grown, cv::MORPH_OPEN,
                   cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(d, d)));
  cv::dilate(
      grown, grown,
      cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * o.edge_px + 1, 2 * o.edge_px + 1)));
  bool reaches_roi = false;
  for (int y = 0; y < bh; ++y)
    for (int x = 0; x < bw; ++x) {
      if (grown.at<std::uint8_t>(y, x) == 0 || !ball.ball.at(x + x0, y + y0)) continue;
      occ.Set(x + x0, y + y0, true);
      reaches_roi = reaches_roi || ball.roi.at(x + x0, y + y0);
    }
  if (!reaches_roi) occ = MakeMask(photo.width, photo.height);
  return occ;
}

// At most this share of the inspected disc may be hidden by something in front of the ball.
constexpr double kMaxOccluded = 0.25;

constexpr char kCoverageDefinition[] =
    "coverage = area(ink AND groove) / area(groove) over the inspected disc (roi_fraction of the "
    "ball's outline radius, seen in both images); the groove is the physical channel, bounded by "
    "the edges where the surface leaves the ball's sphere (not where it looks darker); areas are "
    "sums of per-pixel fractions in the before image";

// Pairs the stage cannot judge: at least this share of the inspected disc must be in both
// images.
constexpr double kMinOverlap = 0.9;
// The outline may be blurred by at most this share of the groove width (σ of a Gaussian edge).
constexpr double kMaxBlurOfGroove = 0.3;
// At most this share of the disc clipped; its median level at least this.
constexpr double kMaxClipped = 0.05;
constexpr double kMinMedianLevel = 0.03;
// At most this share of the disc saturated in some channel (an over-exposed panel; the named looks
// reach 10 %, a 4x over-exposed after image ≈ all).
constexpr double kMaxChannelClipped = 0.25;

// The inspected disc's exposure in one image (every other pixel of every other row): the share
// of its pixels whose luma is clipped (≥ 0.995 or ≤ 0.002), the share with at least one channel
// saturated (≥ 0.995; a colour lost there), and the luma's median.
struct DiscExposure {
  double clipped = 1, channel_clipped = 1, median = 0;
};
DiscExposure DiscExposureOf(const Photo& photo, const BallRegion& ball, double cx, double cy) {
  DiscExposure e;
  std::vector<float> v;
  const double rr = ball.roi_radius_px * ball.roi_radius_px;
  int n_clipped = 0, n_channel = 0;
  for (int y = std::max(0, static_cast<int>(cy - ball.roi_radius_px));
       y <= std::min(photo.height - 1, static_cast<int>(cy + ball.roi_radius_px)); y += 2) {
    for (int x = std::max(0, static_cast<int>(cx - ball.roi_radius_px));
         x <= std::min(photo.width - 1, static_cast<int>(cx + ball.roi_radius_px)); x += 2) {
      if ((x - cx) * (x - cx) + (y - cy) * (y - cy) > rr) continue;
      float g = 0;
      bool saturated = false;
      if (photo.channels == 3) {
        const double r = photo.Sample(x, y, 0), gr = photo.Sample(x, y, 1),
                     b = photo.Sample(x, y, 2);
        g = static_cast<float>(0.299 * r + 0.587 * gr + 0.114 * b);
        saturated = std::max({r, gr, b}) >= 0.995;
      } else {
        g = static_cast<float>(photo.Sample(x, y, 0));
        saturated = g >= 0.995f;
      }
      n_clipped += g >= 0.995f || g <= 0.002f;
      n_channel += saturated;
      v.push_back(g);
    }
  }
  if (v.empty()) return e;
  e.clipped = static_cast<double>(n_clipped) / v.size();
  e.channel_clipped = static_cast<double>(n_channel) / v.size();
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  e.median = v[v.size() / 2];
  return e;
}

// Refusals before the registration: an outline too soft for the grooves, the ball clipped,
// over-exposed or dark in either image (`after_ball`: the after image's, found at the before
// image's size).
absl::Status CheckJudgeable(const Photo& before, const Photo& after, const BallRegion& ball,
                            const BallRegion& after_ball, const InspectionOptions& o) {
  const double groove_px = GrooveWidthPx(o.groove, ball);
  for (const auto& [name, b] :
       {std::pair<const char*, const BallRegion*>{"before", &ball}, {"after", &after_ball}}) {
    if (b->edge_sigma_px > kMaxBlurOfGroove * groove_px) {
      return Refuse(Refusal::kTooBlurred,
                    absl::StrFormat("the %s image's ball outline is blurred over σ %.2f px, more "
                                    "than %.2f of the %.1f px groove width",
                                    name, b->edge_sigma_px, kMaxBlurOfGroove, groove_px));
    }
  }
  for (const auto& [name, photo, cx, cy] :
       {std::tuple<const char*, const Photo*, double, double>{"before", &before, ball.centre_x_px,
                                                              ball.centre_y_px},
        {"after", &after, after_ball.centre_x_px, after_ball.centre_y_px}}) {
    const DiscExposure e = DiscExposureOf(*photo, ball, cx, cy);
    if (e.clipped > kMaxClipped || e.median < kMinMedianLevel) {
      return Refuse(
          Refusal::kExposure,
          absl::StrFormat("the %s image's ball is %.1f %% clipped with median level "
                          "%.3f (need ≤ %.0f %% and ≥ %.2f)",
                          name, 100 * e.clipped, e.median, 100 * kMaxClipped, kMinMedianLevel));
    }
    if (e.channel_clipped > kMaxChannelClipped) {
      return Refuse(Refusal::kExposure,
                    absl::StrFormat("the %s image's ball has %.1f %% of its pixels saturated in "
                                    "at least one colour channel (need ≤ %.0f %%): over-exposed, "
                                    "its shading and colour are lost there",
                                    name, 100 * e.channel_clipped, 100 * kMaxChannelClipped));
    }
  }
  return absl::OkStatus();
}

// The mask's edge must be the physical groove edge: its mean width (twice its area over its
// outline, a band's width) is the recipe's, or the pair is refused (groove_width). The network's
// mask too: the shipped one reads 0.94-0.96 on most looks with sharp grooves, 0.88-0.90 on a
// brown ball, under a ring light and on JPEG + blur, 0.79-0.83 on soft edges and 0.61-0.68 where
// a neutral panel was partly taken for groove. `ratio` gets the mean width / the recipe's.
absl::Status CheckGrooveWidth(const Mask& groove, const InspectionOptions& o,
                              const BallRegion& ball, double* ratio) {
  const double outline = static_cast<double>(CountSet(Outline(groove)));
  const double width_px = GrooveWidthPx(o.groove, ball);
  *ratio = outline > 0 ? 2 * CountSet(groove) / outline / width_px : 0.0;
  if (outline > 0 && (*ratio < o.min_groove_width_ratio || *ratio > o.max_groove_width_ratio)) {
    return Refuse(
        Refusal::kGrooveWidth,
        absl::StrFormat("the grooves found are %.2f of the recipe's width on average (%.1f of "
                        "%.1f px; allowed %.2f .. %.2f): their edges are soft (the mask ends "
                        "inside the physical edge) or panels were taken for groove",
                        *ratio, *ratio * width_px, width_px, o.min_groove_width_ratio,
                        o.max_groove_width_ratio));
  }
  return absl::OkStatus();
}

// A widened groove's chords across (GrooveWidthOnBall): their interquartile range at most this
// share of their median (soft looks of the renderer: 7 %; a two-colour ball whose neutral panels
// were partly taken for groove: 93 %).
constexpr double kMaxChordSpread = 0.25;

// The mean foreshortening of a band on the inspected disc (roi 0.92: normals within 67° of the
// view), for the band's width in pixels.
constexpr double kMeanForeshortening = 0.8;

// The darkening share (WidenSoftShoulders' measure: the band against the ring as wide beyond it)
// of a band `band_px` wide outside a sharp edge blurred by a Gaussian of σ `sigma_px`: a step's
// darkening at x beyond its half level is Q(x/σ) = 1 − Φ(x/σ), and ∫ Q(x/σ) dx = σ·F(x/σ),
// F(u) = u·Q(u) − φ(u). The band's pixels (groove fraction < 1/2) start half a pixel out.
// Checked against sharp grooves judged with a wider recipe: 2592 × 1944, 4.7 px band: 0.045
// predicted, 0.035 measured; 480 × 360, 1.0 px: 0.19 and 0.15. A band under half a pixel holds
// no pixel to judge: 1 (no shoulder can be told from the blur).
double SharpEdgeBandDarkening(double band_px, double sigma_px) {
  constexpr double kStart = 0.5;
  if (!(band_px > kStart) || !(sigma_px > 0)) return 1;
  auto F = [](double u) {
    const double q = 0.5 * std::erfc(u / std::numbers::sqrt2);
    return u * q - std::exp(-0.5 * u * u) / std::sqrt(2 * std::numbers::pi);
  };
  const double w = band_px - kStart;
  const double band = sigma_px * (F(band_px / sigma_px) - F(kStart / sigma_px)) / w;
  const double ring = sigma_px * (F((2 * band_px - kStart) / sigma_px) - F(band_px / sigma_px)) / w;
  return (band - ring) / (1 - ring);
}

// A refusal's reason without its "refused (code): " prefix.
std::string RefusalWhy(const absl::Status& refusal) {
  const absl::string_view m = refusal.message();
  const std::size_t k = m.find("): ");
  return std::string(k == absl::string_view::npos ? m : m.substr(k + 3));
}

// Soft groove shoulders (groove_edge.h): a classical mask narrower than the recipe's, widened
// on the ball to the recipe's width when the camera's focal length is known and the band it adds
// is darkened like a shoulder; else `refusal` (groove_width) stands, with what was missing.
// Fills r's groove-edge fields; returns the physical groove fraction (grooves.box).
absl::StatusOr<GreyImage> WidenSoftShoulders(const absl::Status& refusal, const GreyImage& before,
                                             const GrooveSegmentation& grooves,
                                             const Mask& inspected, const BallRegion& ball,
                                             const InspectionOptions& o, InspectionResult* r) {
  if (o.camera_focal_px <= 0) {
    return Refuse(Refusal::kGrooveWidth,
                  absl::StrCat(RefusalWhy(refusal),
                               "; with the camera's focal length (--focal-px) "
                               "soft shoulders are widened to the recipe's "
                               "width and judged"));
  }
  INKCELL_ASSIGN_OR_RETURN(
      const BallProjection p,
      BallProjection::FromOutline(ball.centre_x_px, ball.centre_y_px, ball.radius_px,
                                  o.camera_focal_px, o.groove.ball_radius_mm));
  const PixelBox& box = grooves.box;
  const Mask inspected_box = Crop(inspected, box);
  INKCELL_ASSIGN_OR_RETURN(const GrooveWidth chords,
                           GrooveWidthOnBall(grooves.fraction, box, inspected_box, p));
  const double width_mm = chords.median_mm;
  r->groove_width_on_ball_mm = width_mm;
  // Soft grooves are bands of one width (chords within ±4 %); panels taken for groove are blobs.
  if (chords.quartile3_mm - chords.quartile1_mm > kMaxChordSpread * width_mm) {
    return Refuse(
        Refusal::kGrooveWidth,
        absl::StrFormat("%s; the grooves found are no bands of one width (half their "
                        "chords across are %.2f-%.2f mm on the ball, median %.2f)",
                        RefusalWhy(refusal), chords.quartile1_mm, chords.quartile3_mm, width_mm));
  }
  const double per_side = 0.5 * (o.groove.groove_width_mm - width_mm);
  if (per_side <= 0) {
    return Refuse(Refusal::kGrooveWidth,
                  absl::StrFormat("%s; on the ball the grooves are %.2f mm across (median chord), "
                                  "not narrower than the recipe's %.2f mm: nothing to widen",
                                  RefusalWhy(refusal), width_mm, o.groove.groove_width_mm));
  }
  GreyImage physical = WidenOnBall(grooves.fraction, box, p, per_side);
  // The band the widening adds must be a shoulder: darker than the panel just beyond it (a ring
  // as wide again), towards the groove's level. (Against the local panel level P the soft-edge
  // look's band read −0.07: P is not the panel right beside the groove.)
  const GreyImage ring = WidenOnBall(physical, box, p, per_side);
  double band_sum = 0, band_n = 0, ring_sum = 0, ring_n = 0, floor_sum = 0;
  for (int y = 0; y < box.height; ++y) {
    for (int x = 0; x < box.width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * box.width + x;
      const int X = x + box.x0, Y = y + box.y0;
      if (!inspected_box.data[i] || X < 0 || Y < 0 || X >= before.width || Y >= before.height) {
        continue;
      }
      const float g = grooves.fraction.data[i], phys = physical.data[i];
      if (g < 0.5f && phys >= 0.5f) {
        band_sum += before.at(X, Y), floor_sum += grooves.floor.data[i], ++band_n;
      } else if (phys < 0.5f && ring.data[i] >= 0.5f) {
        ring_sum += before.at(X, Y), ++ring_n;
      }
    }
  }
  if (band_n > 0 && ring_n > 0) {
    const double panel = ring_sum / ring_n, band = band_sum / band_n, floor = floor_sum / band_n;
    r->shoulder_darkening = (panel - band) / std::max(panel - floor, 1e-3);
  }
  // What the image's blur alone gives a sharp edge there (a step blurred by the outline's σ): a
  // band under a few σ wide is darkened by it as much as by a shoulder (480 × 360, 0.6 mm ≈
  // 0.7 px: 0.15 on a sharp groove against 0.22-0.27 on soft ones), so the shoulder is the
  // darkening beyond it.
  const double sigma = std::max(ball.edge_sigma_px, 0.3);
  const double band_px = per_side * p.centre_scale() * kMeanForeshortening;
  r->blur_darkening = SharpEdgeBandDarkening(band_px, sigma);
  if (r->shoulder_darkening - r->blur_darkening < o.min_shoulder_darkening) {
    return Refuse(
        Refusal::kGrooveWidth,
        absl::StrFormat("%s; the %.2f mm (%.1f px) the recipe's width adds on each side is not "
                        "darkened like a shoulder (%.3f of the groove's depth, of which the "
                        "image's blur, σ %.2f px, gives a sharp edge %.3f; need %.3f more): the "
                        "grooves are sharp and narrower than the recipe's (wrong recipe?), or "
                        "their shoulders are too narrow for this resolution",
                        RefusalWhy(refusal), per_side, band_px, r->shoulder_darkening, sigma,
                        r->blur_darkening, o.min_shoulder_darkening));
  }
  r->groove_edge = "recipe_width";
  r->groove_widened_mm = per_side;
  return physical;
}

}  // namespace

InspectionOptions InspectionOptions::ForRecipe(const Recipe& recipe) {
  InspectionOptions o;
  o.thresholds.min_coverage = recipe.min_coverage;
  o.thresholds.max_overflow = recipe.max_overflow;
  o.groove.groove_width_mm = recipe.groove_width_mm;
  o.groove.ball_radius_mm = recipe.nominal_radius_mm();
  return o;
}

absl::Status InspectionOptions::Validate() const {
  INKCELL_RETURN_IF_ERROR(registration.Validate());
  INKCELL_RETURN_IF_ERROR(ball.Validate());
  INKCELL_RETURN_IF_ERROR(groove.Validate());
  INKCELL_RETURN_IF_ERROR(ink.Validate());
  INKCELL_RETURN_IF_ERROR(onnx.Validate());
  INKCELL_RETURN_IF_ERROR(ink_channel.Validate());
  if (!(thresholds.min_coverage >= 0 && thresholds.min_coverage <= 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("thresholds.min_coverage ", thresholds.min_coverage, " not in [0, 1]"));
  }
  if (!(min_groove_width_ratio >= 0 && min_groove_width_ratio <= 1 && max_groove_width_ratio >= 1 &&
        max_groove_width_ratio < 100)) {
    return absl::InvalidArgumentError(absl::StrCat("groove width ratios ", min_groove_width_ratio,
                                                   " .. ", max_groove_width_ratio,
                                                   " not in [0, 1] .. [1, 100)"));
  }
  if (!(camera_focal_px >= 0 && camera_focal_px < 1e6)) {
    return absl::InvalidArgumentError(
        absl::StrCat("camera_focal_px ", camera_focal_px, " not in [0, 1e6) px"));
  }
  if (groove_model.has_value() != camera.has_value()) {
    return absl::InvalidArgumentError(
        "a groove model needs a camera model and a camera model a groove model");
  }
  if (groove_model) {
    INKCELL_RETURN_IF_ERROR(groove_model->Validate());
    INKCELL_RETURN_IF_ERROR(camera->Validate());
    INKCELL_RETURN_IF_ERROR(groove_pose.Validate());
    if (!model_path.empty()) {
      return absl::InvalidArgumentError(
          "the scan's groove model is used with the classical segmentation only (the network "
          "gives its own grooves)");
    }
  }
  if (!(min_shoulder_darkening >= 0 && min_shoulder_darkening < 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("min_shoulder_darkening ", min_shoulder_darkening, " not in [0, 1)"));
  }
  if (!(thresholds.max_overflow >= 0 && thresholds.max_overflow <= 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("thresholds.max_overflow ", thresholds.max_overflow, " not in [0, 1]"));
  }
  return absl::OkStatus();
}

absl::StatusOr<InspectionResult> Inspect(const Photo& before, const Photo& after,
                                         const InspectionOptions& o, const Mask* polar) {
  INKCELL_RETURN_IF_ERROR(o.Validate());
  if (absl::Status s = before.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("before: ", s.message()));
  }
  if (absl::Status s = after.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("after: ", s.message()));
  }
  if (before.width != after.width || before.height != after.height) {
    return absl::InvalidArgumentError(absl::StrCat("image sizes differ: before ", before.width,
                                                   " x ", before.height, ", after ", after.width,
                                                   " x ", after.height));
  }
  if (polar != nullptr && (polar->width != before.width || polar->height != before.height)) {
    return absl::InvalidArgumentError(absl::StrCat("polar mask is ", polar->width, " x ",
                                                   polar->height, ", images are ", before.width,
                                                   " x ", before.height));
  }
  InspectionResult r;
  auto t = Clock::now();
  auto lap = [&](const char* step) {
    const auto now = Clock::now();
    r.timings_ms.emplace_back(step, MillisecondsBetween(t, now));
    t = now;
  };
  const auto t_start = t;
  const GreyImage gb = ToGrey(before), ga = ToGrey(after);
  lap("grey");
  // The ball first: the warp resamples only its bounding box.
  INKCELL_ASSIGN_OR_RETURN(r.ball, FindBall(before, o.ball));
  lap("ball");
  const PixelBox ball_box{r.ball.box_x0, r.ball.box_y0, r.ball.box_width, r.ball.box_height};
  {
    // The motion of the ball, not of the backdrop (which may stay with the camera): fitted on
    // each image's ball.
    // The same ball is looked for at the before image's size (the seat and the camera move
    // little): another circle of the scene cannot win the outline vote there.
    BallOptions after_options = o.ball;
    after_options.expected_radius_px = r.ball.radius_px;
    after_options.radius_tolerance = std::min(o.ball.radius_tolerance, 2 * kMaxRadiusChange);
    absl::StatusOr<BallRegion> after_ball = FindBall(after, after_options);
    if (!after_ball.ok()) {
      // Said of the after image, with its refusal code kept.
      const absl::Status& st = after_ball.status();
      std::optional<Refusal> why = RefusalOf(st);
      if (!why) return st;
      absl::string_view m = st.message();
      m.remove_prefix(std::min(m.size(), m.find("): ") + 3));
      return Refuse(*why, absl::StrCat("the after image: ", m));
    }
    INKCELL_RETURN_IF_ERROR(CheckSameBall(r.ball, *after_ball));
    INKCELL_RETURN_IF_ERROR(CheckJudgeable(before, after, r.ball, *after_ball, o));
    lap("checks");
    // Something in front of the ball (it is in both images and moves with the seat, so it does
    // not disturb the registration) is no part of the inspected disc.
    {
      const Mask occluder =
          FindOccluder(before, r.ball, GrooveWidthPx(o.groove, r.ball), OccluderOptions{});
      const double roi_px = static_cast<double>(CountSet(r.ball.roi));
      double hidden = 0;
      for (std::size_t i = 0; i < occluder.data.size(); ++i) {
        if (occluder.data[i] && r.ball.roi.data[i]) {
          hidden += 1;
          r.ball.roi.data[i] = 0;
        }
      }
      r.occluded_share = roi_px > 0 ? hidden / roi_px : 0.0;
      // The after image's disc without it too (it moved with the ball), so the two discs'
      // colours below are compared on the same part of the ball.
      const int dx = static_cast<int>(std::lround(after_ball->centre_x_px - r.ball.centre_x_px)),
                dy = static_cast<int>(std::lround(after_ball->centre_y_px - r.ball.centre_y_px));
      for (int y = 0; y < occluder.height; ++y)
        for (int x = 0; x < occluder.width; ++x) {
          if (occluder.at(x, y) && x + dx >= 0 && y + dy >= 0 && x + dx < occluder.width &&
              y + dy < occluder.height) {
            after_ball->roi.Set(x + dx, y + dy, false);
          }
        }
      if (r.occluded_share > kMaxOccluded) {
        return Refuse(Refusal::kTooLittleOverlap,
                      absl::StrFormat("something in front of the ball hides %.1f %% of the "
                                      "inspected disc (at most %.0f %% allowed)",
                                      100 * r.occluded_share, 100 * kMaxOccluded));
      }
    }
    lap("occluder");
    // A coloured ball that turned partly bright and neutral (a white ink) is registered without
    // its neutral part (SpecularFreeGrey): the white ink turns the grooves from dark to bright
    // in the luma, which pulls the correlation tens of pixels off, while without the neutral
    // part it is about as dark as the groove it covers. Otherwise the luma (the colour of a
    // JPEG is coarser and the specular-free image noisier: 1.6 px off on JPEG + blur, 0.2 px in
    // the luma).
    GreyImage rb, ra;
    bool register_specular_free =
        o.registration_specular_free && before.channels == 3 && after.channels == 3;
    if (register_specular_free) {
      const BallColour cb = BallColourOf(before, gb, r.ball, kMaxWhiteInkColour),
                       ca = BallColourOf(after, ga, *after_ball, kMaxWhiteInkColour);
      register_specular_free = cb.colour_share >= o.ink.min_groove_colour &&
                               ca.bright_neutral - cb.bright_neutral >= kMinBrightNeutralGain;
    }
    if (register_specular_free) {
      const PixelBox before_box = RegistrationBox(r.ball),
                     after_box_r = RegistrationBox(*after_ball);
      rb = SpecularFreeGrey(before, &before_box);
      ra = SpecularFreeGrey(after, &after_box_r);
    }
    absl::StatusOr<Registration> reg =
        RegisterImages(register_specular_free ? rb : gb, register_specular_free ? ra : ga,
                       o.registration, {&r.ball.ball, &after_ball->ball});
    if (reg.status().code() == absl::StatusCode::kFailedPrecondition) {
      // No consistent motion between the images: another ball, or a scene that changed.
      return Refuse(Refusal::kNotRegistered, reg.status().message());
    }
    if (!reg.ok()) return reg.status();
    r.registration = *std::move(reg);
  }
  lap("register");

  Mask valid;
  // The segmentation works in the box grown by 2 pixels (segmentation_grooves.cc); a few more
  // spare.
  constexpr int kPad = 4;
  const PixelBox warp_box{ball_box.x0 - kPad, ball_box.y0 - kPad, ball_box.width + 2 * kPad,
                          ball_box.height + 2 * kPad};
  // The classical segmentation judges the images without their highlights (SpecularFreeGrey):
  // a glossy black ink inside the highlight is as bright as the bare groove was, so in the luma
  // it is no change at all. The before image only around the ball (the segmentation's box).
  constexpr int kColourPad = 32;
  const bool specular_free =
      o.model_path.empty() && o.ink.specular_free && before.channels == 3 && after.channels == 3;
  GreyImage sb;
  const PixelBox colour_box{ball_box.x0 - kColourPad, ball_box.y0 - kColourPad,
                            ball_box.width + 2 * kColourPad, ball_box.height + 2 * kColourPad};
  // The after pixels the warp of warp_box reads.
  const PixelBox after_box = MappedBox(r.registration.H_after_before, warp_box, kColourPad);
  if (specular_free) sb = SpecularFreeGrey(before, &colour_box);
  GreyImage ga_w = specular_free ? WarpToBefore(SpecularFreeGrey(after, &after_box), r.registration,
                                                &valid, &warp_box)
                                 : WarpToBefore(ga, r.registration, &valid, &warp_box);
  r.inspected = r.ball.roi;  // inside the ball's box
  AndInto(r.inspected, valid, ball_box);
  {
    const double roi_px = static_cast<double>(CountSet(r.ball.roi));
    const double overlap = roi_px > 0 ? CountSet(r.inspected) / roi_px : 0.0;
    if (overlap < kMinOverlap) {
      return Refuse(Refusal::kTooLittleOverlap,
                    absl::StrFormat("the registered after image covers %.1f %% of the inspected "
                                    "disc (need %.0f %%)",
                                    100 * overlap, 100 * kMinOverlap));
    }
  }
  lap("warp");
  if (o.model_path.empty()) {
    INKCELL_ASSIGN_OR_RETURN(GrooveSegmentation grooves,
                             SegmentGrooves(specular_free ? sb : gb, r.ball, o.groove));
    bool judged_specular_free = specular_free;
    if (specular_free && ColourShare(sb, gb, grooves.mask, grooves.box) < o.ink.min_groove_colour) {
      // Grooves about as neutral as the ink (or none found without colour): without their
      // colour the ink is no change from before; judge the luma (a highlight on the ink is then
      // missed).
      judged_specular_free = false;
      INKCELL_ASSIGN_OR_RETURN(grooves, SegmentGrooves(gb, r.ball, o.groove));
      ga_w = WarpToBefore(ga, r.registration, &valid, &warp_box);
    }
    const std::vector<InkChannel> channels = InkChannels();
    std::string channel = channels[judged_specular_free ? 1 : 0].name;
    if (o.choose_ink_channel && before.channels == 3 && after.channels == 3) {
      // The grey form in which the ink darkens the grooves most (a blue ink hardly changes the
      // specular-free luma of a brown groove); a pair whose ink changes the grooves' colour but
      // darkens them in no form is refused (low_contrast).
      INKCELL_ASSIGN_OR_RETURN(
          const InkChannelChoice choice,
          ChooseInkChannel(before, after, r.registration, grooves, r.ball.roi,
                           channels[judged_specular_free ? 1 : 0], o.ink_channel));
      if (choice.channel.name != channel) {
        channel = choice.channel.name;
        sb = WeightedGrey(before, &colour_box, choice.channel.weights);
        ga_w = WarpToBefore(WeightedGrey(after, &after_box, choice.channel.weights), r.registration,
                            &valid, &warp_box);
        INKCELL_ASSIGN_OR_RETURN(grooves, SegmentGrooves(sb, r.ball, o.groove));
        judged_specular_free = true;
      }
    }
    lap("grooves");
    // The grooves are judged before the ink: soft groove edges also make the ink's edges read
    // wrong (ink_edge_unresolved), but the grooves are the cause. The judged mask is the
    // inspected part of theirs (SegmentInk still gets all of it).
    r.groove = grooves.mask;
    AndInto(r.groove, r.inspected, grooves.box);
    const GreyImage& judged_before = judged_specular_free ? sb : gb;
    std::optional<GreyImage> physical;
    const absl::Status width = CheckGrooveWidth(r.groove, o, r.ball, &r.groove_width_ratio);
    // Grooves wider than the recipe's: panels taken for groove, or another ball — unless the
    // scan's grooves are given, whose fit below judges that (and whose band replaces the mask).
    const bool with_model = o.groove_model.has_value();  // Validate: with its camera
    if (!width.ok() && r.groove_width_ratio > o.max_groove_width_ratio && !with_model) {
      return width;
    }
    if (with_model) {
      // The physical groove from the scan: the pose fitted to the grooves found, the band
      // projected through it.
      absl::StatusOr<GroovePose> pose =
          FitGroovePose(grooves.fraction, grooves.box, Crop(r.inspected, grooves.box),
                        *o.groove_model, *o.camera, o.groove_pose);
      if (pose.status().code() == absl::StatusCode::kFailedPrecondition) {
        return Refuse(Refusal::kGrooveModel, pose.status().message());
      }
      if (!pose.ok()) return pose.status();
      physical = PhysicalGrooveFraction(*o.groove_model, pose->camera, grooves.box);
      r.groove_pose = *std::move(pose);
      r.groove_edge = "scan_model";
      lap("groove model");
    } else if (!width.ok()) {
      INKCELL_ASSIGN_OR_RETURN(
          physical, WidenSoftShoulders(width, judged_before, grooves, r.inspected, r.ball, o, &r));
      lap("groove edge");
    }
    // With the scan's grooves the ink is judged against the physical band itself: the ink's
    // model (segmentation.h: the change a pixel's groove part and panel part can take) reads
    // each pixel's groove share from it, so the covered part is counted on the physical groove
    // with the ink's own blur tolerance.
    const bool scan_model = r.groove_pose.has_value();
    if (scan_model) {
      // The ink is judged against the scan's band: its fraction and mask replace the observed
      // ones (which the fit above has used), and the groove part's level comes from the before
      // image itself, B = g·G + (1 − g)·P: a soft shoulder is groove on the band but not as dark
      // as the floor, and read against the floor's level the ink's darkening of it would spill
      // into the panel part (overflow).
      grooves.fraction = std::move(*physical);
      grooves.edge_judged =
          SeenWithin(r.groove_pose->camera, o.groove_model->radius_mm, before.width, before.height,
                     grooves.box, o.groove_pose.edge_check_view_deg);
      for (int y = 0; y < grooves.box.height; ++y) {
        for (int x = 0; x < grooves.box.width; ++x) {
          const int X = x + grooves.box.x0, Y = y + grooves.box.y0;
          if (X < 0 || Y < 0 || X >= before.width || Y >= before.height) continue;
          const std::size_t i = static_cast<std::size_t>(y) * grooves.box.width + x;
          const float g = grooves.fraction.data[i];
          grooves.mask.Set(X, Y, g > 0.5f && r.ball.roi.at(X, Y));
          if (g < 0.25f) continue;
          const float P = grooves.panel.data[i], B = judged_before.at(X, Y);
          float& G = grooves.floor.data[i];
          G = std::clamp((B - (1 - g) * P) / g, std::min(G, P), P);
        }
      }
    }
    INKCELL_ASSIGN_OR_RETURN(InkSegmentation ink,
                             SegmentInk(judged_before, ga_w, valid, r.ball, grooves, o.ink));
    lap("ink");
    r.fraction_box = grooves.box;
    r.ink = std::move(ink.mask);
    r.ink_fraction = std::move(ink.fraction);
    r.covered_fraction = std::move(ink.covered);
    if (physical && !scan_model) {
      // Widened (soft shoulders): counted on the physical groove, the covered part of a pixel
      // the widening reached is the inked part of its physical groove.
      for (std::size_t i = 0; i < physical->data.size(); ++i) {
        if (grooves.fraction.data[i] >= 1) continue;
        r.covered_fraction.data[i] =
            std::min(std::max(r.ink_fraction.data[i], 0.0f), physical->data[i]);
      }
      grooves.fraction = std::move(*physical);
    }
    if (physical) {  // the judged groove mask: the physical band on the inspected disc
      for (int y = 0; y < grooves.box.height; ++y) {
        for (int x = 0; x < grooves.box.width; ++x) {
          const int X = x + grooves.box.x0, Y = y + grooves.box.y0;
          if (X < 0 || Y < 0 || X >= before.width || Y >= before.height) continue;
          r.groove.Set(X, Y, grooves.fraction.at(x, y) > 0.5f && r.inspected.at(X, Y));
        }
      }
    }
    r.groove_fraction = std::move(grooves.fraction);
    r.ink_stats = ink.stats;
    r.ink_stats.specular_free = judged_specular_free;
    r.ink_stats.channel = channel;
  } else {
    r.segmentation = "onnx";
    INKCELL_ASSIGN_OR_RETURN(const OnnxSegmenter* seg, CachedSegmenter(o.model_path, o.onnx));
    // The network sees the ball's window at its own resolution and gives fractions.
    const BallWindow w = WindowAroundBall(r.ball.centre_x_px, r.ball.centre_y_px, r.ball.radius_px,
                                          o.onnx.input_width > 0 ? o.onnx.input_width : 256);
    INKCELL_ASSIGN_OR_RETURN(auto before_fractions, seg->SegmentWindow(before, w));
    lap("grooves");
    // Only the window is resampled (WindowInput reads nothing else).
    const PixelBox window_box{w.x0, w.y0, w.side, w.side};
    const Photo after_w = WarpPhotoToBefore(after, r.registration, &window_box);
    INKCELL_ASSIGN_OR_RETURN(auto after_fractions, seg->SegmentWindow(after_w, w));
    lap("ink");
    const int x0 = std::max(0, w.x0), y0 = std::max(0, w.y0);
    const int x1 = std::min(before.width, w.x0 + w.side),
              y1 = std::min(before.height, w.y0 + w.side);
    r.fraction_box = PixelBox{x0, y0, x1 - x0, y1 - y0};
    auto crop = [&](const GreyImage& g) {
      GreyImage c{r.fraction_box.width, r.fraction_box.height, {}};
      c.data.resize(static_cast<std::size_t>(c.width) * c.height);
      for (int y = 0; y < c.height; ++y)
        for (int x = 0; x < c.width; ++x)
          c.data[static_cast<std::size_t>(y) * c.width + x] = g.at(x + x0 - w.x0, y + y0 - w.y0);
      return c;
    };
    r.groove_fraction = crop(before_fractions.first);
    r.ink_fraction = crop(after_fractions.second);
    r.covered_fraction = r.groove_fraction;
    r.groove = MakeMask(before.width, before.height);
    r.ink = r.groove;
    for (int y = 0; y < r.fraction_box.height; ++y)
      for (int x = 0; x < r.fraction_box.width; ++x) {
        const std::size_t i = static_cast<std::size_t>(y) * r.fraction_box.width + x;
        float& cov = r.covered_fraction.data[i];
        cov = std::min(cov, r.ink_fraction.data[i]);
        r.groove.Set(x + x0, y + y0, r.groove_fraction.data[i] > 0.5f);
        r.ink.Set(x + x0, y + y0, r.ink_fraction.data[i] > 0.5f);
      }
    AndInto(r.groove, r.inspected, r.fraction_box);
    AndInto(r.ink, r.inspected, r.fraction_box);
  }
  if (r.segmentation != "onnx") {
    // The classical ink mask is clear outside the grooves' box (which holds the ball's); the
    // groove mask was cut to the inspected disc above.
    AndInto(r.ink, r.inspected, r.fraction_box);
  }
  // The network's grooves are held to the recipe's width too (the classical ones were, above).
  if (r.segmentation == "onnx") {
    INKCELL_RETURN_IF_ERROR(CheckGrooveWidth(r.groove, o, r.ball, &r.groove_width_ratio));
  }
  // The fractions are 0 outside their box, which holds the inspected disc: count inside it.
  const Mask inspected_box = Crop(r.inspected, r.fraction_box);
  Mask polar_box;
  if (polar != nullptr) polar_box = Crop(*polar, r.fraction_box);
  r.metrics = ComputeMetrics(r.groove_fraction, r.ink_fraction, &r.covered_fraction, inspected_box,
                             polar != nullptr ? &polar_box : nullptr, o.thresholds);
  lap("metrics");
  r.timings_ms.emplace_back("total", MillisecondsSince(t_start));
  return r;
}

std::string InspectionReportJson(const InspectionResult& r) {
  const InspectionMetrics& m = r.metrics;
  const Registration& g = r.registration;
  nlohmann::json H = nlohmann::json::array();
  for (int i = 0; i < 3; ++i) {
    H.push_back({g.H_after_before(i, 0), g.H_after_before(i, 1), g.H_after_before(i, 2)});
  }
  nlohmann::json timings = nlohmann::json::object();
  for (const auto& [k, v] : r.timings_ms) timings[k] = v;
  nlohmann::json j = {
      {"coverage", m.all.coverage},
      {"overflow_of_ink", m.all.overflow_of_ink},
      {"overflow_of_groove", m.all.overflow_of_groove},
      {"pass", m.pass},
      {"verdict", m.verdict},
      {"thresholds",
       {{"min_coverage", m.thresholds.min_coverage}, {"max_overflow", m.thresholds.max_overflow}}},
      {"pixels", RegionJson(m.all)},
      {"registration",
       {{"method", g.method},
        {"correlation", g.correlation},
        {"residual", g.residual},
        {"shift_px", {g.shift_x_px, g.shift_y_px}},
        {"rotation_deg", g.rotation_deg},
        {"scale", g.scale},
        {"pyramid_levels", g.levels},
        {"finest_level", g.finest_level},
        {"H_after_before", H}}},
      {"ball",
       {{"centre_px", {r.ball.centre_x_px, r.ball.centre_y_px}},
        {"radius_px", r.ball.radius_px},
        {"inspected_radius_px", r.ball.roi_radius_px},
        {"outline_support", r.ball.outline_support},
        {"outline_contrast", r.ball.outline_contrast},
        {"edge_sigma_px", r.ball.edge_sigma_px},
        {"occluded_share", r.occluded_share}}},
      {"groove_width_ratio", r.groove_width_ratio},
      {"groove_edge", r.groove_edge},
      {"groove_width_on_ball_mm", r.groove_width_on_ball_mm},
      {"groove_widened_mm", r.groove_widened_mm},
      {"shoulder_darkening", r.shoulder_darkening},
      {"blur_darkening", r.blur_darkening},
      {"coverage_definition", kCoverageDefinition},
      {"ink_match",
       {{"gain", r.ink_stats.gain},
        {"offset", r.ink_stats.offset},
        {"ink_level", r.ink_stats.ink_level},
        {"local_gain", {r.ink_stats.local_gain_min, r.ink_stats.local_gain_max}},
        {"specular_free", r.ink_stats.specular_free},
        {"channel", r.ink_stats.channel}}},
      {"segmentation", r.segmentation},
      {"timings_ms", timings}};
  if (m.has_regions) {
    j["regions"] = {{"polar", RegionJson(m.polar)}, {"elsewhere", RegionJson(m.elsewhere)}};
  }
  if (r.groove_pose) {
    const GroovePose& p = *r.groove_pose;
    j["groove_model"] = {{"rotation_deg", p.rotation_deg},
                         {"shift_mm", p.shift_mm},
                         {"rms_px", p.rms_px},
                         {"groove_width_px", p.groove_width_px},
                         {"samples", p.samples},
                         {"seen_share", p.seen_share},
                         {"iterations", p.iterations},
                         {"T_C_B", ToJson(p.camera.T_C_B)}};
  }
  return j.dump(2) + "\n";
}

}  // namespace inkcell::inspection
