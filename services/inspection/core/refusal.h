// Refusals: the inspection's answer when it cannot judge a pair (it never guesses a number for
// one). A refusal is a FAILED_PRECONDITION status whose message starts with
// "refused (<code>): " and which carries the code as a payload, so callers can tell the reasons
// apart without parsing prose; the CLI exits 3 on one, the service returns it as is.
//
//   return Refuse(Refusal::kBallNotFound, "the outline is visible on 12 % of the circle");
//   if (std::optional<Refusal> why = RefusalOf(status)) ...  // kBallNotFound
#pragma once

#include <optional>
#include <string>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"

namespace inkcell::inspection {

enum class Refusal {
  kBallNotFound,      ///< no ball-sized circular outline in the before image
  kBallOutOfView,     ///< the inspected disc leaves the image
  kTooLittleOverlap,  ///< the registered after image covers too little of the inspected disc
  kExposure,          ///< the ball is clipped or too dark in one of the images
  kTooBlurred,        ///< the outline is too soft for edges a groove width apart
  kNotRegistered,     ///< no consistent motion maps the after image onto the before image
  kDifferentBall,     ///< the after image shows another ball (size, or panels that changed)
  kLowContrast,       ///< the change from before to after cannot tell ink from groove
  /// The grooves found are not as wide as the recipe's: their physical edge is not where they
  /// turn dark (soft, rounded edges) or panels were taken for groove.
  kGrooveWidth,
  /// The ink darkens the groove edges less than their centres: it leaves a bare strip along
  /// them narrower than a pixel (ink narrower than the groove), which cannot be measured; or
  /// the only grey form the ink darkens the grooves in reads a pixel half ink, half bare as
  /// (nearly) full ink, so the ink's edge cannot be placed (ink_channel.h).
  kInkEdgeUnresolved,
  /// The scan's grooves, projected through the camera model, do not match the grooves in the
  /// image (groove_model.h): another ball's, or a wrong camera model or pose.
  kGrooveModel,
};

/// "ball_not_found", "ball_out_of_view", "too_little_overlap", "exposure", "too_blurred",
/// "not_registered", "different_ball", "low_contrast", "groove_width",
/// "ink_edge_unresolved", "groove_model".
std::string RefusalCode(Refusal refusal);

/// FAILED_PRECONDITION "refused (<code>): <why>" with the code as payload.
absl::Status Refuse(Refusal refusal, absl::string_view why);

/// The refusal a status carries, if any.
std::optional<Refusal> RefusalOf(const absl::Status& status);

}  // namespace inkcell::inspection
