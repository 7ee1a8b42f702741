#include "tools/inkcell/scan_input.h"

#include <chrono>

#include "absl/strings/str_cat.h"
#include "common/status_macros.h"
#include "common/stopwatch.h"

namespace inkcell::cli {

absl::StatusOr<ScanInput> ReadAndScan(const std::string& path, const std::string& recipe_name,
                                      const std::string& units, const std::string& nan_policy) {
  ScanInput in;
  INKCELL_ASSIGN_OR_RETURN(in.recipe, LoadRecipe(recipe_name));
  INKCELL_ASSIGN_OR_RETURN(scan::Units u, scan::ParseUnits(units));
  CloudReadOptions read_options;
  read_options.quote_content = true;  // the user's own file: quoting it helps fix it
  if (nan_policy == "drop") {
    read_options.non_finite = NonFinitePolicy::kDrop;
  } else if (nan_policy != "reject") {
    return absl::InvalidArgumentError(
        absl::StrCat("--nan must be reject or drop, got '", nan_policy, "'"));
  }
  const Clock::time_point t0 = Clock::now();
  INKCELL_ASSIGN_OR_RETURN(PointCloud cloud, ReadPointCloud(path, read_options, &in.read));
  in.read_ms = MillisecondsSince(t0);
  scan::ScanOptions options = scan::ScanOptions::ForRecipe(in.recipe);
  options.units = u;
  options.max_points = read_options.max_points;
  INKCELL_ASSIGN_OR_RETURN(in.result, scan::RunScanStage(cloud, options));
  return in;
}

}  // namespace inkcell::cli
