// The bus kept in OP between executions: brought up once (scan, CoE configuration, DC drift
// compensation, PRE-OP → SAFE-OP → OP), then cycled with every drive in Operation enabled and
// holding the position the last trajectory ended at, the valve off, until the next execution
// takes the cycle over (Execute with a HeldBus, executor.h). Every hold cycle checks what a
// running execution checks — the reply, the working counter, the AL state, each drive's
// statusword and following error, the e-stop — and the first failure drops the bus: quick stop,
// drives disabled, all slaves to INIT, `dropped` says why, and the next execution brings the bus
// up again. Units: counts, ns on the options' clock.
//
//   HeldBus held;                                  // not in OP yet: the first Execute brings it up
//   Execute(master, traj, cell, opt, &control, &held);   // ends in OP, holding the last sample
//   while (!next_ball_ready && held.in_op) HoldCycle(master, held, opt);   // one bus cycle each
//   if (!held.in_op) std::cerr << held.dropped;    // e.g. "hold: q3 drive fault (0x0008)"
//   DropHeld(master, held, opt, "");               // before the process ends: disable, INIT
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>

#include "services/motion/ethercat/bus.h"
#include "services/motion/ethercat/cell_bus.h"
#include "services/motion/ethercat/executor_options.h"

namespace inkcell::ethercat {

/// What a held bus is in. One thread at a time uses it (the executor, or the hold cycles).
struct HeldBus {
  /// In OP with every drive in Operation enabled, holding `hold_counts`.
  bool in_op = false;
  BusConfig cfg;
  BringUpResult up;
  std::unique_ptr<CellImage> image;  ///< the last exchange's inputs, the hold's outputs
  std::array<std::int32_t, kAxes> hold_counts{};
  std::int64_t next_cycle_ns = 0;  ///< deadline of the next hold cycle on the options' clock
  std::int64_t bring_ups = 0;      ///< bring-ups on this bus so far
  std::int64_t hold_cycles = 0;    ///< hold cycles so far
  /// Why the bus last left OP, e.g. "hold: a slave left OP (AL status 0x0014)" or "the
  /// execution stopped: e-stop ..."; "" when it never did. The next bring-up reports it
  /// (ExecutionResult::bring_up_reason).
  std::string dropped;
};

/// One hold cycle: sleeps to held.next_cycle_ns, sends Operation enabled at hold_counts with the
/// valve off, checks the reply (see the file comment). A failure drops the bus (DropHeld with
/// the reason). Does nothing when the bus is not in OP.
void HoldCycle(EthercatBus& bus, HeldBus& held, const ExecutorOptions& options);

/// Quick stop at the held position for at most quick_stop_budget_cycles, then disable_cycles of
/// "disable voltage", then every slave to INIT; held.in_op = false and held.dropped = `reason`
/// (not changed when `reason` is empty). Exchange errors on the way are ignored: the slaves'
/// own watchdogs stop a drive whose master has gone.
void DropHeld(EthercatBus& bus, HeldBus& held, const ExecutorOptions& options,
              const std::string& reason);

}  // namespace inkcell::ethercat
