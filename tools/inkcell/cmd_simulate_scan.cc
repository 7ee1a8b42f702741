// `inkcell simulate-scan`: writes a simulated scan (PREFIX.ply) and its ground truth
// (PREFIX.truth.json) from the model in sim/scan/scan_simulator.h.
#include <cinttypes>
#include <cstdint>
#include <cstdio>
#include <iostream>
#include <string>

#include "absl/flags/flag.h"
#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "common/cloud_io.h"
#include "common/command_line.h"
#include "common/file_util.h"
#include "sim/scan/scan_simulator.h"
#include "tools/inkcell/cli_flags.h"
#include "tools/inkcell/commands.h"

namespace {
using Defaults = inkcell::sim::ScanSimOptions;
}  // namespace

ABSL_FLAG(double, crossing, Defaults{}.crossing_deg,
          "shallow, curved-shallow: crossing angle of ring-3 with ring-1, degrees (1..60; "
          "curved-shallow 1..30)");
ABSL_FLAG(double, pillow, Defaults{}.pillow_mm,
          "pillowed panels: smooth random bulge of up to +-this, mm, rounding into the grooves "
          "(0..5; 0 = none)");
ABSL_FLAG(double, out_of_round, Defaults{}.out_of_round,
          "ellipsoid ball: semi-axes R*(1 + f*(1, -1, 0.3)) along X, Y, Z of the ball frame "
          "(0..0.02; 0.005 = +-0.5 %)");
ABSL_FLAG(double, facet, Defaults{}.facet_mm,
          "faceted (low-poly) surface with triangle edges of about this, mm (0.5..20; 0 = smooth)");
ABSL_FLAG(double, radius, Defaults{}.radius_mm,
          "ball radius R of the mean outer surface, mm (10..1000)");
ABSL_FLAG(double, groove_width, Defaults{}.groove_width_mm, "groove width, mm (0..R/4)");
ABSL_FLAG(double, groove_depth, Defaults{}.groove_depth_mm,
          "groove depth below the surface, mm (0..groove width)");
ABSL_FLAG(std::string, profile, "u",
          "groove cross-section: u (cos^2, rounded), v (linear), flat (flat bottom over the "
          "middle half, cos^2 walls)");
ABSL_FLAG(double, pebble, Defaults{}.pebble_amplitude_mm,
          "pebble texture amplitude, mm (0..2; 0 = smooth; RMS is amplitude/sqrt(2))");
ABSL_FLAG(double, pebble_size, Defaults{}.pebble_size_mm,
          "pebble texture wavelength, mm (0.5..100)");
ABSL_FLAG(double, noise, Defaults{}.noise_sigma_mm,
          "scanner noise, Gaussian sigma per coordinate, mm (0..5)");
ABSL_FLAG(double, outliers, Defaults{}.outlier_fraction,
          "fraction of the points that are uniform outliers in the ball's box grown by 30 mm "
          "(0..0.5)");
ABSL_FLAG(std::int64_t, blobs, Defaults{}.floating_blobs,
          "floating blobs: clusters of 300 points (sigma 2 mm) 10-40 mm off the surface (0..100)");
ABSL_FLAG(std::int64_t, logos, Defaults{}.logos,
          "black logos: caps with no returns, placed inside panels at least one groove width "
          "from every groove (0..6)");
ABSL_FLAG(double, logo_radius, Defaults{}.logo_radius_deg,
          "angular radius of each logo, degrees (0..60)");
ABSL_FLAG(double, holder_cap, Defaults{}.holder_cap_deg,
          "angular radius of the unscanned holder cap, centred on the panel centre farthest from "
          "every groove, degrees (0..60; 0 = none)");
ABSL_FLAG(bool, one_sided, Defaults{}.one_sided,
          "scan only the half facing the scanner (directions with z_S > 0.05)");
