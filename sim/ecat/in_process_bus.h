// The slave simulator running inside this process, behind a FrameTransport: every frame the
// master sends is processed by the SlaveChain at once, in the sender's thread, and its reply is
// ready for the next Receive — after the simulator's reply delay when a delay fault is active;
// frames are dropped at options.drop_rate (seeded). No thread is involved, so the scheduler
// cannot make replies late: a busy machine slows the whole bus down evenly instead. For machines
// where no network interface can be used (no root, no veth) and for tests.
//
// Time: by default the bus runs on a VirtualClock of its own (clock()): the simulator's DC
// time and SM watchdogs follow it, a frame takes its time on a 100 Mbit/s wire, a reply
// timeout or the delay fault moves it on, and the master and the executor sleep on it — so an
// execution runs as fast as the CPU allows, with the same feedback as on the wall clock (the
// drive models advance one cycle per LRW). SimTime::kVirtualPaced holds that time to the wall
// clock's pace (a motion lasts as long as on a wire; still no late cycle). SimTime::kWall follows
// CLOCK_MONOTONIC instead (a master that stalls for 100 ms then trips the watchdog, as on real
// drives).
//
//   ecat_sim::SimOptions o;                            // 7 drives + 1 I/O
//   auto bus = ecat_sim::InProcessBus::Start(o);
//   ethercat::MasterOptions mo;
//   mo.clock = &(*bus)->clock();
//   ethercat::Master master((*bus)->transport(), mo);
//   ethercat::ExecutorOptions eo;
//   eo.clock = &(*bus)->clock();
//   ... Execute(master, traj, cell, eo) ...
//   ecat_sim::SimStats s = (*bus)->Stats();
#pragma once

#include <memory>

#include "absl/status/statusor.h"
#include "services/motion/ethercat/clock.h"
#include "services/motion/ethercat/transport.h"
#include "sim/ecat/sim_options.h"
#include "sim/ecat/slave_chain.h"

namespace inkcell::ecat_sim {

/// The time base of an in-process bus.
enum class SimTime {
  kVirtual,       ///< a VirtualClock owned by the bus (see the file comment)
  kVirtualPaced,  ///< the same, held to real time (VirtualClock pace 1): a motion lasts as long
                  ///< as on a wire, for clients that stop it while it runs
  kWall,          ///< CLOCK_MONOTONIC
};

class InProcessBus {
 public:
  /// Validates the options and builds the chain. INVALID_ARGUMENT from SimOptions::Validate.
  static absl::StatusOr<std::unique_ptr<InProcessBus>> Start(const SimOptions& options,
                                                             SimTime time = SimTime::kVirtual);
  ~InProcessBus();
  InProcessBus(const InProcessBus&) = delete;
  InProcessBus& operator=(const InProcessBus&) = delete;

  /// The master's side: one thread at a time may send and receive.
  ethercat::FrameTransport& transport() { return *transport_; }
  /// The clock the bus runs on; give it to the master and the executor (MasterOptions::clock,
  /// ExecutorOptions::clock). Lives as long as the bus.
  ethercat::Clock& clock() { return *clock_; }
  SimTime time() const { return time_; }
  /// A snapshot of the simulator's counters (thread-safe).
  SimStats Stats() const { return chain_->Stats(); }
  /// Frames the master has sent, dropped ones included.
  std::int64_t frames_sent() const;
  /// The simulated chain (tests: its slaves' clocks and registers), to be read between frames:
  /// frames are processed in the sender's thread.
  SlaveChain& chain() { return *chain_; }

 private:
  InProcessBus() = default;

  SimTime time_ = SimTime::kVirtual;
  std::unique_ptr<ethercat::VirtualClock> virtual_clock_;  // kVirtual only
  ethercat::Clock* clock_ = nullptr;
  std::unique_ptr<SlaveChain> chain_;
  std::unique_ptr<ethercat::FrameTransport> transport_;
};

}  // namespace inkcell::ecat_sim
