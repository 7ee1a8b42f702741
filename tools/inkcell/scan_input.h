// Shared by `inkcell scan` and `inkcell plan`: read a cloud file and run the scan stage with the
// command-line options (recipe, units), printing nothing.
#pragma once

#include <string>

#include "absl/status/statusor.h"
#include "common/cloud_io.h"
#include "common/recipe.h"
#include "services/scan/core/scan_stage.h"

namespace inkcell::cli {

struct ScanInput {
  Recipe recipe;
  CloudReadReport read;
  double read_ms = 0;
  scan::ScanResult result;
};

/// Reads `path` (any supported format), loads `recipe_name` and runs the scan stage.
/// `nan_policy` is "reject" or "drop".
absl::StatusOr<ScanInput> ReadAndScan(const std::string& path, const std::string& recipe_name,
                                      const std::string& units, const std::string& nan_policy);

}  // namespace inkcell::cli
