// `inkcell simulate-scan`: writes a simulated scan (PREFIX.ply) and its ground truth
// (PREFIX.truth.json) from the model in sim/scan/scan_simulator.h.
#include <cinttypes>
#include <cstdint>
#include <cstdio>
#include <iostream>
#include <string>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "common/cloud_io.h"
#include "common/file_util.h"
#include "sim/scan/scan_simulator.h"
#include "tools/inkcell/args.h"
#include "tools/inkcell/commands.h"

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
  std::string out;
  std::string pattern = "paper";
  std::string profile = "u";
  std::string units = "mm";
  std::int64_t seed = static_cast<std::int64_t>(o.seed);
  std::int64_t points = static_cast<std::int64_t>(o.points);
  std::int64_t blobs = o.floating_blobs;
  std::int64_t logos = o.logos;
  bool fixed_pose = false;
  bool on_holder = false;

  Args args(kUsage, kDescription);
  args.AddString("out", &out, "output prefix: writes PREFIX.ply and PREFIX.truth.json",
                 /*required=*/true);
  args.AddInt("seed", &seed, "random seed (>= 0); same seed and options => same files");
  args.AddString("pattern", &pattern,
                 "groove network: paper (2 rings + one 60 deg loop), 8panel (2 rings + loops "
                 "around +-Z, 50 deg), 12panel (2 rings + loops around +-Y, +-Z, 40 deg), "
                 "classic8 (the classic basketball: equator, meridian and two curved seams "
                 "tangent to the equator where the meridian crosses it), classic8-gap (the same, "
                 "curved seams 2.5 deg off the equator), 12curved (12 panels, wavy non-planar "
                 "loops), shallow (a third great circle crossing ring-1 at --crossing degrees), "
                 "side-by-side (a loop 9 mm beside ring-1 for ~100 mm)");
  args.AddDouble("crossing", &o.crossing_deg,
                 "shallow: crossing angle of ring-3 with ring-1, degrees (1..60)");
  args.AddDouble("pillow", &o.pillow_mm,
                 "pillowed panels: smooth random bulge of up to +-this, mm, rounding into the "
                 "grooves (0..5; 0 = none)");
  args.AddDouble("out-of-round", &o.out_of_round,
                 "ellipsoid ball: semi-axes R*(1 + f*(1, -1, 0.3)) along X, Y, Z of the ball "
                 "frame (0..0.02; 0.005 = +-0.5 %)");
  args.AddDouble("facet", &o.facet_mm,
                 "faceted (low-poly) surface with triangle edges of about this, mm (0.5..20; "
                 "0 = smooth)");
  args.AddDouble("radius", &o.radius_mm, "ball radius R of the mean outer surface, mm (10..1000)");
  args.AddDouble("groove-width", &o.groove_width_mm, "groove width, mm (0..R/4)");
  args.AddDouble("groove-depth", &o.groove_depth_mm,
                 "groove depth below the surface, mm (0..groove width)");
  args.AddString("profile", &profile,
                 "groove cross-section: u (cos^2, rounded), v (linear), flat (flat bottom over "
                 "the middle half, cos^2 walls)");
  args.AddDouble("pebble", &o.pebble_amplitude_mm,
                 "pebble texture amplitude, mm (0..2; 0 = smooth; RMS is amplitude/sqrt(2))");
  args.AddDouble("pebble-size", &o.pebble_size_mm, "pebble texture wavelength, mm (0.5..100)");
  args.AddDouble("noise", &o.noise_sigma_mm,
                 "scanner noise, Gaussian sigma per coordinate, mm (0..5)");
  args.AddDouble("outliers", &o.outlier_fraction,
                 "fraction of the points that are uniform outliers in the ball's box grown by "
                 "30 mm (0..0.5)");
  args.AddInt("blobs", &blobs,
              "floating blobs: clusters of 300 points (sigma 2 mm) 10-40 mm off the surface "
              "(0..100)");
  args.AddInt("logos", &logos,
              "black logos: caps with no returns, placed inside panels at least one groove "
              "width from every groove (0..6)");
  args.AddDouble("logo-radius", &o.logo_radius_deg, "angular radius of each logo, degrees (0..60)");
  args.AddDouble("holder-cap", &o.holder_cap_deg,
                 "angular radius of the unscanned holder cap, centred on the panel centre "
                 "farthest from every groove, degrees (0..60; 0 = none)");
  args.AddBool("one-sided", &o.one_sided,
               "scan only the half facing the scanner (directions with z_S > 0.05)");
  args.AddBool("on-holder", &on_holder,
               "random orientation, centre fixed at the default cell's ball holder (for motion)");
  args.AddBool("fixed-pose", &fixed_pose,
               "no random pose: identity rotation, centre (145.15, -11.8859, -326.682) mm in S "
               "(the seed paper's); default is a random rotation and a centre in "
               "x, y in [-200, 200], z in [300, 600] mm");
  args.AddString("units", &units, "units of the PLY file: mm or m (the truth is always mm)");
  args.AddInt("points", &points,
              "points in the cloud, outliers and blobs included (1000..20000000)");
  if (const int rc = args.Parse(argc, argv); rc >= 0) return rc;

  if (out.empty()) return UsageError("--out must not be empty");
  if (seed < 0) return UsageError(absl::StrCat("--seed ", seed, " must be >= 0"));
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
  o.seed = static_cast<std::uint64_t>(seed);
  o.points = static_cast<std::size_t>(points);
  o.floating_blobs = static_cast<int>(blobs);
  o.logos = static_cast<int>(logos);
  o.pattern = *parsed_pattern;
  o.profile = *parsed_profile;
  o.metres = units == "m";
  o.random_pose = !fixed_pose && !on_holder;
  o.random_rotation = on_holder;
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
