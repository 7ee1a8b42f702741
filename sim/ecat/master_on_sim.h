// For tests: the in-process slave simulator (sim/ecat/in_process_bus.h) with a master on its
// transport, both on the simulator's virtual clock, and executor options on the same clock.
//
//   SimBusRun run = StartSimBus(options);
//   absl::StatusOr<BringUpResult> up = BringUpToSafeOp(*run.master, MakeBusConfig(cell,
//   run.options));
#pragma once

#include <memory>

#include "gtest/gtest.h"
#include "services/motion/ethercat/executor.h"
#include "services/motion/ethercat/master.h"
#include "sim/ecat/in_process_bus.h"

namespace inkcell::ethercat {

struct SimBusRun {
  std::unique_ptr<ecat_sim::InProcessBus> sim;
  std::unique_ptr<Master> master;
  ExecutorOptions options;
};

/// Starts the simulator with `o` (a failure is a test failure and leaves `sim` null).
inline SimBusRun StartSimBus(const ecat_sim::SimOptions& o) {
  SimBusRun r;
  absl::StatusOr<std::unique_ptr<ecat_sim::InProcessBus>> bus = ecat_sim::InProcessBus::Start(o);
  EXPECT_TRUE(bus.ok()) << bus.status();
  if (!bus.ok()) return r;
  r.sim = *std::move(bus);
  MasterOptions mo;
  mo.clock = &r.sim->clock();
  r.master = std::make_unique<Master>(r.sim->transport(), mo);
  r.options.clock = &r.sim->clock();
  return r;
}

}  // namespace inkcell::ethercat
