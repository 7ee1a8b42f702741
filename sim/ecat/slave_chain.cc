#include "sim/ecat/slave_chain.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <numbers>
#include <thread>

#include "common/random.h"
#include "nlohmann/json.hpp"
#include "sim/ecat/drive_slave.h"
#include "sim/ecat/esc.h"
#include "sim/ecat/esi_device.h"
#include "sim/ecat/io_slave.h"

namespace inkcell::ecat_sim {

namespace e = ::inkcell::ethercat;
using e::Command;

namespace {

std::int64_t SteadyNowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

}  // namespace

absl::StatusOr<std::unique_ptr<SlaveChain>> SlaveChain::Create(const SimOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  std::vector<DeviceDescription> descriptions(
      static_cast<std::size_t>(options.drives + options.io));
  for (int i = 0; i < options.drives + options.io; ++i) {
    descriptions[static_cast<std::size_t>(i)] = ProfileDescription(options.ProfileAt(i), i);
  }
  for (const SimOptions::EsiSlave& e : options.esi_slaves) {
    absl::StatusOr<DeviceDescription> d = LoadEsiDescription(e, e.position < options.drives);
    if (!d.ok()) return d.status();
    descriptions[static_cast<std::size_t>(e.position)] = *std::move(d);
  }
  return std::unique_ptr<SlaveChain>(new SlaveChain(options, descriptions));
}

SlaveChain::SlaveChain(const SimOptions& options,
                       const std::vector<DeviceDescription>& descriptions)
    : options_(options) {
  for (int i = 0; i < options.drives; ++i) {
    auto d = std::make_unique<DriveSlave>(i, options, descriptions[static_cast<std::size_t>(i)]);
    drives_.push_back(d.get());
    slaves_.push_back(std::move(d));
  }
  for (int i = options.drives; i < options.drives + options.io; ++i) {
    auto io = std::make_unique<IoSlave>(descriptions[static_cast<std::size_t>(i)]);
    ios_.push_back(io.get());
    slaves_.push_back(std::move(io));
  }
  for (std::size_t i = 0; i < options.dc_drift_ppm.size(); ++i) {
    slaves_[i]->SetClockDrift(options.dc_drift_ppm[i]);
  }
  // A line: slave i sees the frame i hops after the master sent it; the last slave's closed port
  // 1 turns it round, so it comes back at port 1 of slave i after 2 (n − 1) − i hops.
  const auto n = static_cast<std::int64_t>(slaves_.size());
  for (std::int64_t i = 0; i < n; ++i) {
    EscPorts ports;
    ports.port1_linked = i + 1 < n;
    ports.port0_arrival_ns = i * options.dc_hop_delay_ns;
    ports.port1_arrival_ns = ports.port1_linked ? (2 * (n - 1) - i) * options.dc_hop_delay_ns : 0;
    slaves_[static_cast<std::size_t>(i)]->SetPorts(ports);
  }
  fault_done_.assign(options.faults.size(), false);
  live_.drives.resize(drives_.size());
  live_.io.resize(ios_.size());
  live_.slaves.resize(slaves_.size());
  Publish();
}

SlaveChain::~SlaveChain() = default;

DriveSlave& SlaveChain::drive(int axis) { return *drives_[static_cast<std::size_t>(axis)]; }
IoSlave& SlaveChain::io(int i) { return *ios_[static_cast<std::size_t>(i)]; }

void SlaveChain::CheckWatchdogs(std::int64_t now_ns) {
  now_ns_ = now_ns;
  for (auto& s : slaves_) {
    s->SetTime(now_ns);
    s->CheckWatchdog();
  }
}

void SlaveChain::ProcessFrame(e::Frame& frame, std::int64_t now_ns) {
  CheckWatchdogs(now_ns);
  for (e::Datagram& d : frame.datagrams) ProcessDatagram(d);
  frame.source[0] |= 0x02;  // as an ESC marks a frame it processed
  Publish();
}

void SlaveChain::ProcessDatagram(e::Datagram& d) {
  std::span<std::uint8_t> data(d.data);
  const std::uint16_t ado = d.ado();
  std::uint16_t adp = d.adp();
  int wkc = 0;
  std::vector<std::uint8_t> original;  // RW commands only
  auto read_write = [&](EmulatedEsc& s, bool or_data) {
    original.assign(d.data.begin(), d.data.end());
    const bool r = s.Read(ado, data, or_data);
    const bool w = s.Write(ado, original);
    wkc += (r ? 1 : 0) + (w ? 2 : 0);
  };
  switch (d.command) {
    case Command::kNop:
      return;
    case Command::kAprd:
    case Command::kApwr:
    case Command::kAprw:
    case Command::kArmw: {
      for (auto& s : slaves_) {
        if (adp == 0) {
          if (d.command == Command::kAprd || d.command == Command::kArmw) {
            wkc += s->Read(ado, data) ? 1 : 0;
          } else if (d.command == Command::kApwr) {
            wkc += s->Write(ado, data) ? 1 : 0;
          } else {
            read_write(*s, false);
          }
        } else if (d.command == Command::kArmw) {
          wkc += s->Write(ado, data) ? 1 : 0;  // every other slave writes
        }
        ++adp;
      }
      d.SetPhysical(adp, ado);
      break;
    }
    case Command::kFprd:
    case Command::kFpwr:
    case Command::kFprw:
    case Command::kFrmw: {
      bool reader_seen = false;
      for (auto& s : slaves_) {
        if (s->station_address() == adp && !reader_seen) {
          if (d.command == Command::kFprd || d.command == Command::kFrmw) {
            wkc += s->Read(ado, data) ? 1 : 0;
            reader_seen = d.command == Command::kFrmw;
          } else if (d.command == Command::kFpwr) {
            wkc += s->Write(ado, data) ? 1 : 0;
          } else {
            read_write(*s, false);
          }
        } else if (d.command == Command::kFrmw) {
          wkc += s->Write(ado, data) ? 1 : 0;  // every other slave writes
        }
      }
      break;
    }
    case Command::kBrd:
    case Command::kBwr:
    case Command::kBrw:
      for (auto& s : slaves_) {
        if (d.command == Command::kBrd) {
          wkc += s->Read(ado, data, /*or_data=*/true) ? 1 : 0;
        } else if (d.command == Command::kBwr) {
          wkc += s->Write(ado, data) ? 1 : 0;
        } else {
          read_write(*s, true);
        }
        ++adp;
      }
      d.SetPhysical(adp, ado);
      break;
    case Command::kLrd:
    case Command::kLwr:
    case Command::kLrw: {
      const bool lrw = d.command == Command::kLrw;
      if (lrw) BeforeLrw();
      for (auto& s : slaves_) wkc += s->Logical(d.command, d.address, data);
      if (lrw) AfterLrw();
      break;
    }
  }
  d.wkc = static_cast<std::uint16_t>(d.wkc + wkc);
}

void SlaveChain::BeforeLrw() {
  ++live_.lrw_count;
  bool all_op = true;
  for (auto& s : slaves_) all_op = all_op && s->al_state() == e::AlState::kOp;
  if (all_op) ++live_.lrw_in_op;
  if (live_.enabled_lrw < 0) {
    bool all_enabled = true;
    for (DriveSlave* d : drives_) {
      all_enabled = all_enabled && d->model().state() == Cia402State::kOperationEnabled;
    }
    if (!all_enabled) return;
    live_.enabled_lrw = 0;
  } else {
    ++live_.enabled_lrw;
  }
  for (std::size_t i = 0; i < options_.faults.size(); ++i) {
    if (!fault_done_[i] && options_.faults[i].at_lrw <= live_.enabled_lrw) {
      fault_done_[i] = true;
      FireFault(options_.faults[i]);
    }
  }
}

bool SlaveChain::TakeBurstDrop() {
  if (burst_drops_left_ <= 0) return false;
  --burst_drops_left_;
  ++live_.frames_dropped;
  return true;
}

void SlaveChain::AfterLrw() {
  for (auto& s : slaves_) s->Cycle();
}

void SlaveChain::FireFault(const FaultSpec& f) {
  switch (f.kind) {
    case FaultKind::kDriveFault:
      drives_[static_cast<std::size_t>(f.target - 1)]->model().InjectFault(drive_error::kInjected);
      break;
    case FaultKind::kStall:
      drives_[static_cast<std::size_t>(f.target - 1)]->model().SetStalled(true);
      break;
    case FaultKind::kSafeOp:
      slaves_[static_cast<std::size_t>(f.target - 1)]->ApplicationError(e::AlState::kSafeOp,
                                                                        e::al_code::kSmWatchdog);
      break;
    case FaultKind::kEstop:
      for (IoSlave* io : ios_) io->SetEstop(true);
      break;
    case FaultKind::kDelay:
      reply_delay_ms_ = f.target;
      break;
    case FaultKind::kDrop:
      burst_drops_left_ = f.target;
      break;
  }
  live_.faults_fired.push_back({f.ToString(), live_.enabled_lrw});
}

void SlaveChain::Publish() {
  const double rad_per_count =
      2.0 * std::numbers::pi / static_cast<double>(options_.counts_per_rev);
  for (std::size_t i = 0; i < drives_.size(); ++i) {
    DriveSlave& d = *drives_[i];
    DriveStats& s = live_.drives[i];
    s.axis = static_cast<int>(i) + 1;
    s.position_counts = d.model().position_actual();
    s.position_rad = s.position_counts * rad_per_count;
    s.max_following_error_counts = d.max_following_error();
    s.max_following_error_rad = s.max_following_error_counts * rad_per_count;
    s.statusword = d.model().statusword();
    s.error_code = d.model().error_code();
    s.state = Cia402StateName(d.model().state());
  }
  live_.valve_on_transitions = 0;
  live_.valve_on_cycles = 0;
  for (std::size_t i = 0; i < ios_.size(); ++i) {
    IoStats& s = live_.io[i];
    s.valve_on = ios_[i]->valve_on();
    s.valve_on_transitions = ios_[i]->valve_on_transitions();
    s.valve_on_cycles = ios_[i]->valve_on_cycles();
    s.estop = ios_[i]->estop();
    live_.valve_on_transitions += s.valve_on_transitions;
    live_.valve_on_cycles += s.valve_on_cycles;
  }
  for (std::size_t i = 0; i < slaves_.size(); ++i) {
    SlaveAlStats& s = live_.slaves[i];
    s.position = static_cast<int>(i);
    s.station_address = slaves_[i]->station_address();
    s.state = slaves_[i]->al_state();
    s.error = slaves_[i]->al_error();
    s.al_code = slaves_[i]->al_code();
  }
  std::lock_guard<std::mutex> lock(mu_);
  published_ = live_;
}

SimStats SlaveChain::Stats() const {
  std::lock_guard<std::mutex> lock(mu_);
  return published_;
}

absl::Status SlaveChain::Serve(e::FrameTransport& transport, const std::atomic<bool>& stop) {
  std::array<std::uint8_t, e::kMaxFrameBytes> buf{};
  std::vector<std::uint8_t> out;
  out.reserve(e::kMaxFrameBytes);
  e::Frame frame;
  Rng drop_rng(options_.seed, /*stream=*/0xD809);
  while (!stop.load(std::memory_order_relaxed)) {
    absl::StatusOr<std::size_t> n = transport.Receive(buf, absl::Milliseconds(10));
    const std::int64_t now = SteadyNowNs();
    if (!n.ok()) {
      if (absl::IsDeadlineExceeded(n.status())) {
        CheckWatchdogs(now);
        Publish();
        continue;
      }
      Publish();
      return n.status();
    }
    ++live_.frames_seen;
    if (TakeBurstDrop()) {
      CheckWatchdogs(now);
      Publish();
      continue;
    }
    if (options_.drop_rate > 0.0 && drop_rng.Uniform() < options_.drop_rate) {
      ++live_.frames_dropped;
      CheckWatchdogs(now);
      Publish();
      continue;
    }
    if (!e::DecodeFrameInto(std::span<const std::uint8_t>(buf.data(), *n), frame).ok()) {
      ++live_.frames_malformed;
      Publish();
      continue;
    }
    ProcessFrame(frame, now);
    if (reply_delay_ms_ > 0) {
      ++live_.frames_delayed;
      std::this_thread::sleep_for(std::chrono::milliseconds(reply_delay_ms_));
    }
    if (absl::Status s = e::EncodeFrameInto(frame, out); !s.ok()) {
      ++live_.frames_malformed;  // cannot happen for a frame that decoded; counted, not sent
      Publish();
      continue;
    }
    ++live_.frames_answered;  // counted before the send, so a reader that got the reply sees it
    Publish();
    if (absl::Status s = transport.Send(out); !s.ok()) {
      --live_.frames_answered;
      Publish();
      return s;
    }
  }
  Publish();
  return absl::OkStatus();
}

std::string StatsToJson(const SimStats& s, std::int64_t counts_per_rev) {
  nlohmann::json j;
  j["counts_per_rev"] = counts_per_rev;
  j["frames_seen"] = s.frames_seen;
  j["frames_answered"] = s.frames_answered;
  j["frames_dropped"] = s.frames_dropped;
  j["frames_malformed"] = s.frames_malformed;
  j["frames_delayed"] = s.frames_delayed;
  j["lrw_count"] = s.lrw_count;
  j["lrw_in_op"] = s.lrw_in_op;
  j["enabled_lrw"] = s.enabled_lrw;
  nlohmann::json drives = nlohmann::json::array();
  std::int32_t max_fe = 0;
  for (const DriveStats& d : s.drives) {
    drives.push_back({{"axis", d.axis},
                      {"position_counts", d.position_counts},
                      {"position_rad", d.position_rad},
                      {"max_following_error_counts", d.max_following_error_counts},
                      {"max_following_error_rad", d.max_following_error_rad},
                      {"statusword", d.statusword},
                      {"error_code", d.error_code},
                      {"state", d.state}});
    max_fe = std::max(max_fe, d.max_following_error_counts);
  }
  j["drives"] = drives;
  j["max_following_error_counts"] = max_fe;
  j["max_following_error_rad"] =
      max_fe * 2.0 * std::numbers::pi / static_cast<double>(counts_per_rev);
  nlohmann::json io = nlohmann::json::array();
  bool valve_on = false;
  for (const IoStats& x : s.io) {
    io.push_back({{"valve_on", x.valve_on},
                  {"valve_on_transitions", x.valve_on_transitions},
                  {"valve_on_cycles", x.valve_on_cycles},
                  {"estop", x.estop}});
    valve_on = valve_on || x.valve_on;
  }
  j["io"] = io;
  j["valve_on"] = valve_on;
  j["valve_on_transitions"] = s.valve_on_transitions;
  j["valve_on_cycles"] = s.valve_on_cycles;
  nlohmann::json faults = nlohmann::json::array();
  for (const FiredFault& f : s.faults_fired) faults.push_back({{"spec", f.spec}, {"lrw", f.lrw}});
  j["faults_fired"] = faults;
  nlohmann::json slaves = nlohmann::json::array();
  for (const SlaveAlStats& x : s.slaves) {
    slaves.push_back({{"position", x.position},
                      {"station_address", x.station_address},
                      {"al_state", e::AlStateName(x.state)},
                      {"al_error", x.error},
                      {"al_code", x.al_code}});
  }
  j["slaves"] = slaves;
  return j.dump(2) + "\n";
}

}  // namespace inkcell::ecat_sim
