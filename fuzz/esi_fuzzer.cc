// Fuzzes the ESI (ETG.2000 XML) reader (services/motion/ethercat/esi.h) the master and the
// simulator run on device description files from other vendors: any bytes must give a device
// list or an INVALID_ARGUMENT, never a crash, and what it returns must be consistent (PDOs
// assigned only to sync managers the device has, entry sizes within the SII's byte).
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "absl/strings/string_view.h"
#include "services/motion/ethercat/esi.h"

namespace ec = inkcell::ethercat;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  absl::StatusOr<ec::EsiFile> f =
      ec::ParseEsi(absl::string_view(reinterpret_cast<const char*>(data), size));
  if (!f.ok()) {
    if (f.status().code() != absl::StatusCode::kInvalidArgument) std::abort();
    return 0;
  }
  if (f->devices.empty()) std::abort();
  for (const ec::EsiDevice& d : f->devices) {
    if (d.sync_managers.size() > 16 || d.fmmus.size() > 16) std::abort();
    for (const auto* list : {&d.rx_pdos, &d.tx_pdos}) {
      for (const ec::SiiPdo& p : *list) {
        if (p.sm != 0xFF && p.sm >= d.sync_managers.size()) std::abort();
        for (const ec::SiiPdoEntry& e : p.entries) {
          if (e.bits == 0) std::abort();
        }
      }
    }
    (void)d.EntriesOf(true);
    (void)d.EntriesOf(false);
    (void)d.Sync0Mode();
    (void)f->Find(d.product, d.revision);
  }
  return 0;
}
