#include "sim/cell/simulated_cell.h"

#include <signal.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>

#include "absl/strings/str_cat.h"
#include "common/file_util.h"
#include "common/status_macros.h"

namespace inkcell::cell {

namespace fs = std::filesystem;

namespace {

int Sh(const std::string& cmd) { return std::system((cmd + " >/dev/null 2>&1").c_str()); }

// "listening on HOST:PORT ..." → "HOST:PORT".
std::string AddressOf(const ChildProcess& p) {
  std::string rest = p.ready_line().substr(std::string("listening on ").size());
  return rest.substr(0, rest.find(' '));
}

// "listening on HOST:PORT (metrics on HOST2:PORT2) ..." → "HOST2:PORT2", or "".
std::string MetricsAddressOf(const ChildProcess& p) {
  const std::string key = "(metrics on ";
  const std::size_t at = p.ready_line().find(key);
  if (at == std::string::npos) return "";
  const std::string rest = p.ready_line().substr(at + key.size());
  return rest.substr(0, rest.find(')'));
}

}  // namespace

absl::StatusOr<CellBinaries> FindCellBinaries(const std::string& dir) {
  fs::path d = fs::absolute(dir);
  if (!d.has_filename()) d = d.parent_path();  // "DIR/" as "DIR": the build tree is above it
  struct Want {
    std::string* out;
    const char* name;
    std::vector<fs::path> tree;  // build-tree locations relative to <build>
  };
  CellBinaries b;
  const std::vector<Want> wants = {
      {&b.scand, "inkcell-scand", {"services/scan/server"}},
      {&b.pland, "inkcell-pland", {"services/planning/server"}},
      {&b.motiond, "inkcell-motiond", {"services/motion/server"}},
      {&b.motiond_sim, "inkcell-motiond-sim", {"sim/ecat"}},
      {&b.inspectd, "inkcell-inspectd", {"services/inspection/server"}},
      {&b.jobd, "inkcell-jobd", {"services/job/server"}},
      {&b.ecat_sim, "inkcell-ecat-sim", {"sim/ecat"}},
  };
  // <build>/tools/inkcell → <build>; <build>/tests → <build>.
  std::vector<fs::path> roots = {d, d.parent_path(), d.parent_path().parent_path()};
  for (const Want& w : wants) {
    std::error_code ec;
    bool found = false;
    if (fs::is_regular_file(d / w.name, ec)) {
      *w.out = (d / w.name).string();
      found = true;
    }
    for (const fs::path& root : roots) {
      for (const fs::path& sub : w.tree) {
        if (!found && fs::is_regular_file(root / sub / w.name, ec)) {
          *w.out = (root / sub / w.name).string();
          found = true;
        }
      }
    }
    if (!found) {
      return absl::NotFoundError(absl::StrCat(
          w.name, " not found next to ", d.string(),
          " or in its build tree (build it: cmake --build BUILD --target ", w.name, ")"));
    }
  }
  return b;
}

absl::StatusOr<std::unique_ptr<SimulatedCell>> SimulatedCell::Start(const CellOptions& o) {
  std::unique_ptr<SimulatedCell> c(new SimulatedCell());
  c->options_ = o;
  const fs::path w = fs::absolute(o.workdir);
  std::error_code ec;
  for (const char* sub : {"logs", "data/scan", "data/planning", "data/motion", "camera"}) {
    fs::create_directories(w / sub, ec);
    if (ec) {
      return absl::PermissionDeniedError(
          absl::StrCat("workdir: cannot create ", (w / sub).string(), ": ", ec.message()));
    }
  }
  c->file_root_ = w.lexically_normal().string();
  while (c->file_root_.size() > 1 && c->file_root_.back() == '/') c->file_root_.pop_back();
  c->logs_dir_ = (w / "logs").string();
  c->camera_dir_ = (w / "camera").string();
  c->store_path_ = (w / "jobs.db").string();
  const absl::Duration timeout = absl::Seconds(o.startup_timeout_s);
  auto log = [&](const char* name) { return (w / "logs" / (std::string(name) + ".log")).string(); };
  const bool daemon_metrics = o.metrics;
  auto spawn = [&](std::unique_ptr<ChildProcess>* out, std::vector<std::string> argv,
                   const char* name, const std::string& ready) -> absl::Status {
    const bool daemon = ready == "listening on ";
    if (auto extra = o.extra_args.find(name); extra != o.extra_args.end()) {
      argv.insert(argv.end(), extra->second.begin(), extra->second.end());
    }
    if (daemon && daemon_metrics) argv.insert(argv.end(), {"--metrics-listen", "127.0.0.1:0"});
    absl::StatusOr<std::unique_ptr<ChildProcess>> p =
        ChildProcess::Spawn(argv, log(name), ready, timeout);
    if (!p.ok()) return p.status();
    *out = *std::move(p);
    if (daemon && daemon_metrics) c->metrics_[name] = MetricsAddressOf(**out);
    if (daemon) {
      // Restarted on the address it got: the job service has it on its command line.
      for (std::size_t i = 0; i + 1 < argv.size(); ++i) {
        if (argv[i] == "--listen") argv[i + 1] = AddressOf(**out);
      }
      c->stage_argv_[name] = std::move(argv);
    }
    return absl::OkStatus();
  };

  // The bus.
  bool veth = false;
  if (o.bus == "veth" || o.bus == "auto") {
    const bool can = ::geteuid() == 0 && Sh("command -v ip") == 0;
    if (!can && o.bus == "veth") {
      return absl::FailedPreconditionError(
          "bus: a veth pair needs root and iproute2 (ip); use --bus in-memory");
    }
    if (can) {
      const std::string id = std::to_string(::getpid() % 100000);
      c->netns_ = "inkcell-" + id;
      c->veth_a_ = "ikA" + id;
      c->veth_b_ = "ikB" + id;
      const bool ok = Sh("ip netns add " + c->netns_) == 0 &&
                      Sh(absl::StrCat("ip link add ", c->veth_a_, " type veth peer name ",
                                      c->veth_b_, " netns ", c->netns_)) == 0 &&
                      Sh("sysctl -qw net.ipv6.conf." + c->veth_a_ + ".disable_ipv6=1") == 0 &&
                      Sh("ip netns exec " + c->netns_ + " sysctl -qw net.ipv6.conf." + c->veth_b_ +
                         ".disable_ipv6=1") == 0 &&
                      Sh("ip link set " + c->veth_a_ + " up") == 0 &&
                      Sh("ip -n " + c->netns_ + " link set " + c->veth_b_ + " up") == 0;
      if (ok) {
        veth = true;
      } else if (o.bus == "veth") {
        return absl::FailedPreconditionError("bus: could not create the namespace and veth pair");
      } else {
        Sh("ip netns del " + c->netns_);
        c->netns_.clear();
      }
    }
  }
  if (veth) {
    // The simulator in its namespace, scheduled real-time when chrt is there (a busy 2-core
    // machine otherwise delays its replies past the bus cycle).
    std::vector<std::string> argv = {"/usr/bin/env", "ip", "netns", "exec", c->netns_};
    if (Sh("command -v chrt") == 0) argv.insert(argv.end(), {"chrt", "-f", "70"});
    argv.insert(argv.end(), {o.bins.ecat_sim, "--interface", c->veth_b_});
    INKCELL_RETURN_IF_ERROR(spawn(&c->ecat_sim_, argv, "inkcell-ecat-sim", "inkcell-ecat-sim:"));
    c->bus_description_ = absl::StrCat("veth pair ", c->veth_a_, " <-> ", c->veth_b_,
                                       " (the slave simulator in network namespace ", c->netns_,
                                       ", the master in inkcell-motiond)");
    c->bus_on_wall_clock_ = true;
  } else {
    c->bus_description_ =
        o.bus == "in-memory"
            ? "in-memory (as asked): the slave simulator runs inside inkcell-motiond-sim, on "
              "virtual time"
            : "in-memory: the slave simulator runs inside inkcell-motiond-sim, on virtual time "
              "(no veth pair: that needs root and iproute2)";
  }

  const std::string data = (w / "data").string();
  INKCELL_RETURN_IF_ERROR(spawn(&c->scand_,
                                {o.bins.scand, "--listen", "127.0.0.1:0", "--data-dir",
                                 data + "/scan", "--file-root", c->file_root_},
                                "inkcell-scand", "listening on "));
  c->scan_address_ = AddressOf(*c->scand_);
  INKCELL_RETURN_IF_ERROR(spawn(&c->pland_,
                                {o.bins.pland, "--listen", "127.0.0.1:0", "--data-dir",
                                 data + "/planning", "--scan-data", data + "/scan"},
                                "inkcell-pland", "listening on "));
  c->plan_address_ = AddressOf(*c->pland_);
  // On the veth pair the production daemon (no simulator linked) drives a raw socket; in memory
  // the simulator runs inside inkcell-motiond-sim.
  const std::string& motiond = veth ? o.bins.motiond : o.bins.motiond_sim;
  const char* motiond_name = veth ? "inkcell-motiond" : "inkcell-motiond-sim";
  std::vector<std::string> motion = {motiond,           "--listen",       "127.0.0.1:0",
                                     "--data-dir",      data + "/motion", "--plan-data",
                                     data + "/planning"};
  if (veth) {
    // A simulated wire on a shared, busy 2-core machine: replies now and then come 5–15 ms
    // late (the simulator did get the frame; its answer waits for the CPU). So the master waits
    // 2 cycles for a reply and tolerates 25 such cycles in a row (50 ms, half the drives' SM
    // watchdog). A real cell runs the master on an isolated core with the defaults (0.9 cycle,
    // no tolerance).
    motion.insert(motion.end(), {"--bus", "raw:" + c->veth_a_, "--rt-priority", "60",
                                 "--reply-timeout-cycles", "2", "--wkc-error-tolerance", "25"});
  } else {
    motion.insert(motion.end(), {"--bus", "sim"});  // the simulator inside the motion service
  }
  INKCELL_RETURN_IF_ERROR(spawn(&c->motiond_, motion, motiond_name, "listening on "));
  c->motion_address_ = AddressOf(*c->motiond_);
  std::vector<std::string> inspect = {o.bins.inspectd, "--listen", "127.0.0.1:0", "--file-root",
                                      c->file_root_};
  if (o.camera_calibration) {
    const std::string cal = (w / "camera-calibration.json").string();
    INKCELL_RETURN_IF_ERROR(
        WriteFileAtomic(cal, inspection::CameraCalibrationJson(*o.camera_calibration)));
    inspect.insert(inspect.end(), {"--camera-calibration", cal});
  }
  INKCELL_RETURN_IF_ERROR(spawn(&c->inspectd_, inspect, "inkcell-inspectd", "listening on "));
  c->inspect_address_ = AddressOf(*c->inspectd_);
  INKCELL_RETURN_IF_ERROR(c->StartJobService());
  return c;
}

std::map<std::string, int> SimulatedCell::daemon_pids() const {
  std::map<std::string, int> out;
  for (const auto& [name, p] :
       {std::pair{"inkcell-scand", &scand_}, std::pair{"inkcell-pland", &pland_},
        std::pair{"inkcell-motiond", &motiond_}, std::pair{"inkcell-inspectd", &inspectd_},
        std::pair{"inkcell-jobd", &jobd_}}) {
    if (*p != nullptr) out[name] = (*p)->pid();
  }
  return out;
}

absl::Status SimulatedCell::StartJobService() {
  std::vector<std::string> argv = {options_.bins.jobd,
                                   "--listen",
                                   "127.0.0.1:0",
                                   "--store",
                                   store_path_,
                                   "--ink-speed-mm-s",
                                   std::to_string(options_.ink_speed_mm_s),
                                   "--scan",
                                   scan_address_,
                                   "--planning",
                                   plan_address_,
                                   "--motion",
                                   motion_address_,
                                   "--inspection",
                                   inspect_address_,
                                   "--camera-dir",
                                   camera_dir_,
                                   "--camera-wait-s",
                                   std::to_string(options_.camera_wait_s),
                                   "--scan-root",
                                   file_root_};
  if (options_.metrics) argv.insert(argv.end(), {"--metrics-listen", "127.0.0.1:0"});
  if (auto extra = options_.extra_args.find("inkcell-jobd"); extra != options_.extra_args.end()) {
    argv.insert(argv.end(), extra->second.begin(), extra->second.end());
  }
  if (!options_.job_tls_cert.empty()) {
    argv.insert(argv.end(), {"--tls-cert", options_.job_tls_cert, "--tls-key", options_.job_tls_key,
                             "--tokens", options_.job_tokens});
  }
  absl::StatusOr<std::unique_ptr<ChildProcess>> p =
      ChildProcess::Spawn(argv, logs_dir_ + "/inkcell-jobd.log", "listening on ",
                          absl::Seconds(options_.startup_timeout_s));
  if (!p.ok()) return p.status();
  jobd_ = *std::move(p);
  job_address_ = AddressOf(*jobd_);
  if (options_.metrics) metrics_["inkcell-jobd"] = MetricsAddressOf(*jobd_);
  return absl::OkStatus();
}

void SimulatedCell::KillJobService() {
  if (jobd_ == nullptr) return;
  jobd_->Signal(SIGKILL);
  (void)jobd_->Wait(absl::Seconds(10));
  jobd_.reset();
}

absl::Status SimulatedCell::RestartJobService() {
  KillJobService();
  return StartJobService();
}

std::unique_ptr<ChildProcess>* SimulatedCell::StageSlot(const std::string& name) {
  if (name == "inkcell-scand") return &scand_;
  if (name == "inkcell-pland") return &pland_;
  if (name == "inkcell-motiond" || name == "inkcell-motiond-sim") return &motiond_;
  if (name == "inkcell-inspectd") return &inspectd_;
  return nullptr;
}

absl::Status SimulatedCell::RestartStage(const std::string& name,
                                         const std::vector<std::string>& extra) {
  std::unique_ptr<ChildProcess>* slot = StageSlot(name);
  auto it = stage_argv_.end();
  for (auto a = stage_argv_.begin(); a != stage_argv_.end(); ++a) {
    if (StageSlot(a->first) == slot) it = a;
  }
  if (slot == nullptr || it == stage_argv_.end()) {
    return absl::NotFoundError(absl::StrCat("RestartStage: no stage service named ", name));
  }
  if (*slot != nullptr) {
    (*slot)->Signal(SIGKILL);
    (void)(*slot)->Wait(absl::Seconds(10));
    slot->reset();
  }
  std::vector<std::string> argv = it->second;
  argv.insert(argv.end(), extra.begin(), extra.end());
  absl::StatusOr<std::unique_ptr<ChildProcess>> p =
      ChildProcess::Spawn(argv, logs_dir_ + "/" + it->first + ".log", "listening on ",
                          absl::Seconds(options_.startup_timeout_s));
  if (!p.ok()) return p.status();
  *slot = *std::move(p);
  if (options_.metrics) metrics_[it->first] = MetricsAddressOf(**slot);
  return absl::OkStatus();
}

SimulatedCell::~SimulatedCell() {
  // The job service first (it calls the others), the motion service before the bus.
  jobd_.reset();
  inspectd_.reset();
  motiond_.reset();
  pland_.reset();
  scand_.reset();
  ecat_sim_.reset();
  if (!netns_.empty()) Sh("ip netns del " + netns_);
}

}  // namespace inkcell::cell
