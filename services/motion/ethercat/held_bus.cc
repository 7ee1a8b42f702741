#include "services/motion/ethercat/held_bus.h"

#include <cstdlib>

#include "absl/strings/str_format.h"
#include "services/motion/ethercat/cia402.h"

namespace inkcell::ethercat {

namespace {

Clock& HoldClock(const ExecutorOptions& o) {
  return o.clock != nullptr ? *o.clock : DefaultMonotonicClock();
}

// One exchange with every drive at `cw` and the held target, valve off; the cycle's deadline
// first. The status of the exchange.
absl::StatusOr<CycleResult> HoldExchange(EthercatBus& bus, HeldBus& held, const ExecutorOptions& o,
                                         std::uint16_t cw) {
  Clock& clock = HoldClock(o);
  const auto cycle_ns = static_cast<std::int64_t>(held.cfg.cycle_ns);
  if (held.next_cycle_ns == 0) held.next_cycle_ns = clock.NowNs() + cycle_ns;
  clock.SleepUntilNs(held.next_cycle_ns);
  const std::int64_t wake = clock.NowNs();
  // Late: the next deadline from now, no burst to catch up.
  held.next_cycle_ns =
      (wake - held.next_cycle_ns > cycle_ns ? wake : held.next_cycle_ns) + cycle_ns;
  CellImage& im = *held.image;
  for (int j = 0; j < im.drives(); ++j) im.SetDrive(j, cw, held.hold_counts[j]);
  im.SetValve(false);
  return bus.Exchange(im.outputs(), im.inputs());
}

}  // namespace

void HoldCycle(EthercatBus& bus, HeldBus& held, const ExecutorOptions& o) {
  if (!held.in_op || held.image == nullptr) return;
  const absl::StatusOr<CycleResult> cr = HoldExchange(bus, held, o, cia402::kCwEnableOperation);
  ++held.hold_cycles;
  std::string why;
  if (!cr.ok()) {
    why = absl::StrFormat("no reply (%s)", cr.status().message());
  } else if (cr->al_status_read && cr->al_status != static_cast<std::uint16_t>(AlState::kOp)) {
    // Before the working counter: a slave out of OP also lowers it.
    why = absl::StrFormat("a slave left OP (AL status 0x%04x)", cr->al_status);
  } else if (cr->wkc != bus.ExpectedWkc()) {
    why = absl::StrFormat("working counter %d, expected %d", cr->wkc, bus.ExpectedWkc());
  } else if (held.image->Estop()) {
    why = "e-stop";
  } else {
    const CellImage& im = *held.image;
    for (int j = 0; j < im.drives() && why.empty(); ++j) {
      const DriveInputs in = im.Drive(j);
      const std::int64_t fe = std::abs(static_cast<std::int64_t>(in.following_error_counts));
      if ((in.statusword & cia402::kSwFault) ||
          DecodeStatusword(in.statusword) != DriveState::kOperationEnabled) {
        why =
            absl::StrFormat("q%d left Operation enabled (statusword 0x%04x)", j + 1, in.statusword);
      } else if ((in.statusword & cia402::kSwFollowingError) ||
                 fe > held.cfg.Drive(j).following_error_window_counts) {
        why = absl::StrFormat("q%d following error %d counts", j + 1, in.following_error_counts);
      }
    }
  }
  if (!why.empty()) DropHeld(bus, held, o, "hold: " + why);
}

void DropHeld(EthercatBus& bus, HeldBus& held, const ExecutorOptions& o,
              const std::string& reason) {
  if (held.image != nullptr) {
    for (int k = 0; k < o.quick_stop_budget_cycles; ++k) {
      const absl::StatusOr<CycleResult> cr = HoldExchange(bus, held, o, cia402::kCwQuickStop);
      if (!cr.ok()) continue;
      bool still = true;
      for (int j = 0; j < held.image->drives(); ++j) {
        still &= DecodeStatusword(held.image->Drive(j).statusword) != DriveState::kOperationEnabled;
      }
      if (still) break;
    }
    for (int k = 0; k < o.disable_cycles; ++k) {
      (void)HoldExchange(bus, held, o, cia402::kCwDisableVoltage);
    }
  }
  (void)bus.RequestState(kAllSlaves, AlState::kInit);
  held.in_op = false;
  held.next_cycle_ns = 0;
  if (!reason.empty()) held.dropped = reason;
}

}  // namespace inkcell::ethercat
