// The whole cell in simulation, as separate processes on this machine: the scan, planning,
// motion and inspection services and the job service (SQLite in the work dir), each on a free
// loopback port; the EtherCAT bus either on a veth pair — the slave simulator
// (inkcell-ecat-sim) in a network namespace of its own, the motion service's master on the other
// end, on the wall clock — when the machine allows it (root, iproute2), or the simulator inside
// the motion service, on virtual time (a ball's motion takes a fraction of a second).
// Used by `inkcell demo` and the end-to-end and crash tests.
//
//   CellOptions o;  o.workdir = "demo";  o.bins = *FindCellBinaries(argv0_dir);
//   auto cell = SimulatedCell::Start(o);
//   auto channel = grpc::CreateChannel((*cell)->job_address(), ...);
#pragma once

#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "services/inspection/core/groove_model.h"
#include "sim/cell/child_process.h"

namespace inkcell::cell {

/// Paths of the programs a cell run starts. The motion service is the production inkcell-motiond
/// on a veth pair (a raw socket, as on a real cell) and inkcell-motiond-sim, the same daemon with
/// the slave simulator inside, on the in-memory bus.
struct CellBinaries {
  std::string scand, pland, motiond, motiond_sim, inspectd, jobd, ecat_sim;
};

/// Looks for the programs next to `dir` (an installed layout: all in one directory) or in a
/// build tree where `dir` is <build>/tools/inkcell or <build>/tests. NOT_FOUND naming the first
/// program missing.
absl::StatusOr<CellBinaries> FindCellBinaries(const std::string& dir);

struct CellOptions {
  /// Created when missing: logs/, data/, camera/, jobs.db. It is also the scan and inspection
  /// services' file root and the job service's scan root: the scans a client names must lie
  /// beneath it.
  std::string workdir;
  CellBinaries bins;
  /// "auto" (veth when root and `ip` work, else in-memory), "veth" or "in-memory".
  std::string bus = "auto";
  double camera_wait_s = 120;  ///< how long inspection waits for the camera's images
  /// Pen speed on the curves, mm/s; 0 = the recipe's (100 mm/s for size 5). Tests use a faster
  /// one to keep the runs short.
  double ink_speed_mm_s = 0;
  double startup_timeout_s = 30;
  /// Every daemon serves Prometheus metrics on a free loopback port (--metrics-listen
  /// 127.0.0.1:0); metrics_addresses() says where.
  bool metrics = false;
  /// The job service over TLS with bearer tokens (its --tls-cert, --tls-key, --tokens); all
  /// three or none. The other services stay insecure on loopback.
  std::string job_tls_cert, job_tls_key, job_tokens;
  /// More arguments per program ("inkcell-scand", ..., "inkcell-jobd"), appended to its command
  /// line (a soak's --retention, --hold-dirs).
  std::map<std::string, std::vector<std::string>> extra_args;
  /// The station camera's calibration: written to WORKDIR/camera-calibration.json and given to
  /// the inspection service (--camera-calibration), which then judges each ball against the
  /// scan's grooves projected through it. The simulated camera must render through the same
  /// (SimCameraOptions::calibration). Unset: inspection from the images alone.
  std::optional<inspection::CameraCalibration> camera_calibration;
};

class SimulatedCell {
 public:
  /// Starts everything; on any failure what was started is stopped again, and the error names
  /// the program and the tail of its log.
  static absl::StatusOr<std::unique_ptr<SimulatedCell>> Start(const CellOptions& options);
  /// Stops every process (SIGTERM, then SIGKILL) and removes the network namespace.
  ~SimulatedCell();

  const std::string& job_address() const { return job_address_; }
  /// One line: "veth pair ikA1234 ⇄ ikB1234 (simulator in namespace inkcell-1234)" or
  /// "in-memory (the slave simulator runs inside inkcell-motiond-sim, on virtual time ...)".
  const std::string& bus_description() const { return bus_description_; }
  /// True for the veth bus (real frames on the wall clock), false for the in-process simulator
  /// on virtual time.
  bool bus_on_wall_clock() const { return bus_on_wall_clock_; }
  const std::string& camera_dir() const { return camera_dir_; }
  const std::string& store_path() const { return store_path_; }
  const std::string& logs_dir() const { return logs_dir_; }
  /// With options.metrics: program name ("inkcell-jobd", ...) → "HOST:PORT" of its metrics.
  const std::map<std::string, std::string>& metrics_addresses() const { return metrics_; }
  const std::string& motion_address() const { return motion_address_; }
  const std::string& inspection_address() const { return inspect_address_; }
  /// Program name → process id of the daemons running now (memory sampling).
  std::map<std::string, int> daemon_pids() const;

  /// kill -9 of the job service (crash tests). The store and the other services stay.
  void KillJobService();
  /// Starts the job service again (after KillJobService), on a new port; job_address() changes.
  absl::Status RestartJobService();
  /// kill -9 of a stage service — "inkcell-scand", "inkcell-pland", "inkcell-motiond" (either
  /// build) or "inkcell-inspectd" — and a start again on the same address, where the job service
  /// keeps calling it; the calls it had in hand are lost as in a crash. `extra` is appended to its
  /// command line for this start only (the simulator's --sim-faults). NOT_FOUND for another
  /// name; the start's error (its log's tail) when it does not come up.
  absl::Status RestartStage(const std::string& name, const std::vector<std::string>& extra = {});

 private:
  SimulatedCell() = default;
  absl::Status StartJobService();

  std::unique_ptr<ChildProcess>* StageSlot(const std::string& name);

  CellOptions options_;
  // Per stage slot name ("inkcell-scand", ...): the command line it was started with, its address
  // in place of port 0, and its log.
  std::map<std::string, std::vector<std::string>> stage_argv_;
  std::string netns_, veth_a_, veth_b_;
  std::unique_ptr<ChildProcess> ecat_sim_, scand_, pland_, motiond_, inspectd_, jobd_;
  std::string scan_address_, plan_address_, motion_address_, inspect_address_, job_address_;
  std::string bus_description_, camera_dir_, store_path_, logs_dir_;
  bool bus_on_wall_clock_ = false;
  std::string file_root_;  // the work dir: scand's and inspectd's file root, jobd's scan root
  std::map<std::string, std::string> metrics_;
};

}  // namespace inkcell::cell
