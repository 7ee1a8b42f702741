#include "services/motion/execution/execution_bus.h"

#include <utility>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/client_text.h"

namespace inkcell::motion_exec {

namespace ec = ::inkcell::ethercat;

namespace {

absl::Status BadBus(absl::string_view text, absl::string_view why) {
  return absl::InvalidArgumentError(
      absl::StrCat("--bus: '", ClientText(text), "' ", why, " (give 'raw:IFNAME' or 'sim')"));
}

}  // namespace

absl::StatusOr<BusSpec> ParseBusSpec(absl::string_view text) {
  if (text.empty()) return BadBus(text, "is empty: the bus must be named");
  if (text == "sim") return BusSpec{BusSpec::Kind::kSim, ""};
  if (absl::StartsWith(text, "raw:")) {
    const absl::string_view ifname = text.substr(4);
    if (ifname.empty()) return BadBus(text, "names no network interface after 'raw:'");
    // The kernel's limit (IFNAMSIZ 16 with the terminator) and its forbidden characters.
    if (ifname.size() > 15) return BadBus(text, "has an interface name longer than 15 characters");
    for (char c : ifname) {
      if (c == '/' || c == ':' || absl::ascii_isspace(static_cast<unsigned char>(c)) ||
          !absl::ascii_isprint(static_cast<unsigned char>(c))) {
        return BadBus(text, "has a character not allowed in an interface name");
      }
    }
    return BusSpec{BusSpec::Kind::kRaw, std::string(ifname)};
  }
  return BadBus(text, "is not a bus");
}

absl::Status TolerancePolicy::Validate() const {
  if (!(overrun_stop_cycles >= 1 && overrun_stop_cycles <= 10000)) {
    return absl::InvalidArgumentError(
        absl::StrCat("overrun_stop_cycles: ", overrun_stop_cycles, " is outside [1, 10000]"));
  }
  if (!(reply_timeout_cycles > 0 && reply_timeout_cycles < overrun_stop_cycles)) {
    return absl::InvalidArgumentError(
        absl::StrCat("reply_timeout_cycles: ", reply_timeout_cycles,
                     " is outside (0, overrun_stop_cycles = ", overrun_stop_cycles, ")"));
  }
  if (wkc_error_tolerance < 0 || wkc_error_tolerance > 100) {
    return absl::InvalidArgumentError(
        absl::StrCat("wkc_error_tolerance: ", wkc_error_tolerance, " is outside [0, 100]"));
  }
  return absl::OkStatus();
}

void TolerancePolicy::ApplyTo(ec::ExecutorOptions* o) const {
  o->reply_timeout_cycles = reply_timeout_cycles;
  o->overrun_stop_cycles = overrun_stop_cycles;
  o->wkc_error_tolerance = wkc_error_tolerance;
}

absl::Status BusOptions::Validate() const {
  absl::StatusOr<BusSpec> s = ParseBusSpec(spec);
  if (!s.ok()) return s.status();
  if (s->kind == BusSpec::Kind::kRaw) {
    if (!sim_faults.empty()) {
      return absl::InvalidArgumentError(
          "sim_faults: only with the in-process simulator (--bus sim)");
    }
    if (sim_paced) {
      return absl::InvalidArgumentError(
          "sim_paced: only with the in-process simulator (--bus sim)");
    }
  }
  if (io_slaves < 0 || io_slaves > 8) {
    return absl::InvalidArgumentError(absl::StrCat("io_slaves: ", io_slaves, " is outside 0–8"));
  }
  if (s->kind == BusSpec::Kind::kSim && simulator != nullptr) {
    return simulator->check_faults(sim_faults);
  }
  return absl::OkStatus();
}

ExecutionBus::~ExecutionBus() = default;

absl::StatusOr<std::unique_ptr<ExecutionBus>> ExecutionBus::Open(const BusOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  std::unique_ptr<ExecutionBus> b(new ExecutionBus());
  b->spec_ = *ParseBusSpec(options.spec);
  if (b->spec_.kind == BusSpec::Kind::kSim) {
    if (options.simulator == nullptr) {
      return absl::FailedPreconditionError(
          "--bus sim: this program has no slave simulator built in; name a network interface "
          "(raw:IFNAME)");
    }
    absl::StatusOr<std::unique_ptr<SimulatedBus>> sim = options.simulator->start(options);
    if (!sim.ok()) return sim.status();
    b->sim_ = *std::move(sim);
    b->transport_ = &b->sim_->transport();
    b->clock_ = &b->sim_->clock();
    b->name_ = "in-memory";
  } else {
    absl::StatusOr<std::unique_ptr<ec::FrameTransport>> t = ec::OpenRawSocket(b->spec_.interface);
    if (!t.ok()) return t.status();
    b->raw_ = *std::move(t);
    b->transport_ = b->raw_.get();
    b->name_ = b->spec_.interface;
  }
  return b;
}

std::string DescribeBus(const BusSpec& spec) {
  return spec.kind == BusSpec::Kind::kSim ? "in-process simulator, virtual time"
                                          : absl::StrCat("raw socket on ", spec.interface);
}

std::string ExecutionBus::Describe() const { return DescribeBus(spec_); }

void ExecutionBus::ApplyTo(ec::ExecutorOptions* o) {
  o->clock = clock_;
  if (simulated()) o->rt_priority = 0;
}

ec::MasterOptions ExecutionBus::master_options() {
  ec::MasterOptions mo;
  mo.clock = clock_;
  return mo;
}

std::vector<SimDriveState> ExecutionBus::SimDrives() const {
  return sim_ != nullptr ? sim_->Drives() : std::vector<SimDriveState>{};
}

}  // namespace inkcell::motion_exec
