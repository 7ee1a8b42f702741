#include "services/motion/ethercat/dc.h"

namespace inkcell::ethercat {

std::vector<DcTiming> ComputeDcTimings(std::span<const DcLatch> latches) {
  std::vector<DcTiming> out(latches.size());
  int prev = -1;  // the previous DC slave
  int ref = -1;
  for (std::size_t i = 0; i < latches.size(); ++i) {
    const DcLatch& l = latches[i];
    DcTiming& t = out[i];
    t.dc = l.dc;
    if (!l.dc) continue;
    // The 32-bit port times wrap every 4.3 s: their difference does not care.
    t.loop_ns = Port1Open(l.dl_status) ? static_cast<std::int32_t>(l.port_ns[1] - l.port_ns[0]) : 0;
    if (ref < 0) {
      ref = static_cast<int>(i);
      t.reference = true;
    } else {
      t.delay_ns = out[prev].delay_ns + (out[prev].loop_ns - t.loop_ns) / 2;
    }
    t.offset_ns = latches[ref].unit_ns + static_cast<std::uint64_t>(t.delay_ns) - l.unit_ns;
    prev = static_cast<int>(i);
  }
  return out;
}

}  // namespace inkcell::ethercat
