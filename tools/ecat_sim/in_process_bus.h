// The slave simulator running inside this process, behind a FrameTransport: every frame the
// master sends is processed by the SlaveChain at once, in the sender's thread, and its reply is
// ready for the next Receive — after the simulator's reply delay when a delay fault is active;
// frames are dropped at options.drop_rate (seeded). No thread is involved, so the scheduler
// cannot make replies late: a busy machine slows the whole bus down evenly instead. For machines
// where no network interface can be used (no root, no veth) and for tests.
//
//   ecat_sim::SimOptions o;                            // 7 drives + 1 I/O
//   auto bus = ecat_sim::InProcessBus::Start(o);
//   ethercat::Master master((*bus)->transport());
//   ... run ...
//   ecat_sim::SimStats s = (*bus)->Stats();
#pragma once

#include <memory>

#include "absl/status/statusor.h"
#include "services/motion/ethercat/transport.h"
#include "tools/ecat_sim/sim_options.h"
#include "tools/ecat_sim/slave_chain.h"

namespace inkcell::ecat_sim {

class InProcessBus {
 public:
  /// Validates the options and builds the chain. INVALID_ARGUMENT from SimOptions::Validate.
  /// The simulator's clock (DC time, SM watchdogs) follows the wall clock; with
  /// `max_clock_step_ns` > 0 it advances by at most that much from one frame to the next, so a
  /// host too busy to run the master for a while (a CI machine) does not trip the simulated
  /// drives' 100 ms watchdog — the stall is the simulation host's, not the bus's. 0 keeps the
  /// wall clock (a stalled master then trips the watchdog, as on real drives).
  static absl::StatusOr<std::unique_ptr<InProcessBus>> Start(const SimOptions& options,
                                                             std::int64_t max_clock_step_ns = 0);
  ~InProcessBus();
  InProcessBus(const InProcessBus&) = delete;
  InProcessBus& operator=(const InProcessBus&) = delete;

  /// The master's side: one thread at a time may send and receive.
  ethercat::FrameTransport& transport() { return *transport_; }
  /// A snapshot of the simulator's counters (thread-safe).
  SimStats Stats() const { return chain_->Stats(); }
  /// Frames the master has sent, dropped ones included.
  std::int64_t frames_sent() const;

 private:
  InProcessBus() = default;

  std::unique_ptr<SlaveChain> chain_;
  std::unique_ptr<ethercat::FrameTransport> transport_;
};

}  // namespace inkcell::ecat_sim
