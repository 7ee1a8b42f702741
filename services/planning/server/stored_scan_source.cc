#include "services/planning/server/stored_scan_source.h"

#include "services/scan/server/scan_store.h"

namespace inkcell::planning_server {

absl::StatusOr<PlanningScan> StoredScanSource::Load(absl::string_view scan_result_id) const {
  absl::StatusOr<scan_server::StoredScan> stored =
      scan_server::LoadStoredScan(dir_, scan_result_id);
  if (!stored.ok()) return stored.status();
  scan::ScanResult& r = stored->result;
  PlanningScan s;
  s.recipe = std::move(stored->recipe);
  s.center_S = r.sphere.center;
  s.radius_mm = r.sphere.radius_mm;
  s.T_S_B = r.T_S_B;
  s.scan_total_ms = r.timings.total_ms;
  s.groove_B = std::move(r.groove_B);
  s.cleaned_B = std::move(r.cleaned_B);
  return s;
}

}  // namespace inkcell::planning_server
