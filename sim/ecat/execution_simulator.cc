#include "sim/ecat/execution_simulator.h"

#include <memory>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "sim/ecat/in_process_bus.h"

namespace inkcell::ecat_sim {
namespace {

absl::StatusOr<std::vector<FaultSpec>> ParseFaults(absl::string_view text) {
  std::vector<FaultSpec> out;
  for (absl::string_view f : absl::StrSplit(text, ';', absl::SkipWhitespace())) {
    absl::StatusOr<FaultSpec> spec = ParseFaultSpec(f);
    if (!spec.ok()) {
      return absl::InvalidArgumentError(absl::StrCat("sim_faults: ", spec.status().message()));
    }
    out.push_back(*spec);
  }
  return out;
}

class Running : public motion_exec::SimulatedBus {
 public:
  explicit Running(std::unique_ptr<InProcessBus> bus) : bus_(std::move(bus)) {}
  ethercat::FrameTransport& transport() override { return bus_->transport(); }
  ethercat::Clock& clock() override { return bus_->clock(); }
  std::vector<motion_exec::SimDriveState> Drives() const override {
    std::vector<motion_exec::SimDriveState> out;
    for (const DriveStats& d : bus_->Stats().drives) out.push_back({d.statusword, d.position_rad});
    return out;
  }

 private:
  std::unique_ptr<InProcessBus> bus_;
};

}  // namespace

const motion_exec::Simulator& ExecutionSimulator() {
  static const motion_exec::Simulator* sim = new motion_exec::Simulator{
      .check_faults = [](absl::string_view faults) { return ParseFaults(faults).status(); },
      .start = [](const motion_exec::BusOptions& o)
          -> absl::StatusOr<std::unique_ptr<motion_exec::SimulatedBus>> {
        SimOptions so;
        so.io = o.io_slaves;
        absl::StatusOr<std::vector<FaultSpec>> faults = ParseFaults(o.sim_faults);
        if (!faults.ok()) return faults.status();
        so.faults = *std::move(faults);
        // Virtual time: an execution runs as fast as the CPU allows, its feedback the same as on
        // the wall clock, and a busy host cannot make a cycle late.
        absl::StatusOr<std::unique_ptr<InProcessBus>> bus =
            InProcessBus::Start(so, o.sim_paced ? SimTime::kVirtualPaced : SimTime::kVirtual);
        if (!bus.ok()) return bus.status();
        return std::make_unique<Running>(*std::move(bus));
      }};
  return *sim;
}

}  // namespace inkcell::ecat_sim
