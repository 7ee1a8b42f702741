// Distributed clocks: the propagation delay of every DC slave from the reference clock (the
// first DC slave) and its system time offset, from the receive times a frame latches in each
// ESC (a write to 0x0900 latches the local time at which it passed port 0 into 0x0900, at which
// it came back through port 1 into 0x0904, and the processing unit's 64-bit time into 0x0918).
// For a line: the time a frame spends behind slave i is loop_i = t1 − t0 (0 when port 1 has no
// communication: the end of the line); the one-way delay from the previous DC slave p to i is
// (loop_p − loop_i) / 2, whatever DC-less slaves forward in between. The offset makes slave i's
// system time (local + 0x0920) equal to the reference's at the same instant on the wire:
// offset_i = T_ref + delay_i − T_i. Written to 0x0928 (delay) and 0x0920 (offset).
//
//   std::vector<DcLatch> l = ...;                  // per slave, in chain order
//   std::vector<DcTiming> t = ComputeDcTimings(l);
//   t[3].delay_ns;                                 // 3 hops of 400 ns: 1200
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <vector>

namespace inkcell::ethercat {

/// What one slave latched (read back from 0x0900..0x090F, 0x0918 and its DL status 0x0110).
struct DcLatch {
  bool dc = false;                         ///< the ESC has DC (0x0008 bit 2)
  std::array<std::uint32_t, 4> port_ns{};  ///< receive time of ports 0..3 (local, ns)
  std::uint64_t unit_ns = 0;               ///< receive time of the processing unit (0x0918)
  std::uint16_t dl_status = 0;             ///< 0x0110
};

struct DcTiming {
  bool dc = false;
  bool reference = false;       ///< the first DC slave: the reference clock
  std::int64_t loop_ns = 0;     ///< time the frame spent behind this slave
  std::int64_t delay_ns = 0;    ///< propagation delay from the reference (0x0928)
  std::uint64_t offset_ns = 0;  ///< system time offset (0x0920), two's complement
};

/// DL status: port 1 open with communication (bit 10 loop closed = 0, bit 11 communication).
inline bool Port1Open(std::uint16_t dl_status) { return (dl_status & 0x0C00) == 0x0800; }

/// Timing of every slave of a line (see the file comment); non-DC slaves get dc = false.
std::vector<DcTiming> ComputeDcTimings(std::span<const DcLatch> latches);

}  // namespace inkcell::ethercat
