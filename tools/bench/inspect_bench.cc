// inspect_bench: inspection time for a 2592 × 1944 pair (the paper's camera), single thread.
// Renders one pair (perfect path, after image shifted 20 px, rotated 2°, 20 % brighter), then
// runs the inspection stage N times and prints the first (cold) run and the median of the others
// (warm) per step, the accuracy vs truth, and the image codecs' times beside OpenCV's imgcodecs
// (which only this benchmark and image_codecs_test link).
//
// Like the CLI, the benchmark re-executes itself with GLIBC_TUNABLES=glibc.malloc.hugetlb=1 and
// keeps freed memory in the process (common/allocator_tuning.h); --plain 1 runs without both.
//
//   inspect_bench [--runs N] [--width W --height H] [--plain 1] [--model PATH]
#include <algorithm>
#include <cstdio>
#include <ctime>
#include <map>
#include <numbers>
#include <string>
#include <vector>

#include "absl/flags/flag.h"
#include "common/allocator_tuning.h"
#include "common/command_line.h"
#include "common/stopwatch.h"
#include "opencv2/core.hpp"
#include "opencv2/imgcodecs.hpp"
#include "opencv2/imgproc.hpp"
#include "services/inspection/core/image_io.h"
#include "services/inspection/core/inspection.h"
#include "sim/render/looks.h"
#include "sim/render/renderer.h"

ABSL_FLAG(std::uint32_t, runs, 5,
          "inspection runs: the first is cold, the median of the rest warm");
ABSL_FLAG(std::uint32_t, width, 2592, "image width, px (64..10000)");
ABSL_FLAG(std::uint32_t, height, 1944, "image height, px (64..10000)");
ABSL_FLAG(std::string, model, INKCELL_SHIPPED_SEGMENTER,
          "ONNX segmenter timed beside the classical path (default: the shipped model); "
          "empty: the classical path only");
ABSL_FLAG(std::string, look, "studio",
          "the renderer's look of the pair (inkcell render --look): e.g. soft-edge, where the "
          "classical path refuses and the scan's grooves judge");
ABSL_FLAG(std::uint32_t, plain, 0,
          "1: run without the huge-page heap and the kept freed memory (0 or 1)");

namespace {

// Encode and decode of one image per format: ours (libpng, libjpeg-turbo, libtiff directly) and
// OpenCV's imgcodecs on the same pixels, median of `runs`, and the file sizes.
void PrintCodecTimes(const inkcell::inspection::Photo& photo, int runs) {
  using namespace inkcell;
  const cv::Mat rgb(photo.height, photo.width, CV_8UC3,
                    const_cast<std::uint8_t*>(photo.data.data()));
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  };
  std::printf("image codecs, %d x %d RGB 8-bit (ms, median of %d; size in KB): ours | OpenCV\n",
              photo.width, photo.height, runs);
  struct Format {
    const char* name;
    const char* ext;
    std::vector<int> params;
  };
  for (const Format& f :
       {Format{"png", ".png", {cv::IMWRITE_PNG_COMPRESSION, 1}},
        Format{"jpg", ".jpg", {cv::IMWRITE_JPEG_QUALITY, 95}}, Format{"tiff", ".tiff", {}}}) {
    std::vector<double> enc, dec, cv_enc, cv_dec;
    std::string ours;
    std::vector<unsigned char> theirs;
    for (int r = 0; r < runs; ++r) {
      auto t = Clock::now();
      absl::StatusOr<std::string> encoded = inspection::EncodePhoto(photo, f.name);
      enc.push_back(MillisecondsSince(t));
      if (!encoded.ok()) {
        std::fprintf(stderr, "encode %s: %s\n", f.name,
                     std::string(encoded.status().message()).c_str());
        return;
      }
      ours = *std::move(encoded);
      t = Clock::now();
      auto back = inspection::DecodePhoto(ours, f.name);
      dec.push_back(MillisecondsSince(t));
      if (!back.ok()) std::fprintf(stderr, "%s\n", std::string(back.status().message()).c_str());
      t = Clock::now();
      cv::imencode(f.ext, bgr, theirs, f.params);
      cv_enc.push_back(MillisecondsSince(t));
      t = Clock::now();
      const cv::Mat m = cv::imdecode(theirs, cv::IMREAD_UNCHANGED);
      cv_dec.push_back(MillisecondsSince(t));
    }
    std::printf("  %-5s encode %6.1f | %6.1f   decode %6.1f | %6.1f   size %6zu | %6zu\n", f.name,
                median(enc), median(cv_enc), median(dec), median(cv_dec), ours.size() / 1024,
                theirs.size() / 1024);
  }
}

}  // namespace

