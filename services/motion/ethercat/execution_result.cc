#include "services/motion/ethercat/execution_result.h"

namespace inkcell::ethercat {

const char* StopReasonName(StopReason r) {
  switch (r) {
    case StopReason::kNone:
      return "completed";
    case StopReason::kClientStop:
      return "client stop";
    case StopReason::kEstop:
      return "e-stop";
    case StopReason::kDriveFault:
      return "drive fault";
    case StopReason::kFollowingError:
      return "following error";
    case StopReason::kWkcError:
      return "working counter error";
    case StopReason::kLostFrame:
      return "lost frame";
    case StopReason::kSlaveLeftOp:
      return "slave left OP";
    case StopReason::kCycleOverrun:
      return "cycle overrun";
    case StopReason::kLinkError:
      return "link error";
  }
  return "unknown";
}

const char* RowPhaseName(RowPhase p) {
  switch (p) {
    case RowPhase::kMove:
      return "move";
    case RowPhase::kRun:
      return "run";
    case RowPhase::kSettle:
      return "settle";
    case RowPhase::kStop:
      return "stop";
    case RowPhase::kDisable:
      return "disable";
  }
  return "unknown";
}

}  // namespace inkcell::ethercat
