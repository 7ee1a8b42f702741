// The EtherCAT bus an execution runs on, opened from one required value, and the one tolerance
// policy every caller (the motion daemon, `inkcell execute`) applies to it.
//
//   --bus raw:IFNAME  a raw socket on a network interface (needs root): real drives, or the
//                     slave simulator on a veth pair; the wall clock (CLOCK_MONOTONIC)
//   --bus sim         the slave simulator inside this process (7 drives + 1 I/O) on virtual
//                     time: an execution takes the CPU's time, not the motion's
//
// There is no default: an empty value is INVALID_ARGUMENT, so a production daemon never runs
// on a simulator it was not told to use.
//
//   INKCELL_ASSIGN_OR_RETURN(auto bus, ExecutionBus::Open({.spec = "sim"}));
//   ethercat::ExecutorOptions o;
//   INKCELL_RETURN_IF_ERROR(TolerancePolicy().Validate());
//   TolerancePolicy().ApplyTo(&o);
//   bus->ApplyTo(&o);                           // the bus's clock; no SCHED_FIFO on virtual time
//   ethercat::Master master(bus->transport(), bus->master_options());
//   ... ethercat::Execute(master, traj, cell, o) ...
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "services/motion/ethercat/clock.h"
#include "services/motion/ethercat/executor.h"
#include "services/motion/ethercat/master.h"
#include "services/motion/ethercat/transport.h"

namespace inkcell::motion_exec {

/// Help text of the --bus flag, the same in every program that takes it.
inline constexpr char kBusFlagHelp[] =
    "the EtherCAT bus: 'raw:IFNAME' (raw socket on that network interface, wall "
    "clock; needs root) or 'sim' (the slave simulator inside this process, on virtual time)";

/// A parsed --bus value.
struct BusSpec {
  enum class Kind { kRaw, kSim };
  Kind kind = Kind::kSim;
  std::string interface = {};  ///< kRaw only: the network interface
};

/// Parses "raw:IFNAME" or "sim". INVALID_ARGUMENT naming --bus and the value (quoted, capped)
/// for anything else: empty, "raw:" without an interface, an interface name longer than 15
/// characters or with '/' or whitespace, an unknown kind.
absl::StatusOr<BusSpec> ParseBusSpec(absl::string_view text);

/// For log lines: "in-process simulator, virtual time" or "raw socket on eth1".
std::string DescribeBus(const BusSpec& spec);

/// How much a running execution forgives before it stops, in bus cycles. One policy, defined
/// here; the defaults are a real cell's (master on an isolated core).
struct TolerancePolicy {
  /// How long a cycle waits for its reply, in cycles (a lost reply counts as a bad cycle).
  double reply_timeout_cycles = 0.9;
  /// The master stops when its cycle thread wakes this many cycles late (its own watchdog; on
  /// virtual time no cycle is ever late).
  double overrun_stop_cycles = 50;
  /// Consecutive cycles with a lost reply or a wrong working counter tolerated before the motion
  /// stops (the drives hold their last setpoint meanwhile).
  int wkc_error_tolerance = 0;

