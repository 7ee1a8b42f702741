#include "services/motion/ethercat/stop_text.h"

#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "services/motion/ethercat/cia402.h"
#include "services/motion/ethercat/frame.h"
#include "services/motion/ethercat/registers.h"
#include "services/motion/ethercat/sdo_client.h"

namespace inkcell::ethercat {

std::string StopText(EthercatBus& bus, const StopEvent& stop, bool stop_confirmed,
                     const std::vector<SlaveInfo>& slaves, const BusConfig& cfg,
                     const ExecutorOptions& options) {
  const int axis = stop.axis;
  const int slave = axis >= 0 ? cfg.SlaveOfAxis(axis) : -1;
  const std::string slave_name = slave >= 0 && slave < static_cast<int>(slaves.size())
                                     ? SlaveName(slave, slaves[slave].station)
                                     : "no slave";
  std::string text;
  switch (stop.reason) {
    case StopReason::kNone:
      return text;
    case StopReason::kDriveFault: {
      if (stop.enable_failed) {
        text = absl::StrCat("drives did not reach Operation enabled within ",
                            options.enable_timeout_cycles, " cycles");
        break;
      }
      std::string code;
      if (slave >= 0) {
        absl::StatusOr<std::vector<std::uint8_t>> e = bus.SdoUpload(slave, obj::kErrorCode, 0);
        code = e.ok() && e->size() >= 2
                   ? absl::StrFormat(", error code 0x603F = 0x%04x", GetU16(e->data()))
                   : absl::StrCat(", error code unreadable: ", e.status().message());
      }
      const auto sw = static_cast<std::uint16_t>(stop.value);
      text = absl::StrFormat(
          "drive q%d (%s) left Operation enabled: statusword 0x%04x (%s%s)%s", axis + 1, slave_name,
          sw, DriveStateName(DecodeStatusword(sw)),
          StatuswordFaults(sw).empty() ? "" : absl::StrCat(", ", StatuswordFaults(sw)), code);
      break;
    }
    case StopReason::kFollowingError:
      text = absl::StrFormat(
          "following error on q%d (%s): %d counts (%.5f rad), window %u counts for %d ms", axis + 1,
          slave_name, stop.value, stop.value / options.counts_per_rad[axis],
          cfg.Drive(axis).following_error_window_counts, options.following_error_timeout_ms);
      break;
    case StopReason::kSlaveLeftOp: {
      text = absl::StrFormat("a slave left OP (AL status OR 0x%04x)",
                             static_cast<unsigned>(stop.value));
      for (int i = 0; i < static_cast<int>(slaves.size()); ++i) {
        absl::StatusOr<SlaveState> st = bus.ReadState(i);
        if (st.ok() && (st->state != AlState::kOp || st->error)) {
          text =
              absl::StrFormat("%s left OP: now %s%s, AL status code 0x%04x %s",
                              SlaveName(i, slaves[i].station), AlStateName(st->state),
                              st->error ? " with error" : "", st->al_code, AlCodeText(st->al_code));
          break;
        }
      }
      break;
    }
    case StopReason::kEstop: {
      // The e-stop inputs the chain has (which one was set the image does not say).
      std::string inputs;
      const std::vector<SlaveSpec> chain = cfg.Chain();
      for (std::size_t i = 0; i < chain.size() && i < slaves.size(); ++i) {
        if (chain[i].role == SlaveRole::kAxis || chain[i].estop_bit < 0) continue;
        absl::StrAppend(&inputs, inputs.empty() ? "" : ", ",
                        SlaveName(static_cast<int>(i), slaves[i].station), " input bit ",
                        chain[i].estop_bit);
      }
      text = absl::StrCat("e-stop input pressed (", inputs, ")");
      break;
    }
    case StopReason::kClientStop:
      text = "stop requested by the client";
      break;
    case StopReason::kWkcError:
      text = absl::StrCat("working counter ", stop.value, ", expected ", bus.ExpectedWkc());
      break;
    case StopReason::kLostFrame:
      text = absl::StrCat("cyclic frame lost or late (no reply within ",
                          options.reply_timeout_cycles, " cycle); ", bus.StatsText());
      break;
    case StopReason::kCycleOverrun:
      text = absl::StrFormat("cycle thread woke %.1f ms late (limit %.1f cycles)", stop.value / 1e6,
                             options.overrun_stop_cycles);
      break;
    case StopReason::kLinkError:
      text = absl::StrCat("link error: ", stop.link_error.message());
      break;
  }
  if (!stop_confirmed) {
    absl::StrAppend(&text, "; quick stop NOT confirmed within ", options.quick_stop_budget_cycles,
                    " cycles (the slaves' SM watchdog stops the outputs)");
  }
  return text;
}

}  // namespace inkcell::ethercat
