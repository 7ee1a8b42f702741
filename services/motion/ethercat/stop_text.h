// The text of a stopped run (ExecutionResult::reason_text): what stopped it, naming the slave,
// the axis and the evidence — the statusword and the drive's error code 0x603F, the following
// error in counts and rad against the window, the AL state and code of the slave that left OP,
// the working counter, the bus's frame statistics, the lateness. When the quick stop was not
// confirmed within its budget the text says so. Composed after the cycle loop: the few bus
// reads it needs (0x603F, AL states) happen here, never inside the loop.
//
//   StopEvent e{StopReason::kFollowingError, /*axis=*/1, /*value=*/6000};
//   std::string text = StopText(bus, e, /*stop_confirmed=*/true, up.slaves, cfg, opt);
//   // "following error on q2 (slave 2 (0x1002)): 6000 counts (0.03595 rad), window 5007 ..."
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "services/motion/ethercat/bus.h"
#include "services/motion/ethercat/cell_bus.h"
#include "services/motion/ethercat/execution_result.h"
#include "services/motion/ethercat/executor_options.h"

namespace inkcell::ethercat {

/// What the cycle loop saw when it stopped (the first reason only).
struct StopEvent {
  StopReason reason = StopReason::kNone;
  int axis = -1;  ///< the 0-based drive the reason names, −1 for none
  /// The evidence: the statusword (drive fault), the following error in counts, the working
  /// counter, the AL status OR of the cycle (slave left OP), the lateness in ns (overrun).
  std::int64_t value = 0;
  bool enable_failed = false;  ///< kDriveFault because the drives never reached Operation enabled
  absl::Status link_error;     ///< the transport's error (kLinkError)
};

/// The reason text of `stop` ("" for StopReason::kNone). `slaves` are the bring-up's, in chain
/// order; reads 0x603F of the faulted drive (kDriveFault) or every slave's AL state (the first
/// not in OP or with the error flag is named; kSlaveLeftOp). Without `stop_confirmed`, appends
/// "; quick stop NOT confirmed within N cycles (...)".
std::string StopText(EthercatBus& bus, const StopEvent& stop, bool stop_confirmed,
                     const std::vector<SlaveInfo>& slaves, const BusConfig& cfg,
                     const ExecutorOptions& options);

}  // namespace inkcell::ethercat
