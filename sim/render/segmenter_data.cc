#include "sim/render/segmenter_data.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/file_util.h"
#include "common/random.h"
#include "services/inspection/core/onnx_window.h"
#include "sim/render/looks.h"
#include "sim/render/renderer.h"

namespace inkcell::render {
namespace {

// A .npy (format 1.0) header for a C-ordered uint8 array of `shape`.
std::string NpyHeader(const std::vector<std::size_t>& shape) {
  std::string dims;
  for (std::size_t d : shape) absl::StrAppend(&dims, d, ", ");
  std::string dict =
      absl::StrCat("{'descr': '|u1', 'fortran_order': False, 'shape': (", dims, "), }");
  const std::size_t total = 10 + dict.size() + 1;
  dict.append((64 - total % 64) % 64, ' ');
  dict.push_back('\n');
  std::string h = "\x93NUMPY";
  h.push_back(1);
  h.push_back(0);
  h.push_back(static_cast<char>(dict.size() & 0xff));
  h.push_back(static_cast<char>(dict.size() >> 8));
  return h + dict;
}

void AppendBytes(std::string* out, const std::vector<float>& v) {
  for (float f : v) {
    out->push_back(static_cast<char>(std::clamp(std::lround(f * 255.0f), 0L, 255L)));
  }
}

}  // namespace

absl::Status DatasetOptions::Validate() const {
  if (count < 1 || count > 100000) {
    return absl::InvalidArgumentError(absl::StrCat("dataset count ", count, " not in [1, 100000]"));
  }
  if (pixels < 16 || pixels > 1024) {
    return absl::InvalidArgumentError(
        absl::StrCat("dataset pixels ", pixels, " not in [16, 1024]"));
  }
  return absl::OkStatus();
}

absl::Status WriteSegmenterDataset(const std::string& prefix, const DatasetOptions& o) {
  if (absl::Status s = o.Validate(); !s.ok()) return s;
  const std::size_t P = static_cast<std::size_t>(o.pixels);
  std::string x = NpyHeader({static_cast<std::size_t>(o.count), 3, P, P});
  std::string y = NpyHeader({static_cast<std::size_t>(o.count), 2, P, P});
  const sim::GroovePattern patterns[] = {sim::GroovePattern::kPaper,
                                         sim::GroovePattern::kEightPanel,
                                         sim::GroovePattern::kTwelvePanel};
  for (int i = 0; i < o.count; ++i) {
    const std::uint64_t seed = o.first_seed + static_cast<std::uint64_t>(i);
    Rng rng(seed, 5);
    BallModel ball =
        BallFromPattern(patterns[rng.Index(3)], rng.Uniform(105, 120), rng.Uniform(5.0, 7.0));
    PairOptions base;
    base.camera.width = static_cast<int>(rng.Uniform(360, 560));
    base.camera.height = static_cast<int>(base.camera.width * rng.Uniform(0.7, 0.8));
    base.camera.ball_fraction = rng.Uniform(0.6, 0.88);
    base.camera.view_dir_B = rng.UnitVector();
    if (std::abs(base.camera.view_dir_B.z()) > 0.95) base.camera.up_B = Eigen::Vector3d::UnitX();
    base.look.supersample = rng.Uniform() < 0.5 ? 1 : 2;
    base.seed = seed;
    PairOptions opt = WithRandomLook(seed * 7919 + 3, base, ball.radius_mm);
    opt.ink.pen_width_mm = rng.Uniform(2.0, 7.0);
    opt.ink.wick_into_groove = rng.Uniform() < 0.6;
    InkPath path = PathFromCircles(ball);
    if (rng.Uniform() < 0.7) OffsetPath(&path, ball.radius_mm, rng.Uniform(-3.5, 3.5));
    if (rng.Uniform() < 0.5) MissStretch(&path, rng.Uniform(0, 400), rng.Uniform(20, 300));
    const bool inked = rng.Uniform() < 0.75;
    LookOptions look = opt.look;
    if (inked) {  // an after image: its exposure and light change
      look.light *= opt.after_brightness;
      look.sensor.exposure *= opt.after_exposure;
    }
    if (absl::Status s = opt.Validate(); !s.ok()) return s;
    const Camera cam = MakeCamera(opt.camera, ball.radius_mm);
    absl::StatusOr<RenderedView> v =
        RenderView(ball, cam, inked ? &path : nullptr, opt.ink, look, seed, inked ? 1 : 0, true);
    if (!v.ok()) return v.status();
    // The window the inspection would use: the true disc, with the outline fit's error.
    double sx = 0, sy = 0, n = 0;
    for (int yy = 0; yy < v->silhouette.height; ++yy)
      for (int xx = 0; xx < v->silhouette.width; ++xx)
        if (v->silhouette.at(xx, yy)) {
          sx += xx;
          sy += yy;
          n += 1;
        }
    if (n == 0) return absl::InternalError(absl::StrCat("sample ", seed, ": no ball in view"));
    const double r = std::sqrt(n / std::numbers::pi);
    const inspection::BallWindow w = inspection::WindowAroundBall(
        sx / n + rng.Uniform(-0.01, 0.01) * r, sy / n + rng.Uniform(-0.01, 0.01) * r,
        r * rng.Uniform(0.985, 1.015), o.pixels);
    AppendBytes(&x, inspection::WindowInput(v->image, w));
    AppendBytes(&y, inspection::WindowFraction(v->groove, w));
    AppendBytes(&y, inspection::WindowFraction(v->ink, w));
  }
  if (absl::Status s = WriteFileAtomic(prefix + ".x.npy", x); !s.ok()) return s;
  return WriteFileAtomic(prefix + ".y.npy", y);
}

}  // namespace inkcell::render
