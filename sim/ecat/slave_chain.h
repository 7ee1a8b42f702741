// The simulated EtherCAT segment: a chain of emulated slaves (CiA 402 drives, then I/O slaves)
// that processes frames exactly as the wire would: every datagram in order, each slave in
// chain order, auto-increment addresses counted up per slave, configured addresses matched,
// broadcasts reaching all, logical commands through each slave's FMMUs, working counters per the
// ESC rules: reads +1, writes +1, read-writes +1 read / +2 write per slave; ARMW/FRMW: the
// addressed slave reads (+1), every other slave writes (+1), so FRMW 0x0910 gives N; LRW +1 per
// slave whose read FMMU matched (SAFE-OP/OP) and +2 per slave whose write FMMU matched (OP).
// The chain is a line: slave i's port 0 faces the master, its port 1 the next slave (DL status
// per position), and the frame reaches it i hops of options.dc_hop_delay_ns late and comes back
// through its port 1 after the slaves behind (DC receive times). Each slave is built from the
// description of its device profile (options.profiles; default CiA 402 drives, valve I/O).
// Serve() runs it on a FrameTransport (a raw socket in `inkcell-ecat-sim`, or one end of
// CreateInMemoryLink() inside a test) with frame drops and reply delays; faults scheduled in the
// options fire at their LRW. See sim_options.h for the contract's numbers.
//
// In-process use (a master test):
//   SimOptions o;  o.drives = 7;  o.io = 1;
//   INKCELL_ASSIGN_OR_RETURN(std::unique_ptr<SlaveChain> sim, SlaveChain::Create(o));
//   auto [master_end, sim_end] = ethercat::CreateInMemoryLink();
//   std::atomic<bool> stop{false};
//   absl::Status served;
//   std::thread t([&] { served = sim->Serve(*sim_end, stop); });
//   ... the master talks over *master_end ...
//   stop = true;  t.join();
//   SimStats s = sim->Stats();       // thread-safe snapshot, also readable while serving
//
// Direct use (no thread, deterministic time):  sim->ProcessFrame(frame, now_ns);
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "services/motion/ethercat/frame.h"
#include "services/motion/ethercat/registers.h"
#include "services/motion/ethercat/transport.h"
#include "sim/ecat/sim_options.h"

namespace inkcell::ecat_sim {

class EmulatedEsc;
class DriveSlave;
class IoSlave;

/// Per-drive end state.
struct DriveStats {
  int axis = 0;                                 ///< 1-based
  std::int32_t position_counts = 0;             ///< last reported position actual 0x6064
  double position_rad = 0.0;                    ///< the same in rad
  std::int32_t max_following_error_counts = 0;  ///< max |0x60F4| while Operation enabled
  double max_following_error_rad = 0.0;
  std::uint16_t statusword = 0;
  std::uint16_t error_code = 0;  ///< 0x603F
  const char* state = "";        ///< CiA 402 state name
};

/// Per-I/O-slave end state.
struct IoStats {
  bool valve_on = false;                  ///< output applied at the end
  std::int64_t valve_on_transitions = 0;  ///< off → on edges applied
  std::int64_t valve_on_cycles = 0;       ///< LRW cycles with the valve on
  bool estop = false;                     ///< e-stop input reported
};

/// AL state of one slave.
struct SlaveAlStats {
  int position = 0;  ///< 0-based chain position
  std::uint16_t station_address = 0;
  ethercat::AlState state = ethercat::AlState::kInit;
  bool error = false;         ///< AL status error flag
  std::uint16_t al_code = 0;  ///< 0x0134
};

struct FiredFault {
  std::string spec;      ///< e.g. "stall:3@200"
  std::int64_t lrw = 0;  ///< LRW number (since all drives enabled) it fired at
};

/// Counters and end state of a simulation run.
struct SimStats {
  std::int64_t frames_seen = 0;       ///< received (including dropped and malformed)
  std::int64_t frames_answered = 0;   ///< processed and sent back
  std::int64_t frames_dropped = 0;    ///< lost on purpose (drop rate)
  std::int64_t frames_malformed = 0;  ///< not decodable, not answered
  std::int64_t frames_delayed = 0;    ///< answered late (delay fault)
  std::int64_t lrw_count = 0;         ///< LRW datagrams processed
  std::int64_t lrw_in_op = 0;         ///< ... of which with every slave in OP
  std::int64_t enabled_lrw = -1;      ///< LRWs since all drives were enabled (-1: never)
  std::vector<DriveStats> drives;
  std::vector<IoStats> io;
  std::int64_t valve_on_transitions = 0;  ///< sum over the I/O slaves
  std::int64_t valve_on_cycles = 0;       ///< sum over the I/O slaves
  std::vector<FiredFault> faults_fired;
  std::vector<SlaveAlStats> slaves;
};

/// The stats as JSON (the `--stats FILE` format): the fields above with the same names, AL
/// states as text ("OP"), plus "counts_per_rev".
std::string StatsToJson(const SimStats& stats, std::int64_t counts_per_rev);

class SlaveChain {
 public:
  /// Builds the chain; INVALID_ARGUMENT from options.Validate().
  static absl::StatusOr<std::unique_ptr<SlaveChain>> Create(const SimOptions& options);
  ~SlaveChain();
  SlaveChain(const SlaveChain&) = delete;
  SlaveChain& operator=(const SlaveChain&) = delete;

