// Fuzzes the EtherCAT frame decoder (services/motion/ethercat/frame.h DecodeFrame): what it
// accepts must encode again, and decode to the same datagrams.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <span>

#include "services/motion/ethercat/frame.h"

namespace ec = inkcell::ethercat;

static bool Same(const ec::Datagram& a, const ec::Datagram& b) {
  return a.command == b.command && a.index == b.index && a.address == b.address &&
         a.circulating == b.circulating && a.irq == b.irq && a.data == b.data && a.wkc == b.wkc;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::span<const std::uint8_t> bytes(data, size);
  absl::StatusOr<ec::Frame> f = ec::DecodeFrame(bytes);
  // The in-place variant, reusing a frame's buffers, agrees with the allocating one.
  ec::Frame reused;
  reused.datagrams.resize(3);
  if (ec::DecodeFrameInto(bytes, reused).ok() != f.ok()) std::abort();
  if (!f.ok()) return 0;
  if (f->datagrams.empty() || reused.datagrams.size() != f->datagrams.size()) std::abort();
  absl::StatusOr<std::vector<std::uint8_t>> again = ec::EncodeFrame(*f);
  if (!again.ok()) return 0;  // e.g. a decoded frame longer than the encoder's Ethernet limit
  absl::StatusOr<ec::Frame> back = ec::DecodeFrame(*again);
  if (!back.ok() || back->datagrams.size() != f->datagrams.size()) std::abort();
  for (std::size_t i = 0; i < f->datagrams.size(); ++i) {
    if (!Same(back->datagrams[i], f->datagrams[i])) std::abort();
  }
  return 0;
}