ABSL_FLAG(bool, on_holder, false,
          "the ball as the default cell holds it (for motion): centre fixed, clamped in its rotary "
          "gripper on the panel pair farthest from the grooves, turned about the gripper axis at "
          "random");
ABSL_FLAG(bool, fixed_pose, false,
          "no random pose: identity rotation, centre (145.15, -11.8859, -326.682) mm in S (the "
          "seed paper's); default is a random rotation and a centre in x, y in [-200, 200], z in "
          "[300, 600] mm");
ABSL_FLAG(std::int64_t, points, static_cast<std::int64_t>(Defaults{}.points),
          "points in the cloud, outliers and blobs included (1000..20000000)");

namespace inkcell::cli {
namespace {

constexpr char kUsage[] =
    "inkcell simulate-scan --out PREFIX [--seed N] [--pattern paper|8panel|12panel] "
    "[--radius MM] [--groove-width MM] [--groove-depth MM] [--profile u|v|flat] [--pebble MM] "
    "[--pebble-size MM] [--noise MM] [--outliers FRACTION] [--blobs N] [--logos N] "
    "[--logo-radius DEG] [--holder-cap DEG] [--one-sided] [--fixed-pose | --on-holder] [--units "
    "mm|m] "
    "[--points N]";

constexpr char kDescription[] =
    "Generates a 3D scan of a grooved ball with exact ground truth. Writes PREFIX.ply (binary\n"
    "PLY, frame S of the scanner, in the units of --units) and PREFIX.truth.json (sphere centre\n"
    "and radius, T_S_B, groove size, and each groove centreline at the groove bottom; always mm,\n"
    "frame S). Same options and seed => bit-identical files.";

int UsageError(absl::string_view message) {
  std::cerr << "simulate-scan: error: " << message << " (see --help)\n";
  return 2;
}

}  // namespace

int RunSimulateScan(int argc, char** argv) {
  sim::ScanSimOptions o;
  absl::SetFlag(&FLAGS_seed, o.seed);
  absl::SetFlag(&FLAGS_pattern, "paper");
  absl::SetFlag(&FLAGS_units, "mm");
  CommandLine command_line(
      "inkcell simulate-scan",
      absl::StrCat(WrapText(absl::StrCat("usage: ", kUsage)), "\n", kDescription,
                   "\n\nexample:\n  inkcell simulate-scan --out ball --seed 4 "
                   "--pattern classic8 --logos 1\n"));
  command_line.Take(FLAGS_out, "output prefix: writes PREFIX.ply and PREFIX.truth.json")
      .Require(FLAGS_out);
  command_line.Take(FLAGS_seed, "random seed (>= 0); same seed and options => same files");
  command_line.Take(FLAGS_pattern).TakeFlagsDefinedIn(__FILE__);
  command_line.Take(FLAGS_units, "units of the PLY file: mm or m (the truth is always mm)");
  if (std::optional<int> exit = command_line.ParseForMain(argc, argv)) return *exit;
  const std::string out = absl::GetFlag(FLAGS_out), pattern = absl::GetFlag(FLAGS_pattern),
                    profile = absl::GetFlag(FLAGS_profile), units = absl::GetFlag(FLAGS_units);
  const std::uint64_t seed = absl::GetFlag(FLAGS_seed);
  const std::int64_t points = absl::GetFlag(FLAGS_points), blobs = absl::GetFlag(FLAGS_blobs),
                     logos = absl::GetFlag(FLAGS_logos);
  const bool fixed_pose = absl::GetFlag(FLAGS_fixed_pose),
             on_holder = absl::GetFlag(FLAGS_on_holder);
  o.crossing_deg = absl::GetFlag(FLAGS_crossing);
  o.pillow_mm = absl::GetFlag(FLAGS_pillow);
  o.out_of_round = absl::GetFlag(FLAGS_out_of_round);
  o.facet_mm = absl::GetFlag(FLAGS_facet);
  o.radius_mm = absl::GetFlag(FLAGS_radius);
  o.groove_width_mm = absl::GetFlag(FLAGS_groove_width);
  o.groove_depth_mm = absl::GetFlag(FLAGS_groove_depth);
  o.pebble_amplitude_mm = absl::GetFlag(FLAGS_pebble);
  o.pebble_size_mm = absl::GetFlag(FLAGS_pebble_size);
  o.noise_sigma_mm = absl::GetFlag(FLAGS_noise);
  o.outlier_fraction = absl::GetFlag(FLAGS_outliers);
  o.logo_radius_deg = absl::GetFlag(FLAGS_logo_radius);
  o.holder_cap_deg = absl::GetFlag(FLAGS_holder_cap);
  o.one_sided = absl::GetFlag(FLAGS_one_sided);

  if (out.empty()) return UsageError("--out must not be empty");
  if (points < 0) return UsageError(absl::StrCat("--points ", points, " must be >= 0"));
  if (blobs < 0 || blobs > 1'000'000) {
    return UsageError(absl::StrCat("--blobs ", blobs, " is out of range [0, 100]"));
  }
  if (logos < 0 || logos > 1'000'000) {
    return UsageError(absl::StrCat("--logos ", logos, " is out of range [0, 6]"));
  }
  absl::StatusOr<sim::GroovePattern> parsed_pattern = sim::ParseGroovePattern(pattern);
  if (!parsed_pattern.ok()) return UsageError(parsed_pattern.status().message());
  absl::StatusOr<sim::GrooveProfile> parsed_profile = sim::ParseGrooveProfile(profile);
  if (!parsed_profile.ok()) return UsageError(parsed_profile.status().message());
  if (units != "mm" && units != "m") {
    return UsageError(absl::StrCat("--units '", units, "' is unknown: use mm or m"));
  }
  o.seed = seed;
  o.points = static_cast<std::size_t>(points);
  o.floating_blobs = static_cast<int>(blobs);
  o.logos = static_cast<int>(logos);
  o.pattern = *parsed_pattern;
  o.profile = *parsed_profile;
  o.metres = units == "m";
  o.random_pose = !fixed_pose && !on_holder;
  o.random_rotation = on_holder;
  if (on_holder) o.clamp_axis_S = sim::kCellClampAxisS;
  if (const absl::Status s = o.Validate(); !s.ok()) return UsageError(s.message());

  absl::StatusOr<sim::SimulatedScan> scan = sim::SimulateScan(o);
  if (!scan.ok()) {
    // An impossible option combination (e.g. logos that do not fit the panels) is a usage error.
    if (scan.status().code() == absl::StatusCode::kInvalidArgument) {
      return UsageError(scan.status().message());
    }
    return Fail("simulate-scan", scan.status());
  }
  const std::string ply_path = absl::StrCat(out, ".ply");
  const std::string truth_path = absl::StrCat(out, ".truth.json");
  if (const absl::Status s = WritePly(ply_path, scan->cloud, PlyWriteOptions{}); !s.ok()) {
    return Fail("simulate-scan", s);
  }
  if (const absl::Status s = WriteFileAtomic(truth_path, sim::TruthToJson(scan->truth)); !s.ok()) {
    return Fail("simulate-scan", s);
  }

  const sim::ScanTruth& t = scan->truth;
  std::printf("wrote %s: %zu points (%zu outliers/blob points), file units %s\n", ply_path.c_str(),
              t.points, t.outliers, t.file_units.c_str());
  std::printf("ball: pattern %s, %zu grooves, seed %" PRIu64
              ", centre (%.3f, %.3f, %.3f) mm in S, radius %.3f mm\n",
              t.pattern.c_str(), t.centrelines.size(), t.seed, t.center_mm.x(), t.center_mm.y(),
              t.center_mm.z(), t.radius_mm);
  std::printf("truth: %s\n", truth_path.c_str());
  return 0;
}

}  // namespace inkcell::cli
