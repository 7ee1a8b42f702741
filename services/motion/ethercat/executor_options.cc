#include "services/motion/ethercat/executor_options.h"

#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/string_view.h"

namespace inkcell::ethercat {

absl::Status ExecutorOptions::Validate() const {
  auto bad = [](absl::string_view field, double v, absl::string_view why) {
    return absl::InvalidArgumentError(absl::StrCat("executor.", field, ": ", v, " ", why));
  };
  if (!(cycle_s >= 1e-4 && cycle_s <= 0.1))
    return bad("cycle_s", cycle_s, "is outside [1e-4, 0.1] s");
  if (!(start_tolerance_rad > 0 && start_tolerance_rad < 1)) {
    return bad("start_tolerance_rad", start_tolerance_rad, "is outside (0, 1) rad");
  }
  for (int i = 0; i < kAxes; ++i) {
    if (!(counts_per_rad[i] > 0 && std::isfinite(counts_per_rad[i]))) {
      return bad(absl::StrCat("counts_per_rad[", i, "]"), counts_per_rad[i], "must be positive");
    }
    const double w = following_error_window_rad * counts_per_rad[i];
    if (!(w >= 1 && w < 4294967295.0)) {
      return bad("following_error_window_rad", following_error_window_rad,
                 absl::StrCat("gives ", w, " counts on q", i + 1,
                              ", outside [1, 0xFFFFFFFF) (0xFFFFFFFF disables the check)"));
    }
  }
  if (following_error_timeout_ms < 1 || following_error_timeout_ms > 65535) {
    return bad("following_error_timeout_ms", following_error_timeout_ms, "is outside [1, 65535]");
  }
  if (quick_stop_budget_cycles < 1 || quick_stop_budget_cycles > 1000) {
    return bad("quick_stop_budget_cycles", quick_stop_budget_cycles, "is outside [1, 1000]");
  }
  if (wkc_error_tolerance < 0 || wkc_error_tolerance > 100) {
    return bad("wkc_error_tolerance", wkc_error_tolerance, "is outside [0, 100]");
  }
  if (!(late_threshold_cycles > 0) || !(overrun_stop_cycles > late_threshold_cycles)) {
    return bad("overrun_stop_cycles", overrun_stop_cycles,
               "must exceed late_threshold_cycles, which must be positive");
  }
  if (!(reply_timeout_cycles > 0 && reply_timeout_cycles < overrun_stop_cycles)) {
    return bad("reply_timeout_cycles", reply_timeout_cycles,
               absl::StrCat("is outside (0, overrun_stop_cycles = ", overrun_stop_cycles, ")"));
  }
  if (enable_timeout_cycles < 1) return bad("enable_timeout_cycles", enable_timeout_cycles, "< 1");
  if (settle_max_cycles < 0) return bad("settle_max_cycles", settle_max_cycles, "< 0");
  if (!(settle_tolerance_rad > 0)) return bad("settle_tolerance_rad", settle_tolerance_rad, "<= 0");
  if (stationary_counts < 0) return bad("stationary_counts", stationary_counts, "< 0");
  if (disable_cycles < 1) return bad("disable_cycles", disable_cycles, "< 1");
  if (!(move_limit_fraction > 0 && move_limit_fraction <= 1)) {
    return bad("move_limit_fraction", move_limit_fraction, "is outside (0, 1]");
  }
  if (io_slaves < 1 || io_slaves > 8) return bad("io_slaves", io_slaves, "is outside [1, 8]");
  if (rt_priority < 0 || rt_priority > 99)
    return bad("rt_priority", rt_priority, "is outside [0, 99]");
  return absl::OkStatus();
}

}  // namespace inkcell::ethercat