  /// INVALID_ARGUMENT naming the field: overrun stop in [1, 10000], reply timeout in (0, overrun
  /// stop), tolerance in [0, 100].
  absl::Status Validate() const;
  /// Sets the three fields of `o`.
  void ApplyTo(ethercat::ExecutorOptions* o) const;
};

/// Help texts of the policy's flags, the same in every program.
inline constexpr char kReplyTimeoutFlagHelp[] =
    "how long a cycle waits for its reply, in bus cycles (then it counts as lost)";
inline constexpr char kOverrunStopFlagHelp[] =
    "stop when the cycle thread wakes this many cycles late (on virtual time no cycle is late)";
inline constexpr char kWkcToleranceFlagHelp[] =
    "consecutive cycles with a lost reply or a wrong working counter tolerated before the motion "
    "stops";

/// One drive as the simulator sees it (sim only).
struct SimDriveState {
  std::uint16_t statusword = 0;
  double position_rad = 0;
};

/// A running slave simulator as `--bus sim` uses it: frames in and out, the virtual clock it
/// keeps, and its drives' state for the bus status.
class SimulatedBus {
 public:
  virtual ~SimulatedBus() = default;
  virtual ethercat::FrameTransport& transport() = 0;
  virtual ethercat::Clock& clock() = 0;
  virtual std::vector<SimDriveState> Drives() const = 0;
};

struct BusOptions;

/// What `--bus sim` needs from a slave simulator. A simulator is test and tooling code, never
/// part of this layer: the program that offers `--bus sim` supplies one
/// (ecat_sim::ExecutionSimulator() in sim/ecat/execution_simulator.h).
struct Simulator {
  /// OK, or INVALID_ARGUMENT naming sim_faults for a fault list this simulator cannot run.
  std::function<absl::Status(absl::string_view faults)> check_faults;
  /// Starts the simulator for `options` (already validated).
  std::function<absl::StatusOr<std::unique_ptr<SimulatedBus>>(const BusOptions& options)> start;
};

/// The simulator the motion daemon offers for `--bus sim`. Declared here, chosen at link time so
/// no production source names a simulator: inkcell-motiond links services/motion/no_simulator.cc
/// (nullptr), inkcell-motiond-sim links sim/ecat/motiond_simulator.cc.
const Simulator* DaemonSimulator();

struct BusOptions {
  std::string spec = {};        ///< the --bus value (ParseBusSpec)
  std::string sim_faults = {};  ///< sim only: simulator faults, ';'-separated ("estop@500")
  /// sim only: hold virtual time to the wall clock's pace, so an execution lasts as long as its
  /// motion (for clients that stop it from outside while it runs).
  bool sim_paced = false;
  int io_slaves = 1;  ///< sim only: I/O slaves after the 7 drives
  /// sim only: the simulator to run (null: this program offers no `--bus sim`). Not owned.
  const Simulator* simulator = nullptr;

  /// INVALID_ARGUMENT: the spec does not parse, faults the simulator cannot run, faults or pacing
  /// with a raw bus, io_slaves outside 0–8.
  absl::Status Validate() const;
};

/// An open bus; lives as long as its user, so the axes keep their positions from one execution
/// to the next. One execution (one Master) at a time may use it.
class ExecutionBus {
 public:
  /// Validates and opens. INVALID_ARGUMENT from Validate; NOT_FOUND / PERMISSION_DENIED for the
  /// interface of a raw bus; FAILED_PRECONDITION for `sim` without a simulator.
  static absl::StatusOr<std::unique_ptr<ExecutionBus>> Open(const BusOptions& options);
  ~ExecutionBus();
  ExecutionBus(const ExecutionBus&) = delete;
  ExecutionBus& operator=(const ExecutionBus&) = delete;

  ethercat::FrameTransport& transport() { return *transport_; }
  /// The real-time path's clock: the simulator's virtual clock, nullptr on a wire (monotonic).
  ethercat::Clock* clock() { return clock_; }
  bool simulated() const { return spec_.kind == BusSpec::Kind::kSim; }
  /// "in-memory" for sim, the interface name for raw (the BusStatus interface field).
  const std::string& name() const { return name_; }
  /// For log lines: "in-process simulator, virtual time" or "raw socket on eth1".
  std::string Describe() const;

  /// Sets `o`'s clock to the bus's and, on virtual time, rt_priority to 0 (that cycle thread
  /// never sleeps, so SCHED_FIFO would only starve the host).
  void ApplyTo(ethercat::ExecutorOptions* o);
  /// Master options on the bus's clock.
  ethercat::MasterOptions master_options();
  /// sim: the simulated drives' statuswords and positions; raw: empty.
  std::vector<SimDriveState> SimDrives() const;

 private:
  ExecutionBus() = default;

  BusSpec spec_;
  std::string name_;
  std::unique_ptr<SimulatedBus> sim_;
  std::unique_ptr<ethercat::FrameTransport> raw_;
  ethercat::FrameTransport* transport_ = nullptr;
  ethercat::Clock* clock_ = nullptr;
};

}  // namespace inkcell::motion_exec
