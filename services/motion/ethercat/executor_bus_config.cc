#include "services/motion/ethercat/executor_bus_config.h"

#include <cmath>
#include <cstdint>

#include "absl/strings/str_cat.h"
#include "services/motion/ethercat/counts.h"

namespace inkcell::ethercat {

BusConfig MakeBusConfig(const motion::Cell& cell, const ExecutorOptions& o) {
  BusConfig cfg;
  cfg.drives = kAxes;
  cfg.io_slaves = o.io_slaves;
  cfg.cycle_ns = static_cast<std::uint32_t>(std::llround(o.cycle_s * 1e9));
  cfg.clock = o.clock;
  for (int j = 0; j < kAxes; ++j) {
    DriveSettings d;
    d.axis_name = absl::StrCat("q", j + 1);
    d.following_error_window_counts = static_cast<std::uint32_t>(
        std::llround(o.following_error_window_rad * o.counts_per_rad[j]));
    d.following_error_timeout_ms = static_cast<std::uint16_t>(o.following_error_timeout_ms);
    d.quick_stop_option = o.quick_stop_option;
    // Software limits 1 % beyond the cell's limits: the trajectory check is the primary one.
    const double margin = 0.01 * (cell.limits.pos_max[j] - cell.limits.pos_min[j]);
    d.min_position_counts = ToCounts(cell.limits.pos_min[j] - margin, o.counts_per_rad[j]);
    d.max_position_counts = ToCounts(cell.limits.pos_max[j] + margin, o.counts_per_rad[j]);
    d.counts_per_rad = o.counts_per_rad[j];
    cfg.drive_settings.push_back(d);
  }
  // The cell file's bus section, when it has one; else the default chain of io_slaves.
  for (const motion::BusSlave& b : cell.bus) {
    SlaveSpec s;
    s.role = b.role == motion::BusSlave::Role::kAxis      ? SlaveRole::kAxis
             : b.role == motion::BusSlave::Role::kValveIo ? SlaveRole::kValveIo
                                                          : SlaveRole::kEstopInput;
    s.axis = b.axis - 1;
    s.identity = {b.vendor, b.product, b.revision};
    s.revision_mask = b.revision_mask;
    s.rx_entries = b.rx_pdo;
    s.tx_entries = b.tx_pdo;
    s.valve_bit = b.valve_bit;
    s.estop_bit = b.estop_bit;
    s.axis_name_object = b.axis_name_object;
    s.esi_file = b.esi;
    s.identity_from_esi = !b.identity_in_file;
    cfg.slaves.push_back(s);
  }
  if (!cfg.slaves.empty()) cfg.io_slaves = static_cast<int>(cfg.slaves.size()) - kAxes;
  return cfg;
}

}  // namespace inkcell::ethercat
