// The bus the executor expects, from the cell and the executor's options: 7 CiA 402 drives named
// q1..q7 plus the I/O slaves, the bus cycle in ns, and per drive the CoE settings in counts —
// following-error window (window rad × counts/rad), its timeout (ms), the quick-stop option and
// software position limits 1 % of each axis's range beyond the cell's limits (the trajectory
// check is the primary one; these are the drive's own backstop); the chain from the cell's bus
// section when it has one.
//
//   BusConfig cfg = MakeBusConfig(motion::DefaultCell(), ExecutorOptions{});
//   cfg.Drive(0).following_error_window_counts;   // 5007 = round(0.03 rad × 2^20 / 2π)
#pragma once

#include "services/motion/core/cell.h"
#include "services/motion/ethercat/cell_bus.h"
#include "services/motion/ethercat/executor_options.h"

namespace inkcell::ethercat {

/// The BusConfig of `cell` driven with `options` (see the file comment). Expects validated
/// options.
BusConfig MakeBusConfig(const motion::Cell& cell, const ExecutorOptions& options);

}  // namespace inkcell::ethercat
