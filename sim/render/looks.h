// Looks of an inspection station for the renderer (renderer.h): named setups a user would try
// (a white backdrop and an orange ball, a textured cloth, a holder in view, white or coloured
// ink, a ring light, JPEG and blur ...) and domain-randomised looks for training and held-out
// evaluation of the segmenter. A look changes only the look, the sensor and the after image's
// exposure and seating; the ball, the camera's size and the ink path stay the caller's.
//
//   PairOptions o;                                  // size, seed, ink as wanted
//   absl::StatusOr<PairOptions> light = WithLook("light", o, ball.radius_mm);
//   PairOptions random = WithRandomLook(/*look_seed=*/7, o, ball.radius_mm);
//
// Same arguments ⇒ same options.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "sim/render/renderer.h"

namespace inkcell::render {

/// The names WithLook knows, in a fixed order (the first is the renderer's default look).
std::vector<std::string> LookNames();

/// `base` with the named look. INVALID_ARGUMENT for an unknown name (listing the known ones).
absl::StatusOr<PairOptions> WithLook(absl::string_view name, const PairOptions& base,
                                     double ball_radius_mm);

/// `base` with a look drawn at random from the station's range (backdrop polarity and kind,
/// ball and ink colours, lights, holder, blur, noise, JPEG, exposure change, a re-seat of up to
/// 0.4°), from `look_seed` alone.
PairOptions WithRandomLook(std::uint64_t look_seed, const PairOptions& base, double ball_radius_mm);

}  // namespace inkcell::render