  /// Processes one decoded frame in place (data of reads filled, WKCs and auto-increment
  /// addresses counted up, source MAC marked as processed). `now_ns` is a monotonic time: the
  /// DC local clocks and the SM watchdogs run on it; the drive models advance one SYNC0 cycle
  /// (0x09A0, or the default cycle) per LRW datagram. Scheduled faults fire here.
  /// Not thread-safe: call from one thread (the one running Serve, if any).
  void ProcessFrame(ethercat::Frame& frame, std::int64_t now_ns);

  /// Checks every slave's SM watchdog at `now_ns` (ProcessFrame does it too); an expired one
  /// (outputs not written for 0x0400/0x0420 time, default 100 ms, in OP) sends the slave to
  /// SAFE-OP with AL code 0x001B, and its drive to a fault reaction / its valve off.
  void CheckWatchdogs(std::int64_t now_ns);

  /// Receive → (drop?) → decode → ProcessFrame → (delay?) → encode → send, until `stop` is
  /// set (checked at least every 10 ms). Undecodable frames are counted and not answered.
  /// Returns OK when stopped, or the transport's error (UNAVAILABLE when the link closes).
  absl::Status Serve(ethercat::FrameTransport& transport, const std::atomic<bool>& stop);

  /// A consistent snapshot, safe to call from any thread at any time.
  SimStats Stats() const;

  const SimOptions& options() const { return options_; }
  /// Number of slaves (drives + io).
  int size() const { return static_cast<int>(slaves_.size()); }
  /// Slave at 0-based chain position (tests).
  EmulatedEsc& slave(int position) { return *slaves_[position]; }
  /// Drive with 0-based axis index (tests).
  DriveSlave& drive(int axis);
  /// I/O slave i (0-based among the I/O slaves) (tests).
  IoSlave& io(int i);
  /// Current reply delay (delay fault), ms.
  int reply_delay_ms() const { return reply_delay_ms_; }
  /// While a drop fault's burst lasts: true for each frame received (it is lost, counted in
  /// frames_dropped) until the burst's frames are used up. Called once per frame by whoever
  /// carries them (the serving loop, the in-process transport).
  bool TakeBurstDrop();

 private:
  // `descriptions`: per position, the ESI device there (empty description = the profile's).
  SlaveChain(const SimOptions& options, const std::vector<DeviceDescription>& descriptions);
  void ProcessDatagram(ethercat::Datagram& d);
  void BeforeLrw();  // counts the LRW, starts the fault clock, fires due faults
  void AfterLrw();   // one bus cycle for every slave
  void FireFault(const FaultSpec& f);
  void Publish();  // copies the live counters into published_ under mu_

  SimOptions options_;
  std::vector<std::unique_ptr<EmulatedEsc>> slaves_;
  std::vector<DriveSlave*> drives_;
  std::vector<IoSlave*> ios_;
  std::vector<bool> fault_done_;
  std::int64_t now_ns_ = 0;
  int reply_delay_ms_ = 0;
  int burst_drops_left_ = 0;  // drop fault: frames still to lose
  SimStats live_;             // counters updated by the serving thread

  mutable std::mutex mu_;
  SimStats published_;  // guarded by mu_
};

}  // namespace inkcell::ecat_sim
