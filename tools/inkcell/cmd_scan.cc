// inkcell scan INPUT --out scan.json: the scan stage on one file.
#include <cstdio>
#include <iostream>
#include <string>

#include "absl/flags/flag.h"
#include "common/cloud_io.h"
#include "common/command_line.h"
#include "common/file_util.h"
#include "common/resource_usage.h"
#include "services/scan/core/scan_artifact.h"
#include "tools/inkcell/cli_flags.h"
#include "tools/inkcell/commands.h"
#include "tools/inkcell/scan_input.h"

ABSL_FLAG(std::string, groove_out, "",
          "also write the groove points as binary PLY (scan frame, mm)");

namespace inkcell::cli {

int RunScan(int argc, char** argv) {
  absl::SetFlag(&FLAGS_units, "auto");
  CommandLine command_line(
      "inkcell scan",
      "usage: inkcell scan INPUT --out scan.json [flags]\n\n"
      "Cleans a raw scan (PLY, PCD or XYZ), fits the ball (RANSAC + trimmed least squares),\n"
      "builds the ball frame from the two groove rings and extracts the groove points.\n"
      "Writes a JSON report in the scan frame, millimetres. Exit 0 on success, 1 with a\n"
      "one-line reason on stderr otherwise, 2 for a wrong command line.\n\n"
      "example:\n  inkcell scan ball.ply --out scan.json --groove-out groove.ply\n");
  command_line.TakePositional("INPUT", "scan file: .ply, .pcd or .xyz (format read from content)",
                              1, 1);
  command_line.Take(FLAGS_out, "output JSON path").Require(FLAGS_out);
  command_line.Take(FLAGS_recipe).Take(FLAGS_units).Take(FLAGS_nan).Take(FLAGS_quiet);
  command_line.TakeFlagsDefinedIn(__FILE__);
  if (std::optional<int> exit = command_line.ParseForMain(argc, argv)) return *exit;
  const std::vector<std::string>& inputs = command_line.positional();
  const std::string out = absl::GetFlag(FLAGS_out), recipe = absl::GetFlag(FLAGS_recipe),
                    units = absl::GetFlag(FLAGS_units), nan_policy = absl::GetFlag(FLAGS_nan),
                    groove_out = absl::GetFlag(FLAGS_groove_out);
  const bool quiet = absl::GetFlag(FLAGS_quiet);

  absl::StatusOr<ScanInput> in = ReadAndScan(inputs[0], recipe, units, nan_policy);
  if (!in.ok()) {
    return Fail("scan", in.status());
  }
  const scan::ScanResult& r = in->result;
  // The CLI's own members beside the contract (scan_artifact.h).
  nlohmann::json report;
  report["input"] = {{"path", inputs[0]},
                     {"format", CloudFormatName(in->read.format)},
                     {"encoding", in->read.encoding},
                     {"dropped_non_finite", in->read.dropped_non_finite},
                     {"read_ms", in->read_ms}};
  if (!groove_out.empty()) {
    PointCloud g;
    g.points.reserve(r.groove_B.size());
    const Eigen::Isometry3f T = r.T_S_B.cast<float>();
    for (const auto& p : r.groove_B) g.points.push_back(T * p);
    if (absl::Status s = WritePly(groove_out, g, {}); !s.ok()) {
      return Fail("scan", s);
    }
    report["groove_out"] = groove_out;
  }
  report["peak_rss_mb"] = PeakRssMb();
  if (absl::Status s = scan::WriteScanArtifact(out, r, in->recipe.name, report); !s.ok()) {
    return Fail("scan", s);
  }
  if (!quiet) {
    const auto& s = r.sphere;
    std::printf("scan: %zu points (%s) -> %zu voxels -> %zu cleaned\n", r.counts.input,
                scan::UnitsName(r.units_detected), r.counts.after_voxel, r.counts.after_outliers);
    std::printf(
        "sphere: centre (%.4f, %.4f, %.4f) mm, radius %.4f mm, inliers %.2f %%, rms %.3f mm\n",
        s.center.x(), s.center.y(), s.center.z(), s.radius_mm, 100 * s.inlier_ratio,
        s.rms_residual_mm);
    std::printf("frame: %s (residual %.3f mm; ring planes %.2f deg apart)\n",
                scan::FrameMethodName(r.frame.chosen.method), r.frame.chosen.residual_mm,
                r.frame.ring_angle_deg);
    std::printf("grooves: %zu points in %zu cluster(s); %.1f ms in total -> %s\n",
                r.counts.groove_points, r.counts.groove_clusters, r.timings.total_ms, out.c_str());
  }
  return 0;
}

}  // namespace inkcell::cli
