#include "sim/ecat/io_slave.h"

#include "sim/ecat/drive_slave.h"

namespace inkcell::ecat_sim {

namespace e = ::inkcell::ethercat;

namespace {

EscIdentity IoIdentity(int position) {
  EscIdentity id;
  id.vendor = kVendorId;
  id.product = kIoProductCode;
  id.revision = 1;
  id.serial = static_cast<std::uint32_t>(position + 1);
  id.name = "inkcell valve I/O";
  id.mailbox = false;
  id.dc = false;
  return id;
}

}  // namespace

IoSlave::IoSlave(int position) : EmulatedEsc(IoIdentity(position)) {}

std::uint16_t IoSlave::CheckTransition(e::AlState from, e::AlState to) {
  if (from == e::AlState::kPreOp && to == e::AlState::kSafeOp) {
    const SmConfig out = Sm(2);
    const SmConfig in = Sm(3);
    if (!out.enabled || out.length != 1 || out.start != kIoOutputAddress ||
        !out.written_by_master() || out.mailbox()) {
      return e::al_code::kInvalidOutputConfig;
    }
    if (!in.enabled || in.length != 1 || in.start != kIoInputAddress || in.written_by_master() ||
        in.mailbox()) {
      return e::al_code::kInvalidInputConfig;
    }
  }
  return 0;
}

void IoSlave::OnStateChanged(e::AlState from, e::AlState to) {
  (void)from;
  if (to != e::AlState::kOp) SetValve(false);
  PackInputs();
}

void IoSlave::SetEstop(bool pressed) {
  estop_ = pressed;
  PackInputs();
}

void IoSlave::SetValve(bool on) {
  if (on && !valve_) ++on_transitions_;
  valve_ = on;
}

void IoSlave::PackInputs() {
  *Memory(kIoInputAddress) =
      static_cast<std::uint8_t>((estop_ ? kIoEstopBit : 0) | (valve_ ? kIoValveEchoBit : 0));
}

void IoSlave::Cycle() {
  const bool op = al_state() == e::AlState::kOp && outputs_valid();
  SetValve(op && (*Memory(kIoOutputAddress) & kIoValveBit) != 0);
  if (valve_) ++on_cycles_;
  PackInputs();
}

}  // namespace inkcell::ecat_sim
