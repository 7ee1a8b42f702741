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
#include "sim/render/renderer.h"

ABSL_FLAG(std::uint32_t, runs, 5,
          "inspection runs: the first is cold, the median of the rest warm");
ABSL_FLAG(std::uint32_t, width, 2592, "image width, px (64..10000)");
ABSL_FLAG(std::uint32_t, height, 1944, "image height, px (64..10000)");
ABSL_FLAG(std::string, model, INKCELL_SHIPPED_SEGMENTER,
          "ONNX segmenter timed beside the classical path (default: the shipped model); "
          "empty: the classical path only");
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
      "usage: inspect_bench [--runs N] [--width W --height H] [--plain 1] [--model PATH]\n\n"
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
  const auto t0 = Clock::now();
  auto pair = render::RenderPair(ball, render::PathFromCircles(ball), o);
  if (!pair.ok()) {
    std::fprintf(stderr, "render: %s\n", std::string(pair.status().message()).c_str());
    return 1;
  }
  std::printf("rendered %d x %d pair in %.0f ms\n", width, height, MillisecondsSince(t0));
  std::map<std::string, std::vector<double>> steps, net_steps;
  const std::string model = absl::GetFlag(FLAGS_model);
  std::string net_error;
  double net_coverage = 0;
  std::vector<std::string> order;
  inspection::InspectionResult last;
  for (int r = 0; r < runs; ++r) {
    timespec c0{}, c1{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c0);
    auto res = inspection::Inspect(pair->before, pair->after, {}, &pair->polar);
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c1);
    if (!res.ok()) {
      std::fprintf(stderr, "inspect: %s\n", std::string(res.status().message()).c_str());
      return 1;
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
  // The same pair through the ONNX segmenter, after the classical runs (interleaved, each path
  // would run on the other's cache and heap). The model is loaded in each call, as Inspect does.
  for (int r = 0; r < runs && !model.empty() && net_error.empty(); ++r) {
    timespec c0{}, c1{};
    inspection::InspectionOptions no;
    no.model_path = model;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c0);
    auto net = inspection::Inspect(pair->before, pair->after, no, &pair->polar);
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c1);
    if (!net.ok()) {
      net_error = std::string(net.status().message());
      break;
    }
    for (const auto& [k, v] : net->timings_ms) net_steps[k].push_back(v);
    net_steps["total CPU"].push_back(1e3 * (c1.tv_sec - c0.tv_sec) +
                                     1e-6 * (c1.tv_nsec - c0.tv_nsec));
    net_coverage = net->metrics.all.coverage;
  }
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  };
  const bool net = !model.empty() && net_error.empty() && !net_steps.empty();
  std::printf(
      "inspection, 1 thread (ms), allocator tuning %s: first (cold) run, median of the "
      "other %d (warm); classical%s\n",
      plain ? "off" : "on", runs - 1, net ? " | ONNX segmenter" : "");
  auto cold_warm = [&](const std::vector<double>& v) {
    const std::vector<double> warm(v.size() > 1 ? v.begin() + 1 : v.begin(), v.end());
    return std::pair<double, double>(v.front(), median(warm));
  };
  for (const auto& k : order) {
    const auto [cold, warm] = cold_warm(steps[k]);
    std::printf("  %-10s %8.1f %8.1f", k.c_str(), cold, warm);
    if (net && !net_steps[k].empty()) {
      const auto [ncold, nwarm] = cold_warm(net_steps[k]);
      std::printf("   | %8.1f %8.1f", ncold, nwarm);
    }
    std::printf("\n");
  }
  if (net) {
    std::printf("  ONNX segmenter %s: coverage %.2f %%\n", model.c_str(), 100 * net_coverage);
  } else if (!model.empty()) {
    std::printf("  ONNX segmenter %s: %s\n", model.c_str(), net_error.c_str());
  }
  std::printf("  (decoding the images is not included: see the codec lines below)\n");
  PrintCodecTimes(pair->after, runs);
  const auto& t = pair->truth.roi;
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
