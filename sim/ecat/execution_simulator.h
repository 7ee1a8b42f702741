// The in-process slave simulator (in_process_bus.h: 7 CiA 402 drives + I/O slaves) as the
// motion execution layer's `--bus sim`. Programs that offer a simulated bus (the CLI, the tests,
// inkcell-motiond-sim) pass it in BusOptions; the execution layer itself and the production
// inkcell-motiond never link a simulator.
//
//   motion_exec::BusOptions o{.spec = "sim", .simulator = &ecat_sim::ExecutionSimulator()};
//   auto bus = motion_exec::ExecutionBus::Open(o);
#pragma once

#include "services/motion/execution/execution_bus.h"

namespace inkcell::ecat_sim {

/// Faults from BusOptions::sim_faults (';'-separated FaultSpecs, "estop@500"); virtual time,
/// paced to the wall clock when BusOptions::sim_paced.
const motion_exec::Simulator& ExecutionSimulator();

}  // namespace inkcell::ecat_sim
