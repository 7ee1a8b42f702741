#include "services/inspection/core/ink_channel.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "services/inspection/core/refusal.h"

namespace inkcell::inspection {
namespace {

using ChannelRgb = std::array<float, 3>;

// Bilinear RGB of `p` at (x, y); false outside [0, width − 1) × [0, height − 1).
bool SampleRgbAt(const Photo& p, double x, double y, ChannelRgb* out) {
  if (!(x >= 0 && y >= 0 && x < p.width - 1 && y < p.height - 1)) return false;
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const double fx = x - x0, fy = y - y0;
  for (int c = 0; c < 3; ++c) {
    const double top = p.Sample(x0, y0, c) * (1 - fx) + p.Sample(x0 + 1, y0, c) * fx;
    const double bottom = p.Sample(x0, y0 + 1, c) * (1 - fx) + p.Sample(x0 + 1, y0 + 1, c) * fx;
    (*out)[c] = static_cast<float>(top * (1 - fy) + bottom * fy);
  }
  return true;
}

float GreyOf(const ChannelRgb& v, const ChannelWeights& w) {
  const float m = w.less_min ? std::min({v[0], v[1], v[2]}) : 0.0f;
  return w.red * (v[0] - m) + w.green * (v[1] - m) + w.blue * (v[2] - m);
}

// The median of `v` (reorders it); `empty` when there is none.
double MedianOr(std::vector<float>& v, double empty) {
  if (v.empty()) return empty;
  auto mid = v.begin() + v.size() / 2;
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

struct ColourSample {
  ChannelRgb before, after;
};

// The per-channel median colour of `samples` (`of` picks the colour of each).
template <typename Of>
ChannelRgb MedianColour(const std::vector<ColourSample>& samples, Of of) {
  ChannelRgb m{0, 0, 0};
  std::vector<float> v;
  for (int c = 0; c < 3; ++c) {
    v.clear();
    for (const ColourSample& s : samples) v.push_back(of(s)[c]);
    m[c] = static_cast<float>(MedianOr(v, 0));
  }
  return m;
}

// How far a pixel half `ink`, half `bare` reads from `bare` towards `ink` in the form `w`, as a
// share of the whole way: 0.5 in a plain mix of the channels; more in a form less min(R, G, B)
// when the ink's smallest channel is another than the bare surface's. 0.5 when the form does
// not darken the ink (then it judges no ink, far or near).
double MixShare(const ChannelRgb& ink, const ChannelRgb& bare, const ChannelWeights& w) {
  const ChannelRgb mix{(ink[0] + bare[0]) / 2, (ink[1] + bare[1]) / 2, (ink[2] + bare[2]) / 2};
  const double way = GreyOf(bare, w) - GreyOf(ink, w);
  if (!(way > 1e-3)) return 0.5;
  return (GreyOf(bare, w) - GreyOf(mix, w)) / way;
}

}  // namespace

std::vector<InkChannel> InkChannels() {
  return {{"luma", {0.299f, 0.587f, 0.114f, false}},
          {"luma-min", {0.299f, 0.587f, 0.114f, true}},
          {"red", {1, 0, 0, false}},
          {"green", {0, 1, 0, false}},
          {"blue", {0, 0, 1, false}},
          {"red-min", {1, 0, 0, true}},
          {"green-min", {0, 1, 0, true}},
          {"blue-min", {0, 0, 1, true}}};
}

absl::Status InkChannelOptions::Validate() const {
  if (!(keep_ratio > 0 && keep_ratio <= max_ratio && max_ratio < 1)) {
    return absl::InvalidArgumentError(absl::StrCat("keep_ratio ", keep_ratio, " and max_ratio ",
                                                   max_ratio, " must be 0 < keep ≤ max < 1"));
  }
  if (!(min_relative_change > 0 && min_relative_change < 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("min_relative_change ", min_relative_change, " not in (0, 1)"));
  }
  if (!(specular_free_gain > 0 && specular_free_gain <= 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("specular_free_gain ", specular_free_gain, " not in (0, 1]"));
  }
  if (!(noise_factor >= 0 && noise_factor <= 100)) {
    return absl::InvalidArgumentError(
        absl::StrCat("noise_factor ", noise_factor, " not in [0, 100]"));
  }
  if (!(min_changed_share >= 0 && min_changed_share < 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("min_changed_share ", min_changed_share, " not in [0, 1)"));
  }
  if (!(min_darkening_ratio > max_ratio && min_darkening_ratio <= 10)) {
    return absl::InvalidArgumentError(absl::StrCat("min_darkening_ratio ", min_darkening_ratio,
                                                   " not in (max_ratio = ", max_ratio, ", 10]"));
  }
  if (!(max_mix_share >= 0.5 && max_mix_share <= 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("max_mix_share ", max_mix_share, " not in [0.5, 1]"));
  }
  if (!(min_refused_share >= 0 && min_refused_share <= 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("min_refused_share ", min_refused_share, " not in [0, 1]"));
  }
  return absl::OkStatus();
}

absl::StatusOr<InkChannelChoice> ChooseInkChannel(const Photo& before, const Photo& after,
                                                  const Registration& registration,
                                                  const GrooveSegmentation& grooves,
                                                  const Mask& roi, const InkChannel& preferred,
                                                  const InkChannelOptions& o) {
  if (absl::Status s = o.Validate(); !s.ok()) return s;
  if (before.channels != 3 || after.channels != 3) {
    return absl::InvalidArgumentError("choosing an ink channel needs two colour photos");
  }
  const PixelBox& box = grooves.box;
  if (roi.width != before.width || roi.height != before.height ||
      grooves.mask.width != before.width || grooves.mask.height != before.height ||
      grooves.fraction.width != box.width || grooves.fraction.height != box.height || box.x0 < 0 ||
      box.y0 < 0 || box.x0 + box.width > before.width || box.y0 + box.height > before.height) {
    return absl::InvalidArgumentError("the grooves or the inspected disc are of another image");
  }
  InkChannelChoice out;
  out.channel = preferred;
  const std::vector<InkChannel> channels = InkChannels();
  out.ratios.assign(channels.size(), 1.0);
  // Samples of the groove interior and of the panels (away from the groove edges' band), with
  // the after image's colour where the registration sends them.
  const int step = std::max(1, static_cast<int>(std::lround(grooves.width_px / 5)));
  std::vector<ColourSample> groove, panel;
  for (int y = 0; y < box.height; y += step) {
    for (int x = (y / step) % 2 * (step / 2); x < box.width; x += step) {
      const int ix = x + box.x0, iy = y + box.y0;
      if (!roi.at(ix, iy)) continue;
      const float f = grooves.fraction.at(x, y);
      const bool in_groove = f >= 0.999f && grooves.mask.at(ix, iy);
      if (!in_groove && (f != 0.0f || grooves.mask.at(ix, iy))) continue;
      const Eigen::Vector3d q = registration.H_after_before * Eigen::Vector3d(ix, iy, 1);
      ColourSample s;
      if (!(q.z() > 1e-9) || !SampleRgbAt(after, q.x() / q.z(), q.y() / q.z(), &s.after)) continue;
      for (int c = 0; c < 3; ++c) s.before[c] = static_cast<float>(before.Sample(ix, iy, c));
      (in_groove ? groove : panel).push_back(s);
    }
  }
  out.groove_samples = static_cast<int>(groove.size());
  if (groove.size() < 30 || panel.size() < 30) return out;
  // Each channel's exposure gain: the panels' median after / before.
  ChannelRgb gain;
  for (int c = 0; c < 3; ++c) {
    std::vector<float> q;
    for (const ColourSample& s : panel) {
      if (s.before[c] > 0.02f) q.push_back(s.after[c] / s.before[c]);
    }
    gain[c] = static_cast<float>(std::clamp(MedianOr(q, 1.0), 0.2, 5.0));
  }
  auto matched = [&](const ColourSample& s) {
    return ChannelRgb{s.after[0] / gain[0], s.after[1] / gain[1], s.after[2] / gain[2]};
  };
  // The colour change relative to the before level.
  auto relative_change = [&](const ColourSample& s) {
    const ChannelRgb a = matched(s);
    double d2 = 0, n2 = 0;
    for (int c = 0; c < 3; ++c) {
      d2 += (a[c] - s.before[c]) * (a[c] - s.before[c]);
      n2 += s.before[c] * s.before[c];
    }
    return static_cast<float>(std::sqrt(d2 / std::max(n2, 1e-6)));
  };
  std::vector<float> noise;
  for (const ColourSample& s : panel) noise.push_back(relative_change(s));
  const double noise_median = MedianOr(noise, 0);
  for (float& v : noise) v = static_cast<float>(std::abs(v - noise_median));
  const double noise_mad = 1.4826 * MedianOr(noise, 0);
  const double threshold =
      std::max(o.min_relative_change, o.noise_factor * (noise_median + 6 * noise_mad));
  std::vector<ColourSample> changed;
  for (const ColourSample& s : groove) {
    if (relative_change(s) > threshold) changed.push_back(s);
  }
  out.changed_samples = static_cast<int>(changed.size());
  if (changed.size() < std::max<double>(30, o.min_changed_share * groove.size())) return out;
  out.ink_seen = true;
  // The chosen form must place the ink's edge: a pixel part ink, part bare groove or panel has to
  // read no nearer the ink than its share of ink (less min(R, G, B), a pink ink whose smallest
  // channel is green on a brown ball whose is blue reads a half-inked pixel as fully inked, and
  // the judged ink grows a pixel past every groove edge: 17.7 % overflow read for none).
  auto checked_mixing = [&]() -> absl::StatusOr<InkChannelChoice> {
    const ChannelWeights& w = out.channel.weights;
    if (!w.less_min) return out;  // a plain mix of the channels reads a half-inked pixel half way
    const ChannelRgb ink_colour =
        MedianColour(changed, [&](const ColourSample& s) { return matched(s); });
    const ChannelRgb groove_colour =
        MedianColour(groove, [](const ColourSample& s) { return s.before; });
    const ChannelRgb panel_colour =
        MedianColour(panel, [](const ColourSample& s) { return s.before; });
    out.mix_share =
        std::max(MixShare(ink_colour, groove_colour, w), MixShare(ink_colour, panel_colour, w));
    if (o.max_mix_share < 1 && out.mix_share > o.max_mix_share) {
      return Refuse(
          Refusal::kInkEdgeUnresolved,
          absl::StrFormat(
              "the ink (RGB %.2f %.2f %.2f on grooves of %.2f %.2f %.2f, panels of %.2f %.2f "
              "%.2f) darkens the grooves only in %s, where a pixel half ink, half groove or "
              "panel reads %.0f %% of the way to the ink (at most %.0f %%): the ink's edge "
              "cannot be placed, and the coverage and overflow along it cannot be measured",
              ink_colour[0], ink_colour[1], ink_colour[2], groove_colour[0], groove_colour[1],
              groove_colour[2], panel_colour[0], panel_colour[1], panel_colour[2], out.channel.name,
              100 * out.mix_share, 100 * o.max_mix_share));
    }
    return out;
  };
  // Each form's ratio, where its grooves are darker than its panels (SegmentGrooves needs that)
  // and not ≈ 0.
  // best: of all forms; best_linear: of those without less_min (a pixel half ink, half groove
  // or panel is half way between the two there, while less its minimum it can be much nearer
  // the ink when the ink's smallest channel is another one: the ink would grow at its edges).
  int best = -1, best_linear = -1, preferred_index = -1;
  for (std::size_t k = 0; k < channels.size(); ++k) {
    const ChannelWeights& w = channels[k].weights;
    if (channels[k].name == preferred.name) preferred_index = static_cast<int>(k);
    std::vector<float> g, p, q;
    for (const ColourSample& s : groove) g.push_back(GreyOf(s.before, w));
    for (const ColourSample& s : panel) p.push_back(GreyOf(s.before, w));
    const double groove_level = MedianOr(g, 0), panel_level = MedianOr(p, 0);
    if (!(groove_level > 0.02 && groove_level < 0.8 * panel_level)) continue;
    for (const ColourSample& s : changed) {
      const float b = GreyOf(s.before, w);
      if (b > 0.25 * groove_level) q.push_back(GreyOf(matched(s), w) / b);
    }
    if (q.size() < changed.size() / 2) continue;
    out.ratios[k] = MedianOr(q, 1.0);
    if (best < 0 || out.ratios[k] < out.ratios[best]) best = static_cast<int>(k);
    if (!w.less_min && (best_linear < 0 || out.ratios[k] < out.ratios[best_linear])) {
      best_linear = static_cast<int>(k);
    }
  }
  if (preferred_index >= 0 && out.ratios[preferred_index] <= o.keep_ratio) {
    out.ratio = out.ratios[preferred_index];
    // The specular-free luma is noisier than the luma and, in a JPEG, only as sharp as its
    // chroma (half the resolution): 68 % coverage instead of 80 % on JPEG + blur. Taken only
    // where it darkens the ink clearly more (a neutral ink's highlight).
    const int luma = 0;  // InkChannels() order
    if (channels[preferred_index].weights.less_min && out.ratios[luma] <= o.keep_ratio &&
        out.ratios[preferred_index] > o.specular_free_gain * out.ratios[luma]) {
      out.channel = channels[luma];
      out.ratio = out.ratios[luma];
    }
    return checked_mixing();
  }
  if (best_linear >= 0 && out.ratios[best_linear] <= o.keep_ratio) best = best_linear;
  if (best < 0 || out.ratios[best] > o.max_ratio) {
    const double darkest = best < 0 ? 1.0 : out.ratios[best];
    if (changed.size() < o.min_refused_share * groove.size() || darkest > o.min_darkening_ratio) {
      // Too little changed, or nothing darkened, to say an ink is there but unseen: judged as
      // it is.
      out.ratio = out.ratios[preferred_index >= 0 ? preferred_index : 0];
      return out;  // no ink colour to check the mixing with
    }
    std::vector<std::string> each;
    for (std::size_t k = 0; k < channels.size(); ++k) {
      each.push_back(absl::StrFormat("%s %.2f", channels[k].name, out.ratios[k]));
    }
    return Refuse(
        Refusal::kLowContrast,
        absl::StrFormat("the ink changes the colour of %d of %d groove samples but "
                        "darkens them to no less than %.2f of their level in any grey "
                        "form (%s; need ≤ %.2f): ink and groove cannot be told apart",
                        out.changed_samples, out.groove_samples, best < 0 ? 1.0 : out.ratios[best],
                        absl::StrJoin(each, ", "), o.max_ratio));
  }
  out.channel = channels[best];
  out.ratio = out.ratios[best];
  return checked_mixing();
}

}  // namespace inkcell::inspection
