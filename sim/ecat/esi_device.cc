#include "sim/ecat/esi_device.h"

#include "absl/strings/str_cat.h"
#include "common/status_macros.h"

namespace inkcell::ecat_sim {

namespace e = ::inkcell::ethercat;

namespace {

std::vector<SiiPdo> SimPdos(const std::vector<e::SiiPdo>& pdos) {
  std::vector<SiiPdo> out;
  // Assigned PDOs first: the simulated drive maps its first PDO by default.
  for (const bool assigned : {true, false}) {
    for (const e::SiiPdo& p : pdos) {
      if ((p.sm != 0xFF) != assigned) continue;
      SiiPdo q;
      q.index = p.index;
      q.name = p.name;
      q.sm = p.sm;
      q.fixed = p.fixed();
      q.mandatory = (p.flags & 0x0001) != 0;
      for (const e::SiiPdoEntry& en : p.entries) {
        q.entries.push_back({en.index, en.subindex, en.name, en.data_type, en.bits});
      }
      out.push_back(std::move(q));
    }
  }
  return out;
}

std::size_t AssignedBits(const std::vector<e::SiiPdo>& pdos) {
  std::size_t bits = 0;
  for (const e::SiiPdo& p : pdos) {
    if (p.sm != 0xFF) bits += p.bits();
  }
  return bits;
}

}  // namespace

absl::StatusOr<DeviceDescription> EsiDescription(const e::EsiDevice& d, int position, bool drive) {
  const std::string name =
      absl::StrCat("ESI device ", d.type, " (product 0x", absl::Hex(d.product, absl::kZeroPad8),
                   ") at position ", position + 1);
  DeviceDescription out;
  EscIdentity& id = out.esc;
  id.vendor = d.vendor;
  id.product = d.product;
  id.revision = d.revision;
  id.serial = static_cast<std::uint32_t>(position + 1);
  id.name = d.name;
  id.mailbox = (d.mailbox_protocols & 0x0004) != 0;
  if (id.mailbox) {
    id.mbx_out_start = d.sync_managers[0].start;
    id.mbx_out_size = d.sync_managers[0].length;
    id.mbx_in_start = d.sync_managers[1].start;
    id.mbx_in_size = d.sync_managers[1].length;
  }
  id.dc = !d.dc_modes.empty();
  if (id.dc) id.dc_port_delay_ns = 150 * position;
  out.group = d.group;
  out.order = d.type;
  out.coe_details = d.coe_details;
  out.flags = d.flags;
  if (d.physical_ports != 0) out.physical_ports = d.physical_ports;
  out.fmmus = d.fmmus;
  for (const e::SiiSyncManager& sm : d.sync_managers) {
    out.sync_managers.push_back(
        {sm.start, sm.length, sm.control, (sm.enable & 0x01) != 0, sm.type});
  }
  out.rx_pdos = SimPdos(d.rx_pdos);
  out.tx_pdos = SimPdos(d.tx_pdos);
  for (const e::SiiDcMode& m : d.dc_modes) {
    SiiDcMode q;
    q.name = m.name;
    q.cycle_time0_ns = m.cycle_time0_ns;
    q.shift_time0_ns = m.shift_time0_ns;
    q.shift_time1_ns = m.shift_time1_ns;
    q.sync0_cycle_factor = m.sync0_cycle_factor;
    q.sync1_cycle_factor = m.sync1_cycle_factor;
    q.assign_activate = m.assign_activate;
    out.dc_modes.push_back(std::move(q));
  }
  auto sm_of = [&](e::SiiSmType type) -> int {
    for (std::size_t n = 0; n < d.sync_managers.size(); ++n) {
      if (d.sync_managers[n].type == type) return static_cast<int>(n);
    }
    return -1;
  };
  if (drive) {
    if (!id.mailbox) return absl::InvalidArgumentError(absl::StrCat(name, ": a drive needs CoE"));
    if (sm_of(e::SiiSmType::kOutputs) != 2 || sm_of(e::SiiSmType::kInputs) != 3 ||
        out.rx_pdos.empty() || out.tx_pdos.empty()) {
      return absl::InvalidArgumentError(absl::StrCat(
          name, ": the simulated drive needs outputs on SM2, inputs on SM3 and a PDO each way"));
    }
  } else {
    if (d.mailbox_protocols != 0 || AssignedBits(d.rx_pdos) > 8 || AssignedBits(d.tx_pdos) > 8 ||
        sm_of(e::SiiSmType::kOutputs) < 0 || sm_of(e::SiiSmType::kInputs) < 0) {
      return absl::InvalidArgumentError(absl::StrCat(
          name, ": the simulated I/O device has no mailbox and 1 byte of outputs and of inputs"));
    }
  }
  return out;
}

absl::StatusOr<DeviceDescription> LoadEsiDescription(const SimOptions::EsiSlave& slave,
                                                     bool drive) {
  const std::string what = absl::StrCat("slave ", slave.position + 1, " ESI '", slave.path, "'");
  absl::StatusOr<e::EsiFile> f = e::LoadEsiFile(slave.path);
  if (!f.ok())
    return absl::Status(f.status().code(), absl::StrCat(what, ": ", f.status().message()));
  const e::EsiDevice* d = nullptr;
  if (slave.product == 0 && slave.revision == 0) {
    if (f->devices.size() != 1) {
      return absl::InvalidArgumentError(absl::StrCat(
          what, ": ", f->devices.size(), " devices; name one as FILE#PRODUCT/REVISION"));
    }
    d = &f->devices[0];
  } else {
    absl::StatusOr<const e::EsiDevice*> found = f->Find(slave.product, slave.revision);
    if (!found.ok()) {
      return absl::InvalidArgumentError(absl::StrCat(what, ": ", found.status().message()));
    }
    d = *found;
  }
  return EsiDescription(*d, slave.position, drive);
}

}  // namespace inkcell::ecat_sim
