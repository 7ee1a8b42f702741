#include "tools/inkcell/cli_flags.h"

#include "absl/flags/flag.h"

ABSL_FLAG(std::string, out, "", "where the command writes its result");
ABSL_FLAG(std::uint64_t, seed, 1, "random seed; the same seed and flags give the same output");
ABSL_FLAG(std::string, pattern, "paper",
          "groove network: paper (2 rings + one 60 deg loop), 8panel (2 rings + loops around "
          "+-Z, 50 deg), 12panel (2 rings + loops around +-Y, +-Z, 40 deg), classic8 (the "
          "classic basketball: equator, meridian and two curved seams tangent to the equator "
          "where the meridian crosses it), classic8-gap (the same, curved seams 2.5 deg off the "
          "equator), 12curved (12 panels, wavy non-planar loops), shallow (a third great circle "
          "crossing ring-1 at --crossing degrees), side-by-side (a loop 9 mm beside ring-1 for "
          "~100 mm), curved-shallow (a curved non-planar seam crossing ring-1 at --crossing "
          "degrees, at most 30)");
ABSL_FLAG(std::string, units, "auto",
          "input units: auto (decided from the fitted radius), mm or m");
ABSL_FLAG(std::string, recipe, "size5", "size5, size6, size7 or a recipe JSON file");
ABSL_FLAG(std::string, nan, "reject", "points with NaN/Inf: reject the file, or drop them");
ABSL_FLAG(bool, quiet, false, "print nothing on success");
ABSL_FLAG(std::string, cell, "",
          "cell description JSON (default: the built-in cell, as in deploy/cells/default.json)");
ABSL_FLAG(std::string, plan, "", "plan JSON written by `inkcell plan`");
ABSL_FLAG(std::string, bus, "", "the EtherCAT bus");
