#include "sim/render/looks.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/random.h"

namespace inkcell::render {
namespace {

const Eigen::Vector3d kOrange(0.80, 0.40, 0.16), kOrangeGroove(0.30, 0.15, 0.07);
const Eigen::Vector3d kBrown(0.45, 0.24, 0.12), kBrownGroove(0.16, 0.09, 0.05);
const Eigen::Vector3d kBlackInk(0.035, 0.035, 0.04), kWhiteInk(0.92, 0.92, 0.90);

}  // namespace

std::vector<std::string> LookNames() {
  return {"studio",       "light",      "grey-textured", "gradient", "holder",
          "brown",        "two-colour", "white-ink",     "blue-ink", "ring-light",
          "three-lights", "jpeg-blur",  "soft-edge",     "reseat"};
}

absl::StatusOr<PairOptions> WithLook(absl::string_view name, const PairOptions& base, double R) {
  PairOptions o = base;
  LookOptions& l = o.look;
  if (name == "studio") {
  } else if (name == "light") {  // a white backdrop, the common inspection setup
    l.background_rgb = Eigen::Vector3d(0.92, 0.92, 0.92);
  } else if (name == "grey-textured") {
    l.backdrop = Backdrop::kTextured;
    l.background_rgb = Eigen::Vector3d(0.35, 0.35, 0.37);
    l.background2_rgb = Eigen::Vector3d(0.60, 0.58, 0.55);
  } else if (name == "gradient") {
    l.backdrop = Backdrop::kGradient;
    l.background_rgb = Eigen::Vector3d(0.85, 0.85, 0.88);
    l.background2_rgb = Eigen::Vector3d(0.10, 0.10, 0.12);
  } else if (name == "holder") {
    l.background_rgb = Eigen::Vector3d(0.70, 0.70, 0.72);
    l.holder = HolderInFront(MakeCamera(o.camera, R), R, 0.35, 0.55, 0.16);
  } else if (name == "brown") {
    l.panel_rgb = kBrown;
    l.groove_rgb = kBrownGroove;
  } else if (name == "two-colour") {
    l.two_colour = true;
    l.background_rgb = Eigen::Vector3d(0.5, 0.5, 0.5);
  } else if (name == "white-ink") {
    l.ink_rgb = kWhiteInk;
    l.ink_gloss = 0.5;
  } else if (name == "blue-ink") {  // coloured and matte
    l.ink_rgb = Eigen::Vector3d(0.08, 0.18, 0.65);
    l.ink_gloss = 0.2;
  } else if (name == "ring-light") {
    l.light_dir_C = Eigen::Vector3d(0, 0, -1);
    l.light = 0.5;
    l.ring_light = 1.0;
    l.specular = 0.15;
  } else if (name == "three-lights") {
    l.light = 0.7;
    l.extra_lights = {ExtraLight{Eigen::Vector3d(0.7, -0.2, -1.0), 0.6},
                      ExtraLight{Eigen::Vector3d(0.0, 0.8, -0.6), 0.4}};
    l.specular = 0.2;
  } else if (name == "jpeg-blur") {
    l.sensor.jpeg_quality = 80;
    l.sensor.defocus_sigma_px = 0.7;
    l.sensor.motion_blur_px = 1.5;
    l.sensor.motion_blur_deg = 30;
    l.sensor.vignetting = 0.3;
    l.noise_sigma = 0.01;
  } else if (name == "soft-edge") {
    l.groove_edge_soft_mm = 1.2;
  } else if (name == "reseat") {
    o.after_reseat_deg = 0.3;
    o.after_exposure = 1.15;
  } else {
    return absl::InvalidArgumentError(
        absl::StrCat("unknown look '", name, "' (known: ", absl::StrJoin(LookNames(), ", "), ")"));
  }
  return o;
}

PairOptions WithRandomLook(std::uint64_t look_seed, const PairOptions& base, double R) {
  Rng rng(look_seed, 77);
  PairOptions o = base;
  LookOptions& l = o.look;
  auto jitter = [&](const Eigen::Vector3d& c, double rel) {
    Eigen::Vector3d v;
    for (int i = 0; i < 3; ++i)
      v[i] = std::clamp(c[i] * (1 + rel * (2 * rng.Uniform() - 1)), 0.0, 1.0);
    return v;
  };
  auto grey = [&](double lo, double hi) {
    const double g = rng.Uniform(lo, hi);
    return jitter(Eigen::Vector3d(g, g, g), 0.05);
  };
  // Backdrop: either polarity, uniform, gradient or textured.
  const bool light_backdrop = rng.Uniform() < 0.5;
  l.background_rgb = light_backdrop ? grey(0.6, 0.97) : grey(0.0, 0.3);
  l.background2_rgb = grey(0.0, 0.97);
  const double kind = rng.Uniform();
  l.backdrop = kind < 0.5    ? Backdrop::kUniform
               : kind < 0.75 ? Backdrop::kGradient
                             : Backdrop::kTextured;
  l.backdrop_wave_px = rng.Uniform(15, 120);
  // Ball: orange or brown, sometimes two colours.
  const double ball_kind = rng.Uniform();
  const Eigen::Vector3d panel = ball_kind < 0.6 ? kOrange : kBrown;
  const Eigen::Vector3d groove = ball_kind < 0.6 ? kOrangeGroove : kBrownGroove;
  const double shade = rng.Uniform(0.8, 1.15);
  l.panel_rgb = jitter(panel * shade, 0.1);
  l.groove_rgb = jitter(groove * rng.Uniform(0.7, 1.3), 0.1);
  l.two_colour = rng.Uniform() < 0.2;
  l.panel2_rgb = rng.Uniform() < 0.5 ? grey(0.7, 0.9) : jitter(Eigen::Vector3d(0.2, 0.3, 0.6), 0.2);
  l.pebble_contrast = rng.Uniform(0.05, 0.2);
  l.pebble_size_mm = rng.Uniform(1.5, 4.0);
  l.groove_edge_soft_mm = rng.Uniform() < 0.5 ? 0.0 : rng.Uniform(0.3, 1.5);
  // Ink: black, white or a colour; glossy or matte.
  const double ink_kind = rng.Uniform();
  l.ink_rgb = ink_kind < 0.55 ? jitter(kBlackInk, 0.5)
              : ink_kind < 0.75
                  ? jitter(kWhiteInk, 0.05)
                  : jitter(Eigen::Vector3d(rng.Uniform(0.05, 0.8), rng.Uniform(0.05, 0.5),
                                           rng.Uniform(0.1, 0.8)),
                           0.1);
  l.ink_gloss = rng.Uniform() < 0.5 ? rng.Uniform(0.1, 0.8) : rng.Uniform(1.5, 4.0);
  // Light: one to three lights, sometimes a ring light.
  l.light_dir_C = Eigen::Vector3d(rng.Uniform(-0.8, 0.8), rng.Uniform(-0.8, 0.8), -1.0);
  l.light = rng.Uniform(0.7, 1.2);
  l.ambient = rng.Uniform(0.15, 0.45);
  l.extra_lights.clear();
  const int extra = static_cast<int>(rng.Index(3));
  for (int i = 0; i < extra; ++i) {
    l.extra_lights.push_back(
        ExtraLight{Eigen::Vector3d(rng.Uniform(-1, 1), rng.Uniform(-1, 1), -rng.Uniform(0.3, 1.0)),
                   rng.Uniform(0.2, 0.7)});
  }
  l.ring_light = rng.Uniform() < 0.25 ? rng.Uniform(0.3, 1.0) : 0.0;
  l.specular = rng.Uniform(0.02, 0.25);
  l.shininess = rng.Uniform(15, 80);
  // A holder in view, now and then.
  l.holder.enabled = false;
  if (rng.Uniform() < 0.25) {
    l.holder = HolderInFront(MakeCamera(o.camera, R), R, rng.Uniform(-0.6, 0.6),
                             rng.Uniform(0.45, 0.8), rng.Uniform(0.1, 0.2));
    l.holder.rgb = grey(0.1, 0.8);
  }
  // Sensor.
  l.noise_sigma = rng.Uniform(0.002, 0.015);
  l.sensor.vignetting = rng.Uniform(0, 0.4);
  l.sensor.defocus_sigma_px = rng.Uniform() < 0.5 ? rng.Uniform(0.0, 0.9) : 0.0;
  l.sensor.motion_blur_px = rng.Uniform() < 0.3 ? rng.Uniform(0.5, 2.0) : 0.0;
  l.sensor.motion_blur_deg = rng.Uniform(0, 180);
  l.sensor.exposure = rng.Uniform(0.85, 1.15);
  l.sensor.jpeg_quality =
      l.bit_depth == 8 && rng.Uniform() < 0.4 ? static_cast<int>(rng.Uniform(70, 95)) : 0;
  // The after image: exposure and light change, the ball re-seated a little.
  o.after_exposure = rng.Uniform(0.85, 1.2);
  o.after_brightness = rng.Uniform(0.9, 1.1);
  o.after_reseat_deg = rng.Uniform() < 0.5 ? rng.Uniform(-0.4, 0.4) : 0.0;
  o.after_reseat_axis_B = rng.UnitVector();
  return o;
}

}  // namespace inkcell::render