int main(int argc, char** argv) {
  inkcell::CommandLine command_line(
      "inspect_bench",
      "usage: inspect_bench [--runs N] [--width W --height H] [--look NAME] [--plain 1] "
      "[--model PATH]\n\n"
      "Inspection time for a rendered 2592 x 1944 pair on one thread: the first (cold) run and\n"
      "the median of the others (warm) per step, and the accuracy against the truth.\n\n"
      "example:\n  inspect_bench --runs 3\n");
  command_line.TakeFlagsDefinedIn(__FILE__);
  if (std::optional<int> exit = command_line.ParseForMain(argc, argv)) return *exit;
  const int runs = std::max(static_cast<int>(absl::GetFlag(FLAGS_runs)), 1);
  const int width = static_cast<int>(absl::GetFlag(FLAGS_width));
  const int height = static_cast<int>(absl::GetFlag(FLAGS_height));
  const std::uint32_t plain = absl::GetFlag(FLAGS_plain);
  if (width < 64 || width > 10000 || height < 64 || height > 10000 || plain > 1) {
    std::fprintf(stderr,
                 "inspect_bench: --width and --height 64..10000, --plain 0 or 1 (see --help)\n");
    return 2;
  }
  if (plain == 0) inkcell::KeepFreedMemoryInProcess();
  cv::setNumThreads(1);
  using namespace inkcell;
  const render::BallModel ball = render::BallFromPattern(sim::GroovePattern::kPaper);
  render::PairOptions o;
  o.camera.width = width;
  o.camera.height = height;
  o.after_shift_x_px = 20;
  o.after_roll_deg = 2;
  o.after_brightness = 1.2;
  {
    absl::StatusOr<render::PairOptions> with =
        render::WithLook(absl::GetFlag(FLAGS_look), o, ball.radius_mm);
    if (!with.ok()) {
      std::fprintf(stderr, "inspect_bench: %s\n", std::string(with.status().message()).c_str());
      return 2;
    }
    o = *with;
  }
  const auto t0 = Clock::now();
  auto pair = render::RenderPair(ball, render::PathFromCircles(ball), o);
  if (!pair.ok()) {
    std::fprintf(stderr, "render: %s\n", std::string(pair.status().message()).c_str());
    return 1;
  }
  std::printf("rendered %d x %d pair in %.0f ms\n", width, height, MillisecondsSince(t0));
  std::map<std::string, std::vector<double>> steps;
  std::string classical_error;
  const std::string model = absl::GetFlag(FLAGS_model);
  std::vector<std::string> order;
  inspection::InspectionResult last;
  for (int r = 0; r < runs; ++r) {
    timespec c0{}, c1{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c0);
    auto res = inspection::Inspect(pair->before, pair->after, {}, &pair->polar);
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c1);
    if (!res.ok()) {
      classical_error = std::string(res.status().message());
      break;
    }
    for (const auto& [k, v] : res->timings_ms) {
      if (steps[k].empty()) order.push_back(k);
      steps[k].push_back(v);
    }
    // CPU time of this thread (the stage runs on it alone): less disturbed by other processes
    // on a loaded machine than the wall-clock steps.
    if (steps["total CPU"].empty()) order.push_back("total CPU");
    steps["total CPU"].push_back(1e3 * (c1.tv_sec - c0.tv_sec) + 1e-6 * (c1.tv_nsec - c0.tv_nsec));
    last = std::move(*res);
  }
  // The same pair through the ONNX segmenter and through the scan's grooves (the camera's pose
  // given 0.9° and 2.2 mm off, as a calibration would be), after the classical runs (interleaved,
  // each path would run on the other's cache and heap). The model is loaded in each call, as
  // Inspect does.
  struct Path {
    std::string name;
    inspection::InspectionOptions options;
    std::map<std::string, std::vector<double>> steps;
    std::string error;
    double coverage = 0, overflow = 0;
  };
  std::vector<Path> paths;
  if (!model.empty()) {
    Path p{"ONNX segmenter", {}, {}, "", 0, 0};
    p.options.model_path = model;
    paths.push_back(std::move(p));
  }
  {
    Path p{"scan's grooves", {}, {}, "", 0, 0};
    p.options.groove_model = render::GrooveModelOf(ball);
    inspection::CameraModel c = render::CameraModelOf(pair->before_camera);
    c.T_C_B.linear() = Eigen::AngleAxisd(0.9 * std::numbers::pi / 180,
                                         Eigen::Vector3d(0.6, -0.5, 0.62).normalized())
                           .toRotationMatrix() *
                       c.T_C_B.linear();
    c.T_C_B.translation() += Eigen::Vector3d(1.2, -0.8, 1.6);
    p.options.camera = c;
    paths.push_back(std::move(p));
  }
  for (Path& p : paths) {
    for (int r = 0; r < runs && p.error.empty(); ++r) {
      timespec c0{}, c1{};
      clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c0);
      auto res = inspection::Inspect(pair->before, pair->after, p.options, &pair->polar);
      clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c1);
      if (!res.ok()) {
        p.error = std::string(res.status().message());
        break;
      }
      std::string previous;
      for (const auto& [k, v] : res->timings_ms) {
        if (std::find(order.begin(), order.end(), k) == order.end()) {
          // A step of this path only: listed after the step it follows here.
          auto at = std::find(order.begin(), order.end(), previous);
          order.insert(at == order.end() ? order.begin() : at + 1, k);
        }
        previous = k;
        p.steps[k].push_back(v);
      }
      p.steps["total CPU"].push_back(1e3 * (c1.tv_sec - c0.tv_sec) +
                                     1e-6 * (c1.tv_nsec - c0.tv_nsec));
      p.coverage = res->metrics.all.coverage;
      p.overflow = res->metrics.all.overflow_of_ink;
    }
  }
  if (std::find(order.begin(), order.end(), "total CPU") == order.end()) {
    order.push_back("total CPU");
  }
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  };
  std::string heads;
  for (const Path& p : paths) {
    if (p.error.empty()) heads += " | " + p.name;
  }
  std::printf(
      "inspection, 1 thread (ms), allocator tuning %s: first (cold) run, median of the "
      "other %d (warm); classical%s\n",
      plain ? "off" : "on", runs - 1, heads.c_str());
  auto cold_warm = [&](const std::vector<double>& v) {
    const std::vector<double> warm(v.size() > 1 ? v.begin() + 1 : v.begin(), v.end());
    return std::pair<double, double>(v.front(), median(warm));
  };
  for (const auto& k : order) {
    if (!steps[k].empty()) {
      const auto [cold, warm] = cold_warm(steps[k]);
      std::printf("  %-12s %8.1f %8.1f", k.c_str(), cold, warm);
    } else {
      std::printf("  %-12s %8s %8s", k.c_str(), "-", "-");
    }
    for (Path& p : paths) {
      if (!p.error.empty()) continue;
      if (p.steps[k].empty()) {
        std::printf("   | %8s %8s", "-", "-");
      } else {
        const auto [pc, pw] = cold_warm(p.steps[k]);
        std::printf("   | %8.1f %8.1f", pc, pw);
      }
    }
    std::printf("\n");
  }
  for (const Path& p : paths) {
    if (p.error.empty()) {
      std::printf("  %s: coverage %.2f %%, overflow of ink %.2f %%\n", p.name.c_str(),
                  100 * p.coverage, 100 * p.overflow);
    } else {
      std::printf("  %s: %s\n", p.name.c_str(), p.error.c_str());
    }
  }
  std::printf("  (decoding the images is not included: see the codec lines below)\n");
  PrintCodecTimes(pair->after, runs);
  const auto& t = pair->truth.roi;
  if (!classical_error.empty()) {
    std::printf("classical: %s\ntruth: coverage %.2f %%, overflow of ink %.2f %%\n",
                classical_error.c_str(), 100 * t.coverage, 100 * t.overflow_of_ink);
    return 0;
  }
  const auto& m = last.metrics.all;
  std::printf(
      "accuracy: coverage %.2f %% (truth %.2f %%), overflow of ink %.2f %% (truth %.2f %%), "
      "overflow of groove %.2f %% (truth %.2f %%); registration %s corr %.4f shift (%.2f, %.2f) "
      "rot %.3f deg\n",
      100 * m.coverage, 100 * t.coverage, 100 * m.overflow_of_ink, 100 * t.overflow_of_ink,
      100 * m.overflow_of_groove, 100 * t.overflow_of_groove, last.registration.method.c_str(),
      last.registration.correlation, last.registration.shift_x_px, last.registration.shift_y_px,
      last.registration.rotation_deg);
  return 0;
}
