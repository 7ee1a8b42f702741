#include "sim/ecat/io_slave.h"

#include "sim/ecat/drive_slave.h"

namespace inkcell::ecat_sim {

namespace e = ::inkcell::ethercat;

DeviceDescription IoDescription(int position) {
  DeviceDescription d;
  EscIdentity& id = d.esc;
  id.vendor = kVendorId;
  id.product = kIoProductCode;
  id.revision = 1;
  id.serial = static_cast<std::uint32_t>(position + 1);
  id.name = "inkcell valve I/O";
  id.mailbox = false;
  id.dc = false;
  d.group = "inkcell I/O";
  d.order = "IC-VIO-1";
  d.fmmus = {SiiFmmuUse::kOutputs, SiiFmmuUse::kInputs};
  d.sync_managers = {
      {0, 0, 0, false, SiiSmType::kUnused},
      {0, 0, 0, false, SiiSmType::kUnused},
      {kIoOutputAddress, 1, e::sm::kOutputs, true, SiiSmType::kOutputs},
      {kIoInputAddress, 1, e::sm::kInputs, true, SiiSmType::kInputs},
  };
  constexpr std::uint8_t kBool = 1;
  d.rx_pdos = {
      {0x1600, "Valve", 2, true, true, {{0x7000, 1, "Ink valve", kBool, 1}, {0, 0, "", 0, 7}}}};
  d.tx_pdos = {{0x1A00,
                "Inputs",
                3,
                true,
                true,
                {{0x6000, 1, "E-stop pressed", kBool, 1},
                 {0x6000, 2, "Ink valve applied", kBool, 1},
                 {0, 0, "", 0, 6}}}};
  return d;
}

IoSlave::IoSlave(int position) : IoSlave(IoDescription(position)) {}

IoSlave::IoSlave(const DeviceDescription& description) : EmulatedEsc(description) {
  for (std::size_t n = 0; n < description.sync_managers.size(); ++n) {
    const SiiSyncManager& sm = description.sync_managers[n];
    if (sm.type == SiiSmType::kOutputs) out_ = {static_cast<int>(n), sm.start};
    if (sm.type == SiiSmType::kInputs) in_ = {static_cast<int>(n), sm.start};
  }
}

std::uint16_t IoSlave::CheckTransition(e::AlState from, e::AlState to) {
  if (from == e::AlState::kPreOp && to == e::AlState::kSafeOp) {
    const SmConfig out = Sm(out_.sm);
    const SmConfig in = Sm(in_.sm);
    if (!out.enabled || out.length != 1 || out.start != out_.address || !out.written_by_master() ||
        out.mailbox()) {
      return e::al_code::kInvalidOutputConfig;
    }
    if (!in.enabled || in.length != 1 || in.start != in_.address || in.written_by_master() ||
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
  *Memory(in_.address) =
      static_cast<std::uint8_t>((estop_ ? kIoEstopBit : 0) | (valve_ ? kIoValveEchoBit : 0));
}

void IoSlave::Cycle() {
  const bool op = al_state() == e::AlState::kOp && outputs_valid();
  SetValve(op && (*Memory(out_.address) & kIoValveBit) != 0);
  if (valve_) ++on_cycles_;
  PackInputs();
}

}  // namespace inkcell::ecat_sim
