// Which grey form of the photos the classical ink segmentation judges (segmentation.h judges one
// grey level): the one in which the ink darkens the grooves most. The luma less its neutral part
// (SpecularFreeGrey) suits a black or white ink, but a blue ink on an orange ball's brown groove
// reads 0.124 there against the bare groove's 0.116: no change to judge. The ink is found by the
// change of colour instead (the after pixel's distance from the before pixel in RGB, after each
// channel's exposure gain), and each candidate form (the luma and each channel, plain or less
// min(R, G, B)) is scored by how much darker it makes those grooves (the median after / before
// ratio there; in the red channel the blue ink is ≈ 0.3 of the groove).
//
//   absl::StatusOr<InkChannelChoice> c =
//       ChooseInkChannel(before, after, registration, grooves, ball.roi, preferred, {});
//   if (!c.ok()) ...  // refused (low_contrast): the ink changes the grooves' colour, not darkens
//   GreyImage b = WeightedGrey(before, &box, c->channel.weights);
//
// Pixel coordinates are the before image's (image.h); photos are scaled to [0, 1].
#pragma once

#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "services/inspection/core/image.h"
#include "services/inspection/core/registration.h"
#include "services/inspection/core/segmentation.h"

namespace inkcell::inspection {

struct InkChannel {
  std::string name;  ///< see InkChannels()
  ChannelWeights weights;
};

/// The candidates, in that order: "luma" ({0.299, 0.587, 0.114}), "luma-min" (SpecularFreeGrey),
/// "red", "green", "blue", "red-min", "green-min", "blue-min".
std::vector<InkChannel> InkChannels();

struct InkChannelOptions {
  /// The preferred form stays while the ink brings the grooves to at most this share of their
  /// level in it (the ink segmentation's surely-inked ratio is 0.45).
  double keep_ratio = 0.4;
  /// A preferred form less min(R, G, B) gives way to the luma (sharper in a JPEG, less noisy)
  /// when the luma is within keep_ratio and the preferred form's ratio is not below this share
  /// of the luma's (a black ink: 0.03 against 0.22 in the luma; with JPEG chroma 0.29 against
  /// 0.30).
  double specular_free_gain = 0.5;
  /// Refused (low_contrast) when in no form the ink brings the grooves below this share.
  double max_ratio = 0.6;
  /// A groove pixel is changed when its colour moved by more than this share of its level and
  /// more than `noise_factor` × the panels' median relative change plus 6 MADs.
  double min_relative_change = 0.15;
  double noise_factor = 1.0;
  /// Fewer changed groove samples than this share of them (and than 30): no ink to judge by.
  double min_changed_share = 0.01;
  /// Refused (low_contrast) only when at least this share of the groove samples changed: a ball
  /// whose inking stopped early (or never began) changes a few percent of them by noise and
  /// stray ink, and is judged as it is, in the preferred form, where its coverage says it is
  /// not inked (an execution cut off by a crash changed 2.4-2.8 %).
  double min_refused_share = 0.10;
  /// Nor when no form darkens the changed samples below this: grooves that only brightened
  /// (a tone or exposure change the panels' gain does not undo; 1.19-1.48 with no ink at all)
  /// are not an ink too faint to see.
  double min_darkening_ratio = 0.9;
  /// Refused (ink_edge_unresolved) when in the chosen form a pixel half ink, half bare groove or
  /// panel reads more than this share of the way to the ink (a plain mix of the channels: 0.5;
  /// a form less min(R, G, B) more when the ink's smallest channel is another than the bare
  /// surface's): the judged ink would grow past the groove edges. 1: no check.
  double max_mix_share = 0.75;
  absl::Status Validate() const;
};

struct InkChannelChoice {
  InkChannel channel;
  bool ink_seen = false;  ///< enough groove pixels changed colour to score the forms
  double ratio = 1;       ///< the chosen form's median after / before on them (1: unscored)
  /// Every candidate's ratio, in InkChannels() order (1 where it could not be scored: a form in
  /// which the grooves are not darker than the panels, or ≈ 0).
  std::vector<double> ratios;
  int groove_samples = 0, changed_samples = 0;
  /// The chosen form's worst MixShare: how far a pixel half ink, half groove (or panel) reads
  /// towards the ink (0.5 in a plain form; InkChannelOptions::max_mix_share). 0.5 unmeasured.
  double mix_share = 0.5;
};

/// Chooses the form for the pair: `preferred` (or the luma, see specular_free_gain) unless the
/// ink is seen and darkens the grooves less than keep_ratio in it; then the plain channel or luma
/// that darkens them most if that is within keep_ratio (a plain mix of the channels keeps a pixel
/// half inked half way), else the candidate that darkens them most. `grooves` from SegmentGrooves
/// on the before image (any grey form), `roi` the inspected disc. A refusal (kLowContrast) when the
/// ink is seen on at least min_refused_share of the grooves and darkens them below
/// min_darkening_ratio in some form but to no less than max_ratio in any (otherwise the preferred
/// form); kInkEdgeUnresolved when, in the chosen form, a pixel half ink, half bare reads more
/// than max_mix_share of the way to the ink; INVALID_ARGUMENT for
/// bad options, grey photos or masks of another size.
absl::StatusOr<InkChannelChoice> ChooseInkChannel(const Photo& before, const Photo& after,
                                                  const Registration& registration,
                                                  const GrooveSegmentation& grooves,
                                                  const Mask& roi, const InkChannel& preferred,
                                                  const InkChannelOptions& options);

}  // namespace inkcell::inspection
